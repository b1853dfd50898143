# Constant wind (SPEC §10.2, docs/scenarios.md): each episode draws a wind of speed
# uniform in [0, 0.25·v0) blowing in a uniform direction; the critic observes it in
# its own frame. Keys not listed take configs/default.yaml's values; the learner
# settings below are the ones docs/results.md measured for this scenario.
scenario:
  wind:
    enabled: true
    max_speed: 50.0
    observed: true

observation:
  encoding: area          # sees the walls: a downwind turn drifts towards them

agent:
  hidden: [128, 128]
  lr_decay_steps: 200000  # lr 1e-3 -> 1e-4 over the longer run

training:
  episodes: 6000
  heldout_every: 100
