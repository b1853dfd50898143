# No-fly zones (SPEC §13.2, docs/scenarios.md): three circular zones per episode,
# radius 2–5 km, none covering the start or the target's disk. Entering one anywhere
# along the flown arc ends the episode as a failure (entered_zone). The critic sees
# the three nearest zones, with their clearance features; the shaping measures the
# distance around them (docs/missions.md).
# Keys not listed take configs/default.yaml's values.
scenario:
  zones:
    enabled: true
    count: 3
    radius_m: [2000.0, 5000.0]
    observed: 3
    potential: around     # the shaping's distance goes around the zones
    clearance_m: 1000.0   # subtended half-angle and exp(-edge/1 km) per observed zone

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
