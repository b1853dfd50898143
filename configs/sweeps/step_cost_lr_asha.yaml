# A random search with early stopping: 16 samples of the step cost and the learning
# rate on the default config, ASHA on the held-out greedy success (docs/sweeps.md
# records a measured run of this file).
base_config: configs/default.yaml
set:
  training.episodes: 1500
  training.heldout_every: 100
  training.heldout_episodes: 200
space:
  reward.step_cost: {uniform: [0.0, 0.95]}
  agent.lr: {loguniform: [1.0e-4, 3.0e-3]}
num_samples: 16
metric: heldout_success
mode: max
scheduler:
  asha: {grace_period: 300, max_t: 1500, reduction_factor: 2}
