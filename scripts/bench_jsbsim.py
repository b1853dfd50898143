#!/usr/bin/env python3
"""The floor of a JSBSim evaluation: one 120 Hz frame of the F-16, `fdm.run()` alone
(JSBSim's C++ FDM, its fly-by-wire included) against the autopilot's `update` alone and
a whole `Autopilot.step` (update, then run), interleaved in rounds on one trimmed FDM in
a 30° turn (this VM's speed drifts). Prints µs per frame, median over the rounds.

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


def per_frame(fn, frames):
    t = time.perf_counter()
    for _ in range(frames):
        fn()
    return (time.perf_counter() - t) / frames * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=6000)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    fdm = trimmed_fdm()
    pilot = Autopilot(fdm)
    pilot.command_maneuver(math.radians(30.0))
    rows = {"fdm.run() alone": [], "Autopilot.update alone": [], "Autopilot.step (a frame)": []}
    for _ in range(a.rounds):
        rows["fdm.run() alone"].append(per_frame(fdm.run, a.frames))
        rows["Autopilot.update alone"].append(per_frame(pilot.update, a.frames))
        rows["Autopilot.step (a frame)"].append(per_frame(pilot.step, a.frames))
    med = {k: statistics.median(v) for k, v in rows.items()}
    for k, v in med.items():
        print(f"{k:26s} {v:6.1f} µs per frame (rounds: {', '.join(f'{x:.1f}' for x in rows[k])})")
    frame, run = med["Autopilot.step (a frame)"], med["fdm.run() alone"]
    print(f"fdm.run() is {100 * run / frame:.0f} % of a frame: an autopilot that cost nothing "
          f"would make a frame {frame / run:.2f}x faster at 120 Hz")


if __name__ == "__main__":
    main()
