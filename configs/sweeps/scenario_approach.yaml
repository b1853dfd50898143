# docs/results.md, section "Approach heading": configs/approach.yaml with the shaping's
# progress measured as distance (eq. 8) and as the Dubins time-to-go, three seeds each,
# each run's best.pt (chosen on the held-out episodes) on the 5000 evaluation episodes.
base_config: configs/approach.yaml
variants:
  distance: {reward.potential: distance}
  dubins: {reward.potential: dubins}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
