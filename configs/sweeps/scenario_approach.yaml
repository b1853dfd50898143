# docs/results.md, section "Approach heading": the learner settings tried for
# configs/approach.yaml, three seeds each; each run's best.pt (chosen on the held-out
# episodes) on the 5000 evaluation episodes (docs/results.md also lists the final
# networks, uavroute eval --policy <trial>/run/checkpoint.pt).
base_config: configs/approach.yaml
set:
  agent.hidden: [128, 128]
  agent.lr_decay_steps: 200000
  training.episodes: 6000
  replay.capacity: 10000
variants:
  n1_uniform: {agent.n_step: 1, env.near_start_fraction: 0.0, training.best_by: success}
  n3_uniform: {env.near_start_fraction: 0.0}
  n3_near: {}
  n3_near_256_12k: {agent.hidden: [256, 256], agent.lr_decay_steps: 400000, training.episodes: 12000}
  n3_near_256_12k_mem100k: {agent.hidden: [256, 256], agent.lr_decay_steps: 400000, training.episodes: 12000, replay.capacity: 100000}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
