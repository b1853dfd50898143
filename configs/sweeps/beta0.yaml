# Experiment 3 of docs/results.md: the importance-sampling exponent beta0 (paper Fig. 9).
base_config: configs/default.yaml
variants:
  beta0=0.2: {replay.beta0: 0.2}
  beta0=0.4: {replay.beta0: 0.4}
  beta0=0.6: {replay.beta0: 0.6}
  beta0=0.8: {replay.beta0: 0.8}
  beta0=1.0: {replay.beta0: 1.0}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
