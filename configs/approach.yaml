# Approach heading (SPEC §10.1, docs/scenarios.md): each episode draws a required
# arrival heading psi_f uniform in [0°, 360°); success needs D_T <= D_min and the
# heading within 30° of psi_f. Inside the disk on a wrong heading the UAV flies on.
# Keys not listed take configs/default.yaml's values.
scenario:
  approach:
    enabled: true
    heading_deg: null
    tolerance_deg: 30.0

env:
  near_start_fraction: 0.3  # 30 % of training episodes start within 5 km: the tight turns into the heading window are rare under uniform starts

observation:
  encoding: area

agent:
  hidden: [256, 256]
  lr_decay_steps: 400000
  n_step: 3               # the arrival heading is decided long before the disk: n-step
                          # targets carry it back faster (docs/results.md)

replay:
  capacity: 100000        # ~1000 episodes of memory: the rare short-range arrivals where the
                          # loops were stay in it (docs/results.md)

training:
  episodes: 12000
  heldout_every: 100
  best_by: success_then_steps   # once held-out success saturates, keep the fastest network
