# docs/results.md, section "Approach heading and wind": configs/approach_wind.yaml on
# three seeds, each run's best.pt on the 5000 evaluation episodes.
base_config: configs/approach_wind.yaml
variants:
  approach_wind: {}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
