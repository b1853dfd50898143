# The paper's task, learned with the walls in view (docs/stability.md, "The walls"):
# pursuit loses the episodes that start near a wall where its turn towards the target
# leaves the area; the reference wins them by turning the other way first. Keys not
# listed take configs/default.yaml's values.

observation:
  encoding: area          # the critic sees its position, so the walls

reward:
  failure: -20.0          # with failure 0 and the step cost, leaving the area near a wall is
                          # worth as much as a long win (scripts/wall_returns.py): make it worse

env:
  edge_start_fraction: 0.2  # 20 % of the training episodes start within 3 km of a wall

replay:
  capacity: 100000        # keeps the rare wall episodes for ~1000 episodes

agent:
  lr_decay_steps: 240000  # ends inside the 12000-episode run, as the default's does in 3000

training:
  episodes: 12000
  heldout_every: 100
  heldout_episodes: 2000  # ~8 wall episodes among them: best.pt can tell the walls apart
