# Experiment 1 of docs/results.md: the paper's configuration.
# Run all six with scripts/experiments.sh (which calls scripts/sweep.py for each).
base_config: configs/paper.yaml
variants:
  paper: {}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
