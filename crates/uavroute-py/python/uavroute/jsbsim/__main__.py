"""``python -m uavroute.jsbsim``: the JSBSim check's commands.

    python -m uavroute.jsbsim eval --policy pursuit --episodes 200 --seed 20240607 --jobs 2
    python -m uavroute.jsbsim eval --policy models/default/policy.pt --episodes 200 --baselines
    python -m uavroute.jsbsim report runs/jsbsim/policy-1.json      # again, with the lag-aware reference

See :mod:`uavroute.jsbsim.eval` and docs/jsbsim.md.
"""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    from . import eval as evaluation

    ap = argparse.ArgumentParser(
        prog="python -m uavroute.jsbsim",
        description="The route-guidance task flown by JSBSim's F-16 (fixed) under the project's autopilot.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    ev = sub.add_parser(
        "eval",
        help="uavroute eval's report for a policy flown in JSBSim",
        description="uavroute eval with JSBSim's F-16 as the flight model: the evaluation episodes "
        "flown by the autopilot in parallel processes, reported as uavroute eval reports them.",
    )
    evaluation.add_arguments(ev)
    rep = sub.add_parser(
        "report",
        help="report an earlier eval's episodes again (the lag-aware reference added), flying nothing",
        description="Recomputes the reports and table of a document written by eval from its episodes, "
        "with the current reference and the lag-aware one.",
    )
    evaluation.add_report_arguments(rep)
    args = ap.parse_args(argv)
    try:
        return evaluation.run(args) if args.command == "eval" else evaluation.run_report(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
