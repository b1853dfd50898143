#!/usr/bin/env python3
"""The floor of a JSBSim evaluation: one 120 Hz frame of the F-16, split into
`fdm.run()` (JSBSim's C++ FDM, its fly-by-wire included) and the autopilot's `update`,
each timed apart within the same frames of a 30° turn flown by the autopilot, a fresh
trimmed FDM per round. Prints µs per frame, median over the rounds.

    .venv/bin/python scripts/bench_jsbsim.py [--frames 6000] [--rounds 5]

The autopilot's share bounds what any faster autopilot can gain per core at 120 Hz:
with it free, a frame still costs `fdm.run()` (docs/jsbsim.md).
"""
import argparse
import math
import statistics
import time

from uavroute.jsbsim.aircraft import trimmed_fdm
from uavroute.jsbsim.autopilot import Autopilot


def one_round(frames):
    """µs per frame in `Autopilot.update` and in `fdm.run()`, timed apart on a fresh
    trimmed FDM flying a 30° turn under the autopilot (a representative flight state)."""
    fdm = trimmed_fdm()
    pilot = Autopilot(fdm)
    pilot.command_maneuver(math.radians(30.0))
    clock = time.perf_counter
    t_update = t_run = 0.0
    for _ in range(frames):
        t0 = clock()
        pilot.update(fdm)
        t1 = clock()
        fdm.run()
        t_run += clock() - t1
        t_update += t1 - t0
    return t_update / frames * 1e6, t_run / frames * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=6000)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    rows = {"fdm.run()": [], "Autopilot.update": [], "a frame (both)": []}
    for _ in range(a.rounds):
        update, run = one_round(a.frames)
        rows["fdm.run()"].append(run)
        rows["Autopilot.update"].append(update)
        rows["a frame (both)"].append(update + run)
    med = {k: statistics.median(v) for k, v in rows.items()}
    for k, v in med.items():
        print(f"{k:26s} {v:6.1f} µs per frame (rounds: {', '.join(f'{x:.1f}' for x in rows[k])})")
    frame, run = med["a frame (both)"], med["fdm.run()"]
    print(f"fdm.run() is {100 * run / frame:.0f} % of a frame: an autopilot that cost nothing "
          f"would make a frame {frame / run:.2f}x faster at 120 Hz")


if __name__ == "__main__":
    main()
