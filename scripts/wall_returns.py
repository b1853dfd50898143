#!/usr/bin/env python3
"""What the reward says about the walls (docs/stability.md, "The walls").

    .venv/bin/python scripts/wall_returns.py [--config configs/default.yaml] [--episodes 5000]

Flies the pursuit rule on the evaluation episodes through the Python env, takes the
episodes it loses by leaving the area, and tries on each the simplest wall rule: turn
hard one way for k decisions (k = 1..40, either side), then pursuit. For every such
episode it prints pursuit's outcome and discounted return (γ of the config) against the
fastest win of the wall rule and its discounted return, for the config's failure reward:
where leaving is worth about as much as winning, the critic has nothing to learn from.
"""
import argparse

import uavroute
import yaml


def fly(env, start, gamma, pursuit, first=None, k=0):
    """(outcome, decisions, discounted return) of `first` for k decisions, then `pursuit`
    (a uavroute.BaselinePolicy: the trainer's pursuit rule)."""
    _, info = env.reset(options={"start": tuple(start)})
    ret, disc, n = 0.0, 1.0, 0
    while True:
        a = first if n < k else pursuit.act(info["raw_obs"], env.episode_steps())
        _, r, term, trunc, info = env.step(a)
        ret += disc * r
        disc *= gamma
        n += 1
        if term or trunc:
            return info["outcome"], n, ret


def wall_episodes(env, n):
    """Rows (episode, pursuit (outcome, decisions, return), fastest wall-rule win (outcome,
    decisions, return, first turn, k)) for the first n evaluation episodes that pursuit
    loses by leaving the area and the wall rule wins."""
    gamma = yaml.safe_load(env.config_yaml)["agent"]["gamma"]
    pursuit = uavroute.BaselinePolicy("pursuit", env)
    names = env.action_names
    hard = [names.index("left"), names.index("right")]
    rows = []
    for i, s in enumerate(env.episode_starts(n)):
        base = fly(env, s, gamma, pursuit)
        if base[0] != "left_area":
            continue
        wins = [fly(env, s, gamma, pursuit, a, k) + (names[a], k) for a in hard for k in range(1, 41)]
        wins = [w for w in wins if w[0] == "success"]
        if wins:
            rows.append((i, base, min(wins, key=lambda w: w[1])))
    return rows, gamma


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/default.yaml")
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--set", action="append", default=[], help="config override, e.g. reward.failure=-20")
    args = ap.parse_args()
    sets = dict(kv.split("=", 1) for kv in args.set)
    env = uavroute.make_env(args.config, **{k: yaml.safe_load(v) for k, v in sets.items()})
    rows, gamma = wall_episodes(env, args.episodes)
    print("| episode | pursuit: outcome, decisions, return | wall rule: decisions, return (first turn × k) |")
    print("|---|---|---|")
    for i, base, best in rows:
        print(f"| {i} | {base[0]}, {base[1]}, {base[2]:.1f} | {best[1]}, {best[2]:.1f} ({best[3]} × {best[4]}) |")
    worse = sum(best[2] < base[2] for _, base, best in rows)
    print(f"\n{len(rows)} episodes pursuit loses at a wall and the wall rule wins; "
          f"in {worse} of them the win is worth less than leaving (γ = {gamma})")


if __name__ == "__main__":
    main()
