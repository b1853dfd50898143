# A random search with early stopping: 16 samples of the learning rate and the PER
# exponent, ASHA on the held-out success (docs/sweeps.md records a measured run).
base_config: configs/default.yaml
set:
  training.episodes: 1500
  training.heldout_every: 100
  training.heldout_episodes: 200
space:
  agent.lr: {loguniform: [1.0e-4, 3.0e-3]}
  replay.alpha: {uniform: [0.2, 0.9]}
  seed: {choice: [1, 2, 3]}
num_samples: 16
metric: heldout_success
mode: max
scheduler:
  asha: {grace_period: 300, max_t: 1500, reduction_factor: 2}
