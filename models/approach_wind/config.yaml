seed: 2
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
scenario:
  approach:
    enabled: true
    heading_deg: null
    tolerance_deg: 30.0
  wind:
    enabled: true
    max_speed: 50.0
    speed: null
    direction_deg: null
    observed: true
agent:
  hidden:
  - 128
  - 128
  gamma: 0.99
  lr: 0.001
  lr_end: 0.0001
  lr_decay_steps: 200000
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
replay:
  kind: prioritized
  capacity: 100000
  alpha: 0.6
  beta0: 0.4
  beta_inc: 0.0001
  priority_eps: 0.001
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
