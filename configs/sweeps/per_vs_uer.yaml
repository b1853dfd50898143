# Experiment 2 of docs/results.md: prioritized against uniform replay (paper Fig. 8).
base_config: configs/default.yaml
variants:
  PER: {}
  UER: {replay.kind: uniform}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
