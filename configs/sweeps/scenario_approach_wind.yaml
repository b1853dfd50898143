# docs/results.md, section "Approach heading and wind": configs/approach_wind.yaml on
# three seeds (and with the earlier 10 000-transition memory), each run's best.pt on the 5000 evaluation episodes.
base_config: configs/approach_wind.yaml
variants:
  approach_wind: {}
  approach_wind_mem10k: {replay.capacity: 10000}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
