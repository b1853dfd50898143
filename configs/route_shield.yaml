# configs/route_demos.yaml with the wall shield (docs/missions.md): the critic sees, per
# maneuver, whether one decision of it leaves a hard-turn circle inside the walls
# (observation.maneuver_margins_m), and acts, explores and takes its targets only among
# those that do (filter.walls: instant), so it is never lost to a wall it could avoid.
# As there, before training the wall-aware search planner (dubins_route_search) flies
# training-like routes into the replay memory (3000 here), and the routes it wins of
# 50 000 more that pursuit loses (its rescues, ~200), all kept for the whole run, with
# DQfD's large-margin loss on their rows; 9000 episodes (6000 there), the learning
# rate decaying over all of them.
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
    potential: route      # only the step cost ranks the paths (docs/missions.md)

observation:
  encoding: area          # the walls matter on a route that runs near them
  wall_clearance_m: 1000.0  # and their nearness, resolved within the last few km
  maneuver_margins_m: 1000.0  # each maneuver's circle clearance one decision ahead

agent:
  hidden: [256, 256]
  lr_decay_steps: 360000  # ~9000 route episodes of gradient steps
  n_step: 3               # a waypoint's turn is prepared long before it

filter:
  walls: instant          # only maneuvers with a margin >= 0, when any

replay:
  capacity: 600000        # ~457 000 demonstration rows, kept, and the agent's ring
  demonstrations:
    policy: dubins_route_search
    episodes: 3000        # 1000 (as configs/route_demos.yaml), with 6000 training episodes: 2 training seeds of 3 slower than the disk planner somewhere
    rescues: 50000
    margin_weight: 1.0
    margin: 0.8

training:
  episodes: 9000        # 6000: 1 training seed of 3 slower than the disk planner on 2 evaluation seeds
  heldout_every: 100
  best_by: success_then_steps   # completions, then the fewest decisions among equal ones
