"""Why a policy loses the routes another completes: its losses by outcome and phase.

Reads two `trajectories.json` files of the same episodes (`uavroute eval --seed S
--trajectories N` for each policy) and, for every episode the first loses and the
second completes, names the outcome and the phase of the flight where it ended:

- ``start``: on the first leg, within ``--window`` decisions of the start;
- ``after a capture``: within ``--window`` decisions of capturing a waypoint;
- ``circling``: the heading turned through more than a full turn over the last
  ``--loop`` decisions (it looped, near the waypoint or a zone; a full hard turn takes
  46 decisions of 1 s at 200 m/s, a slight one twice that);
- ``en route``: anywhere else.

The first rule that applies names the phase. Prints a Markdown table.

    .venv/bin/python scripts/loss_causes.py runs/net/trajectories.json runs/zrs/trajectories.json
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import sys
from pathlib import Path

PHASES = ("start", "after a capture", "circling", "en route")


def load(path: Path) -> dict[int, dict]:
    try:
        data = json.loads(path.read_text())
        return {e["episode"]: e for e in data["episodes"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        sys.exit(f"{path}: not a trajectories.json from `uavroute eval --trajectories N` ({err})")


def captures(ep: dict) -> list[int]:
    """Decisions at which a waypoint was captured (the batch's rule: within the capture
    radius of the current waypoint, not at the last one)."""
    wps, cap, leg, out = ep.get("waypoints") or [], ep["capture"], 0, []
    for k, p in enumerate(ep["points"][1:], start=1):
        if leg < len(wps) - 1 and math.hypot(p["north"] - wps[leg][0], p["east"] - wps[leg][1]) <= cap:
            leg += 1
            out.append(k)
    return out


def turned(points: list[dict]) -> float:
    """Total heading change along the points, rad (unwrapped, absolute sum of signed steps)."""
    total = 0.0
    for a, b in zip(points, points[1:]):
        d = (b["psi"] - a["psi"] + math.pi) % (2 * math.pi) - math.pi
        total += d
    return abs(total)


def phase(ep: dict, window: int, loop: int) -> str:
    end = len(ep["points"]) - 1
    caps = captures(ep)
    if not caps and end <= window:
        return "start"
    if caps and end - caps[-1] <= window:
        return "after a capture"
    if turned(ep["points"][-loop - 1 :]) > 2 * math.pi:
        return "circling"
    return "en route"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", type=Path, help="trajectories.json of the policy whose losses are examined")
    ap.add_argument("other", type=Path, help="trajectories.json of the policy that completes them")
    ap.add_argument("--window", type=int, default=20, help="decisions after the start or a capture (20)")
    ap.add_argument("--loop", type=int, default=100, help="decisions over which a full turn counts as circling (100)")
    a = ap.parse_args(argv)
    mine, other = load(a.policy), load(a.other)
    shared = sorted(set(mine) & set(other))
    if not shared:
        sys.exit(f"{a.policy} and {a.other} share no episode: evaluate both with the same --seed")
    table: collections.Counter = collections.Counter()
    examples: dict[tuple, list[int]] = collections.defaultdict(list)
    for k in shared:
        if mine[k]["outcome"] != "success" and other[k]["outcome"] == "success":
            key = (mine[k]["outcome"], phase(mine[k], a.window, a.loop))
            table[key] += 1
            examples[key].append(k)
    outcomes = sorted({o for o, _ in table})
    print(f"{sum(table.values())} of {len(shared)} episodes lost by {a.policy} and completed by {a.other}\n")
    print("| phase | " + " | ".join(outcomes) + " | all | episodes (first 5) |")
    print("|---|" + "---|" * (len(outcomes) + 2))
    for ph in PHASES:
        row = [table[(o, ph)] for o in outcomes]
        eps = sorted(sum((examples[(o, ph)] for o in outcomes), []))[:5]
        print(f"| {ph} | " + " | ".join(map(str, row)) + f" | {sum(row)} | {' '.join(map(str, eps))} |")


if __name__ == "__main__":
    main()
