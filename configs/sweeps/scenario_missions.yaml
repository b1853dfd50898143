# docs/missions.md, section "Results": the learner settings to try next for the
# mission configs, three seeds each; each run's best.pt (chosen on the held-out
# episodes) on the 5000 evaluation episodes. Not run yet as a sweep: route_as_shipped's
# three seeds were trained by hand (docs/missions.md, their final networks), and
# route_leg_potential is the shaping the route config used before.
base_config: configs/route.yaml
set:
  training.episodes: 6000
variants:
  route_as_shipped: {}
  route_leg_potential: {scenario.route.potential: leg}
  route_lookahead2: {scenario.route.lookahead: 2}
  route_12k: {training.episodes: 12000, agent.lr_decay_steps: 480000}
  route_bonus5: {scenario.route.bonus: 5.0}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
