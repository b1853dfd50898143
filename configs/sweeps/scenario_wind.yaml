# docs/results.md, section "Wind": configs/wind.yaml on three seeds, each run's best.pt
# (chosen on the held-out episodes) on the 5000 evaluation episodes.
base_config: configs/wind.yaml
variants:
  wind: {}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
