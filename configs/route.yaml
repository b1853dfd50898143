# Waypoint routes (SPEC §13.1, docs/scenarios.md): three waypoints per episode, legs
# 5–15 km, the route turning 0–150° at each waypoint but the last, which is the
# target at the centre of the area. A waypoint counts inside its capture radius
# (env.d_min) at a decision; the episode succeeds at the last one. The critic sees
# the current waypoint, the next one and how many are left.
# Keys not listed take configs/default.yaml's values.
scenario:
  route:
    enabled: true
    waypoints: 3
    leg_m: [5000.0, 15000.0]
    turn_deg: [0.0, 150.0]
    capture_m: null
    lookahead: 1
    bonus: 1.0
    potential: route      # the episode's shaping is the same wherever a disk is entered, so only
                          # the step cost ranks the paths (docs/missions.md)

observation:
  encoding: area          # the walls matter on a route that runs near them

agent:
  hidden: [256, 256]
  lr_decay_steps: 240000  # ~6000 route episodes of gradient steps
  n_step: 3               # a waypoint's turn is prepared long before it: n-step targets
                          # carry its cost back faster (as for the approach heading)

replay:
  capacity: 100000

training:
  episodes: 6000
  heldout_every: 100
  best_by: success_then_steps   # completions, then the fewest decisions among equal ones
