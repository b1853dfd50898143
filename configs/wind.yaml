# Constant wind (SPEC §10.2, docs/scenarios.md): each episode draws a wind of speed
# uniform in [0, 0.25·v0) blowing in a uniform direction; the critic observes it in
# its own frame. Keys not listed take configs/default.yaml's values.
scenario:
  wind:
    enabled: true
    max_speed: 50.0
    observed: true

observation:
  encoding: area        # the walls matter more in wind: a downwind turn drifts towards them
