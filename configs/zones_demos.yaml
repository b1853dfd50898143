# configs/zones.yaml learning from demonstrations (docs/missions.md): before training,
# the tangent-graph planner flies 1000 training-like episodes into the replay memory,
# kept for the whole run, with DQfD's large-margin loss on their rows, so the critic
# learns the detours round the zones that epsilon-greedy exploration rarely flies.
# models/zones is the Q-ensemble of the final networks of this file's seeds 1-10
# (scripts/ensemble.py). Keys not listed take configs/default.yaml's values.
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
  capacity: 250000        # ~100 000 demonstration rows, kept, and the agent's ring
  demonstrations:
    policy: tangent_graph
    episodes: 1000
    margin_weight: 1.0
    margin: 0.8

training:
  episodes: 6000
  heldout_every: 100
  best_by: success_then_steps   # successes, then the fewest decisions among equal ones
