# uavroute default config: the best known settings, and exactly the built-in default
# (a test checks it). Every key is listed with its value; a key left out takes the
# built-in default (crates/uavroute-sim/src/config.rs documents each). Why each learner setting: docs/stability.md.
seed: 1
seeds: null            # train these seeds as one batch (1-10, 1,3,5), as train --seeds does; null: seed alone

env:
  num_envs: 16          # environments stepped in lockstep (1 = the paper's loop)
  area_size: 50000.0    # side of the square area centred on the target, m
  d_min: 1000.0         # success radius, m
  max_steps: 1000       # decisions before a time-out
  dt: 1.0               # decision period Ts, s
  substeps: 10          # RK4 substeps per decision (non-level maneuvers)
  integrator: auto      # auto: exact arcs for level maneuvers | rk4: always RK4
  v0: 200.0             # speed, m/s
  g: 9.81
  near_start_fraction: 0.0  # share of training episodes starting near the target (0: uniform starts)
  edge_start_fraction: 0.0  # share of training episodes starting in the band along the walls

maneuvers:
  ny_max: 3.0           # hard-turn load; the default library is the paper's Table I, corrected (docs/conventions.md)
  # list:               # or an explicit library:
  #   - {name: level, nx: 0.0, ny: 1.0, gamma_deg: 0.0}

reward:
  shaping: centered     # paper: ((D_k - D_k+1)/(v_max Ts) + 1)/2 | centered: (D_k - D_k+1)/(v_max Ts)
  success: 1.0
  failure: 0.0
  v_max: 200.0          # m/s
  step_cost: 0.8        # subtracted from every non-terminal step: minimum time made explicit;
                        # without it circling the target is free and learning collapses
  potential: distance   # progress measured in: distance (eq. 8) | dubins (approach scenario:
                        # the shortest Dubins path to the approach line, which sees psi_f)

observation:
  encoding: relative    # paper: [D/Dmax, psi_T/2pi, psi/2pi] | relative: [D/Dmax, sin dpsi, cos dpsi]
                        # | area: relative + [dx/(L/2), dz/(L/2)] (sees the walls)
  wall_clearance_m: null  # null | m (area encoding): adds sign(dx)*exp(-(L/2-|dx|)/m) and the
                          # same for dz, the nearness of the walls (docs/missions.md)
  maneuver_margins_m: null  # null | m (area encoding, level library): adds per maneuver how far
                            # inside the walls a hard-turn circle lies after one decision of it,
                            # over this scale, clipped to [-1, 1] (>= 0: never lost to a wall)

scenario:               # beyond the paper (docs/scenarios.md); all off = the paper's task
  approach:
    enabled: false
    heading_deg: null     # required arrival heading psi_f, deg from North, positive West (null: uniform per episode)
    tolerance_deg: 30.0   # success needs |wrap(psi - psi_f)| <= this, in (0, 180)
  wind:
    enabled: false
    max_speed: 50.0       # per-episode speed uniform in [0, max_speed) m/s (< env.v0)
    speed: null           # or a fixed speed, m/s
    direction_deg: null   # fixed direction the wind blows to, deg (null: uniform per episode)
    observed: true        # the critic sees the wind in its own frame (false: hidden)
  roll:                   # roll dynamics (docs/jsbsim.md): the bank follows each maneuver's
    enabled: false        # bank through a delay, a lag and a rate limit (false: instant bank)
    tau_s: [0.12, 0.12]   # lag time constant, s: a range [lo, hi] drawn per episode
    max_rate_deg_s: [97.0, 97.0]  # roll-rate limit, deg/s (fit to the JSBSim F-16)
    delay_s: [0.27, 0.27] # delay of a new bank command, s, < env.dt
    observed: true        # the critic sees the bank and the roll rate (false: hidden)
  route:                  # waypoint routes (docs/scenarios.md): capture N waypoints in order,
    enabled: false        # the last one at the centre of the area (false: one target)
    waypoints: 3          # N, 2..8 (the start is not one)
    leg_m: [5000.0, 15000.0]  # leg lengths, start -> first waypoint and between waypoints, m
    turn_deg: [0.0, 150.0]    # the route's turn at each waypoint but the last, deg, random side
    capture_m: null       # capture radius of every waypoint, m (null: env.d_min)
    lookahead: 1          # waypoints after the current one in the observation
    bonus: 1.0            # reward for each waypoint before the last (the last earns reward.success)
    potential: leg        # shaping distance: leg (to the current waypoint, restarting at each)
                          # | route (plus the rest of the route through the centres: the
                          # shaping no longer pays for capturing on the side of a disk
                          # away from the next waypoint; docs/missions.md)
  zones:                  # no-fly zones (docs/scenarios.md): entering one ends the episode
    enabled: false        # as a failure, entered_zone
    count: 3              # zones per episode, 1..8
    radius_m: [2000.0, 5000.0]  # radius drawn per zone, m
    observed: 3           # nearest zones in the observation (padded when fewer)
    potential: straight   # shaping distance: straight (the line to the goal, through the
                          # zones) | around (the shortest path around them; docs/missions.md)
    clearance_m: null     # null | m: adds per zone the half-angle it subtends and
                          # exp(-edge / clearance_m) to the encoding (docs/missions.md)

