#!/usr/bin/env python3
"""Headroom of a mission task: how many episodes no policy can complete, and each
baseline's losses beyond them.

    .venv/bin/python scripts/headroom.py [CONFIG] [--seeds 711,712,713] [--episodes 5000]
        [--horizon 25] [--budget 10000000] [--out DIR]

An episode is `lost` when every sequence of the task's maneuvers from its start enters
a no-fly zone or leaves the area within `--horizon` decisions before completing it
(`uavroute.lost_on_the_way`: a depth-first search of the exact arcs the simulation
flies), so no policy of this task completes it; `undecided` when the search needed more
than `--budget` decisions. Every baseline that applies to the task (`uavroute.baselines`)
flies the same episodes (`uavroute.evaluate`); a baseline that completes a `lost`
episode would disprove the search, and the script stops with an error naming it.
Writes DIR/headroom.json and DIR/headroom.md; prints the markdown table.
"""
import argparse
import json
import pathlib
import sys

import numpy as np

import uavroute

ROOT = pathlib.Path(__file__).resolve().parents[1]


def seed_list(text):
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        sys.exit(f"headroom.py: --seeds takes comma-separated integers, got '{text}'")
    if not seeds or min(seeds) < 0:
        sys.exit(f"headroom.py: --seeds needs one or more seeds >= 0, got '{text}'")
    return seeds


def one_seed(config, seed, args):
    """Verdicts and every baseline's outcomes on one evaluation seed."""
    verdicts = np.array(uavroute.lost_on_the_way(config, episodes=args.episodes, seed=seed,
                                                 horizon=args.horizon, budget=args.budget))
    runs = {}
    for name in uavroute.baselines(config):
        r = uavroute.evaluate(name, config, episodes=args.episodes, seed=seed, reference=False)
        won = np.asarray(r["outcomes"]) == "success"
        bad = np.flatnonzero(won & (verdicts == "lost"))
        if bad.size:
            sys.exit(f"headroom.py: {name} completes episode(s) {bad[:5].tolist()} of seed {seed} that the "
                     "search calls lost: the search is wrong, please report it")
        runs[name] = {"won": won, "steps": np.asarray(r["steps"])}
    return verdicts, runs


def table(per_seed, episodes):
    names = list(per_seed[0][1])
    lost = [int((v == "lost").sum()) for v, _ in per_seed]
    undecided = [int((v == "undecided").sum()) for v, _ in per_seed]
    rows, doc = [], {"episodes_per_seed": episodes, "lost": lost, "undecided": undecided, "baselines": {}}
    every_loses = [np.logical_and.reduce([~r["won"] for r in runs.values()]) & (v != "lost")
                   for v, runs in per_seed]
    for name in names:
        won = [int(runs[name]["won"].sum()) for _, runs in per_seed]
        beyond = [int((~runs[name]["won"] & (v != "lost")).sum()) for v, runs in per_seed]
        doc["baselines"][name] = {"completed": won, "lost_beyond_proven": beyond}
        rows.append(f"| `{name}` | {' / '.join(map(str, won))} | {' / '.join(map(str, beyond))} |")
    doc["lost_by_every_baseline_not_proven"] = [int(e.sum()) for e in every_loses]
    head = (f"Episodes per seed: {episodes}; proven lost (no maneuver sequence survives): "
            f"{' / '.join(map(str, lost))}; undecided: {' / '.join(map(str, undecided))}; "
            f"lost by every baseline but not proven lost: "
            f"{' / '.join(map(str, doc['lost_by_every_baseline_not_proven']))}\n\n"
            "| baseline | completed per seed | lost beyond the proven-lost, per seed |\n|---|---|---|\n")
    return head + "\n".join(rows) + "\n", doc


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", nargs="?", default=str(ROOT / "configs" / "route_zones.yaml"))
    ap.add_argument("--seeds", default="711,712,713")
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--horizon", type=int, default=25)
    ap.add_argument("--budget", type=int, default=10_000_000)
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "runs" / "headroom")
    args = ap.parse_args()
    if args.episodes < 1 or not 1 <= args.horizon <= 10_000 or args.budget < 1:
        ap.error(f"--episodes and --budget must be >= 1 and --horizon in 1..10000, got {args.episodes}, "
                 f"{args.budget}, {args.horizon}")
    seeds = seed_list(args.seeds)
    try:
        per_seed = [one_seed(args.config, s, args) for s in seeds]
    except (ValueError, FileNotFoundError, OverflowError) as e:
        ap.error(str(e))
    md, doc = table(per_seed, args.episodes)
    doc.update(config=str(args.config), seeds=seeds, horizon=args.horizon, budget=args.budget)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        for name, text in (("headroom.md", md), ("headroom.json", json.dumps(doc, indent=2))):
            tmp = args.out / (name + ".tmp")
            tmp.write_text(text)
            tmp.replace(args.out / name)
    except OSError as e:
        sys.exit(f"headroom.py: cannot write into '{args.out}': {e}")
    print(md, end="")


if __name__ == "__main__":
    main()
