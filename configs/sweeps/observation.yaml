# Experiment 5 of docs/results.md: the paper's observation encoding against the relative one.
base_config: configs/default.yaml
variants:
  paper: {observation.encoding: paper}
  relative: {}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
