# The paper's settings (SPEC §6, paper Tables II, V, VI) where it gives them; the
# values it leaves open (gamma, lr, k, K, C, warm-up) are this project's defaults.
seed: 1

env:
  num_envs: 1           # the paper's sequential loop
  area_size: 50000.0    # Table VI: 50 km x 50 km
  d_min: 1000.0
  max_steps: 1000       # Table VI: at most 1000 decisions
  dt: 1.0               # Table VI: decision cycle 1.0 s
  v0: 200.0

maneuvers:
  ny_max: 3.0

reward:
  shaping: paper        # eq. 8
  success: 1.0          # eq. 9
  failure: -1.0         # Fig. 10 draws the failure reward at -1.0
  v_max: 200.0
  step_cost: 0.0        # no time cost: eq. 8 only

observation:
  encoding: paper       # Table III: [D/Dmax, psi_T/2pi, psi/2pi]

agent:
  hidden: [20, 40, 40, 40]   # Table IV
  gamma: 0.99
  lr: 0.001
  lr_end: 0.001         # constant learning rate
  lr_decay_steps: 0
  batch_size: 64
  train_every: 4
  warmup_steps: 2000
  target_update_every: 500
  loss: mse             # eq. 21
  grad_clip: null       # the paper clips no gradient
  n_step: 1             # one-step targets (Table II)
  dueling: false        # plain Q outputs (Fig. 6)
  eps_start: 0.0        # Table II selects a_t = argmax Q: no exploration
  eps_end: 0.0
  eps_decay_steps: 0

replay:
  kind: prioritized
  capacity: 10000       # Table V
  alpha: 0.6            # Table V
  beta0: 0.4            # Table V, Fig. 9
  beta_inc: 0.0001      # Table V

training:
  episodes: 3000        # Table VI
  heldout_every: 250
  heldout_episodes: 500

eval:
  episodes: 5000        # section IV.C: 5000 simulations
