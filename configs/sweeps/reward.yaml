# Experiment 4 of docs/results.md: the paper's shaping against the centered one.
base_config: configs/default.yaml
variants:
  paper: {reward.shaping: paper}
  centered: {}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
