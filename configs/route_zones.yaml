# A route through no-fly zones (SPEC §13): configs/route.yaml's three waypoints and
# configs/zones.yaml's three zones, which cover neither the start nor any capture disk.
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
    potential: leg        # the shaping models/route_zones was trained with (docs/missions.md)
  zones:
    enabled: true
    count: 3
    radius_m: [2000.0, 5000.0]
    observed: 3

observation:
  encoding: area

agent:
  hidden: [256, 256]
  lr_decay_steps: 240000  # ~6000 episodes of gradient steps
  n_step: 3               # a detour around a zone starts long before the zone

replay:
  capacity: 100000

training:
  episodes: 6000
  heldout_every: 100
  best_by: success_then_steps   # successes, then the fewest decisions among equal ones
