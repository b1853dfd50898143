# Approach heading and constant wind together (SPEC §10, docs/scenarios.md): a required
# arrival heading psi_f (30° tolerance) and a wind of up to 0.25·v0, observed.
# Keys not listed take configs/default.yaml's values.
scenario:
  approach:
    enabled: true
    heading_deg: null
    tolerance_deg: 30.0
  wind:
    enabled: true
    max_speed: 50.0
    observed: true

observation:
  encoding: area

agent:
  hidden: [128, 128]
  lr_decay_steps: 200000
  n_step: 3

replay:
  capacity: 100000        # as configs/approach.yaml: keeps the rare arrivals (docs/results.md)

training:
  episodes: 6000
  heldout_every: 100
  best_by: success_then_steps
