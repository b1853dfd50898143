# Routes through no-fly zones, learning from the strongest planner (docs/missions.md,
# docs/notes/route_zones_selection.md "Pilot"): configs/route_zones.yaml with the recipe
# of configs/zones_demos.yaml, the demonstrations flown by zone_gap_route.
# With the planner's way to go as the potential (pilot 4), two training seeds: 98.04 /
# 98.32 % of routes on selection seed 711, against zone_gap_route's 98.44 % and
# zone_route_search's 99.28 % (behind both); with `around` 97.4 / 97.7 %.
scenario:
  route:
    enabled: true
    waypoints: 3
    leg_m: [5000.0, 15000.0]
    turn_deg: [0.0, 150.0]
    lookahead: 1
  zones:
    enabled: true
    count: 3
    radius_m: [2000.0, 5000.0]
    observed: 3
    potential: planner    # zone_route_search's way to go on the leg (pilot 4: +0.6 points over around)
    clearance_m: 1000.0   # subtended half-angle and exp(-edge/1 km) per observed zone

observation:
  encoding: area

agent:
  hidden: [256, 256]
  lr_decay_steps: 240000  # ~6000 episodes of gradient steps
  n_step: 3               # a detour around a zone starts long before the zone

replay:
  capacity: 250000        # ~150 000 demonstration rows, kept, and the agent's ring
  demonstrations:
    policy: zone_gap_route
    episodes: 1000
    margin_weight: 1.0
    margin: 0.8

training:
  episodes: 6000
  heldout_every: 100
  best_by: success_then_steps   # successes, then the fewest decisions among equal ones
