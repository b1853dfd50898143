seed: 6
seeds: null
env:
  num_envs: 16
  area_size: 50000.0
  d_min: 1000.0
  max_steps: 1000
  dt: 1.0
  substeps: 10
  integrator: auto
  v0: 200.0
  g: 9.81
  near_start_fraction: 0.0
  edge_start_fraction: 0.0
maneuvers:
  ny_max: 3.0
  list: null
reward:
  shaping: centered
  success: 1.0
  failure: 0.0
  v_max: 200.0
  step_cost: 0.8
  potential: distance
observation:
  encoding: area
  wall_clearance_m: null
  maneuver_margins_m: null
scenario:
  approach:
    enabled: false
    heading_deg: null
    tolerance_deg: 30.0
  wind:
    enabled: false
    max_speed: 50.0
    speed: null
    direction_deg: null
    observed: true
  roll:
    enabled: false
    tau_s:
    - 0.12
    - 0.12
    max_rate_deg_s:
    - 97.0
    - 97.0
    delay_s:
    - 0.27
    - 0.27
    observed: true
  route:
    enabled: true
    waypoints: 3
    leg_m:
    - 5000.0
    - 15000.0
    turn_deg:
    - 0.0
    - 150.0
    capture_m: null
    lookahead: 1
    bonus: 1.0
    potential: leg
  zones:
    enabled: true
    count: 3
    radius_m:
    - 2000.0
    - 5000.0
    observed: 3
    potential: planner
    clearance_m: 1000.0
agent:
  hidden:
  - 256
  - 256
  gamma: 0.99
  lr: 0.001
  lr_end: 0.0001
  lr_decay_steps: 240000
  batch_size: 64
  train_every: 4
  warmup_steps: 2000
  target_update_every: 500
  tau: null
  loss: mse
  grad_clip: 10.0
  n_step: 3
  dueling: false
  time_limit_bootstrap: true
  eps_start: 1.0
  eps_end: 0.02
  eps_decay_steps: 50000
  device: cpu
  threads: 1
filter:
  walls: none
  pursuit_prior: 0.0
  keep_winning_pursuit: false
replay:
  kind: prioritized
  capacity: 250000
  alpha: 0.6
  beta0: 0.4
  beta_inc: 0.0001
  priority_eps: 0.001
  demonstrations:
    policy: zone_gap_route
    episodes: 1000
    rescues: 0
    margin_weight: 1.0
    margin: 0.8
training:
  episodes: 6000
  max_env_steps: null
  checkpoint_every: 500
  heldout_every: 100
  heldout_episodes: 500
  heldout_seed: 777
  best_by: success_then_steps
logging:
  runs_dir: runs
  learner_every: 100
  progress_every: 100
  rolling_window: 100
  heldout_snapshots: false
eval:
  episodes: 5000
  seed: 20240607
  num_envs: 1000
