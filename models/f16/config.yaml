# models/f16: an ensemble of ten networks trained with this config (filter.walls: none) on
# seeds 1-10 (scripts/stability.py configs/f16.yaml --seeds 1-10; docs/jsbsim.md), flown
# behind the rolling safety filter below (scripts/ensemble.py --set filter.walls=rolling
# --set filter.pursuit_prior=1 --set filter.keep_winning_pursuit=true).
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
  edge_start_fraction: 0.2
maneuvers:
  ny_max: 3.0
  list: null
reward:
  shaping: centered
  success: 1.0
  failure: -20.0
  v_max: 200.0
  step_cost: 0.8
  potential: distance
observation:
  encoding: area
  wall_clearance_m: null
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
    enabled: true
    tau_s:
    - 0.09
    - 0.16
    max_rate_deg_s:
    - 85.0
    - 110.0
    delay_s:
    - 0.2
    - 0.34
    observed: true
  route:
    enabled: false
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
    enabled: false
    count: 3
    radius_m:
    - 2000.0
    - 5000.0
    observed: 3
    potential: straight
    clearance_m: null
agent:
  hidden:
  - 64
  - 64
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
  n_step: 1
  dueling: false
  time_limit_bootstrap: true
  eps_start: 1.0
  eps_end: 0.02
  eps_decay_steps: 50000
  device: cpu
  threads: 1
filter:
  walls: rolling
  pursuit_prior: 1.0
  keep_winning_pursuit: true
replay:
  kind: prioritized
  capacity: 100000
  alpha: 0.6
  beta0: 0.4
  beta_inc: 0.0001
  priority_eps: 0.001
  demonstrations:
    policy: null
    episodes: 200
    margin_weight: 1.0
    margin: 0.8
training:
  episodes: 12000
  max_env_steps: null
  checkpoint_every: 500
  heldout_every: 100
  heldout_episodes: 2000
  heldout_seed: 777
  best_by: success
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
