# Experiment 6 of docs/results.md: the default configuration.
base_config: configs/default.yaml
variants:
  default: {}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
