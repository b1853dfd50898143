# The paper's task flown with roll dynamics fitted to the JSBSim F-16 under the project's
# autopilot (docs/jsbsim.md, scripts/fit_roll.py): the bank follows each maneuver's bank
# through a command delay, a first-order lag and a roll-rate limit, with the parameters
# drawn per episode around the fit (delay 0.27 s, tau 0.12 s, 97 deg/s) so the policy does
# not rely on one exact aircraft. The critic sees the bank and the roll rate.
#
# The roll-in bulges the first turn outward, so the losses are wall starts: the rest is
# configs/walls.yaml's recipe for seeing and learning the walls (docs/stability.md, "Roll
# dynamics": 9 of 10 seeds without a collapse, against 8 of 10 for the default learner).
# Every other key is configs/default.yaml's.
scenario:
  roll:
    enabled: true
    tau_s: [0.09, 0.16]
    max_rate_deg_s: [85.0, 110.0]
    delay_s: [0.20, 0.34]
    observed: true

observation:
  encoding: area          # the critic sees its position, so the walls

reward:
  failure: -20.0          # leaving the area near a wall must be worse than a long win

env:
  edge_start_fraction: 0.2  # 20 % of the training episodes start within 3 km of a wall

replay:
  capacity: 100000        # keeps the rare wall episodes for ~1000 episodes

agent:
  lr_decay_steps: 240000  # ends inside the 12000-episode run

training:
  episodes: 12000
  heldout_every: 100
  heldout_episodes: 2000  # ~8 wall episodes among them: best.pt can tell the walls apart
