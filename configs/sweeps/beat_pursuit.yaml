# Attempts at beating the pursuit rule on the paper's task (docs/stability.md, "Does the
# learned policy beat pursuit?"): the area encoding, n-step returns and twice the
# training, 3 seeds each, best.pt evaluated on the 5000 evaluation episodes.
base_config: configs/default.yaml
set:
  agent.lr_decay_steps: 100000   # the default when these were measured (now 60000)
variants:
  area: {observation.encoding: area}
  area_n3: {observation.encoding: area, agent.n_step: 3}
  area_long: {observation.encoding: area, training.episodes: 6000, agent.lr_decay_steps: 200000}
  relative_long: {training.episodes: 6000, agent.lr_decay_steps: 200000}
seeds: [1, 2, 3]
metric: eval_success_winnable
mode: max
evaluate: {policy: best.pt, episodes: 5000}