agent:
  hidden: [64, 64]      # tuned (docs/results.md); the paper's Table IV net is [20, 40, 40, 40]
  gamma: 0.99
  lr: 0.001             # Adam learning rate at the first gradient step
  lr_end: 0.0001        # ... decayed linearly to this
  lr_decay_steps: 60000   # over this many gradient steps (0 = constant lr); a 3000-episode
                          # run takes ~73 000, so its last ~13 000 steps run at lr_end
  batch_size: 64        # k
  train_every: 4        # K: one gradient step per K env steps
  warmup_steps: 2000
  target_update_every: 500   # C, gradient steps between hard target copies
  tau: null             # e.g. 0.005: soft target updates instead of hard copies
  loss: mse             # mse (paper eq. 21) | huber
  grad_clip: 10.0       # max global gradient norm (null: no clipping)
  n_step: 1             # n-step return in the TD target (1 = the paper's one-step target; 3 tried, docs/stability.md)
  dueling: false        # dueling head Q = V + A - mean(A)
  time_limit_bootstrap: true
  eps_start: 1.0
  eps_end: 0.02
  eps_decay_steps: 50000
  device: cpu           # cpu | cuda
  threads: 1            # torch intra-op threads

filter:                 # the safety filter between the scores and the maneuver flown (docs/python.md)
  walls: none           # none | instant (needs observation.maneuver_margins_m; training acts and takes the
                        # target's argmax behind it too) | rolling (roll dynamics; decision time only)
  pursuit_prior: 0.0    # rolling: added to pursuit's choice where allowed (models/f16: 1)
  keep_winning_pursuit: false  # rolling: an override of pursuit stands only where pursuit would not capture

replay:
  kind: prioritized     # prioritized (PER-DDQN) | uniform (UER-DDQN)
  capacity: 10000
  alpha: 0.6
  beta0: 0.4
  beta_inc: 0.0001
  priority_eps: 0.001
  demonstrations:       # learning from demonstrations: a baseline's episodes, kept for the whole run
    policy: null        # a baseline that applies to the task (e.g. tangent_graph), rolling_witness, or null
    episodes: 200       # flown before the first training step, from their own starts
    rescues: 0          # and of this many more starts, those pursuit loses and it wins
    margin_weight: 1.0  # λ of DQfD's large-margin loss on their rows (0: TD only)
    margin: 0.8         # its margin l, in return units

training:
  episodes: 3000
  max_env_steps: null   # also stop after this many env steps (null: no limit)
  checkpoint_every: 500
  heldout_every: 250       # greedy held-out evaluation every N episodes (0 = never)
  heldout_episodes: 500
  heldout_seed: 777
  best_by: success        # best.pt: success (first to the top held-out success) | success_then_steps
                          # (and among equal success the fewest mean decisions)

logging:
  runs_dir: runs
  learner_every: 100
  progress_every: 100     # episodes between lines of train --progress-json
  rolling_window: 100
  heldout_snapshots: false  # keep every held-out evaluation's network as snapshots/ep<N>.pt

eval:
  episodes: 5000
  seed: 20240607
  num_envs: 1000
