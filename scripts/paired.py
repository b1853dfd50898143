#!/usr/bin/env python3
"""Paired comparisons of a policy with every baseline on several evaluation seeds (SPEC §11).

    .venv/bin/python scripts/paired.py POLICY [--config CONFIG] [--seeds 20240607,1,2]
        [--episodes 5000] [--set key=value ...] [--out DIR]

Runs `uavroute eval --policy POLICY --baselines --no-reference --seed S` once per seed
(the episodes of each seed are the same for the policy and every baseline) and pools, per
baseline, the episodes only the policy wins and those only the baseline wins over all
seeds. A claim "A beats B" needs, on every seed, more wins for A, and McNemar's exact
test on the pooled discordant episodes (two-sided binomial test at 1/2) below 0.05.
Writes DIR/paired.json and DIR/paired.md; prints the markdown table.
"""
import argparse
import json
import pathlib
import subprocess
import sys

# The paired test of `uavroute eval`'s report itself (the Rust evaluate::report).
from uavroute import mcnemar_exact

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = ROOT / "target" / "release" / "uavroute"
DEFAULT_SEEDS = "20240607,1,2"


def evaluate(policy, seed, args, out):
    """One `uavroute eval` on `seed`; returns its reports."""
    path = out / f"eval_seed{seed}.json"
    cmd = [str(BIN), "eval", "--policy", policy, "--baselines", "--no-reference",
           "--seed", str(seed), "--episodes", str(args.episodes), "--out", str(path)]
    if args.config:
        cmd += ["--config", args.config]
    for s in args.set:
        cmd += ["--set", s]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"paired: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return json.loads(path.read_text())["reports"]


def pool(per_seed):
    """Per baseline: wins per seed of both sides and the pooled discordant counts."""
    rows = {}
    for seed, reports in per_seed.items():
        policy = reports[0]
        for rep in reports[1:]:
            p = rep["paired"]
            row = rows.setdefault(rep["policy"], {"seeds": {}, "only_policy": 0, "only_baseline": 0})
            row["seeds"][seed] = {"policy_wins": policy["successes"], "baseline_wins": rep["successes"],
                                  "only_policy": p["only_a_wins"], "only_baseline": p["only_b_wins"],
                                  "mean_steps_both": p["mean_steps_both"]}
            row["only_policy"] += p["only_a_wins"]
            row["only_baseline"] += p["only_b_wins"]
    for row in rows.values():
        row["mcnemar_p"] = mcnemar_exact(row["only_policy"], row["only_baseline"])
        more = [s["policy_wins"] > s["baseline_wins"] for s in row["seeds"].values()]
        fewer = [s["policy_wins"] < s["baseline_wins"] for s in row["seeds"].values()]
        row["verdict"] = ("policy better" if all(more) and row["mcnemar_p"] < 0.05 else
                          "baseline better" if all(fewer) and row["mcnemar_p"] < 0.05 else
                          "no significant difference")
    return rows


def markdown(policy, rows, seeds, episodes):
    head = (f"`{policy}` against each baseline, {episodes} episodes on each of the evaluation "
            f"seeds {', '.join(map(str, seeds))}\n\n"
            "| baseline | wins per seed: policy / baseline | only the policy wins / only the baseline (pooled) "
            "| McNemar exact p | mean steps on both-won (first seed): policy / baseline | verdict |\n"
            "|---|---|---|---|---|---|\n")
    lines = []
    for name, row in rows.items():
        per = "; ".join(f"{s['policy_wins']} / {s['baseline_wins']}" for s in row["seeds"].values())
        first = next(iter(row["seeds"].values()))["mean_steps_both"]
        steps = f"{first[0]:.2f} / {first[1]:.2f}" if first else "-"
        lines.append(f"| {name} | {per} | {row['only_policy']} / {row['only_baseline']} | "
                     f"{row['mcnemar_p']:.3g} | {steps} | {row['verdict']} |")
    return head + "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy")
    ap.add_argument("--config", help="task of the baselines (learned policies fly their own)")
    ap.add_argument("--seeds", default=DEFAULT_SEEDS, help=f"evaluation seeds (default {DEFAULT_SEEDS})")
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", type=pathlib.Path, default=None)
    args = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: a comma-separated list of integers")
    if len(seeds) < 3:
        print("paired: note: a claim needs >= 3 evaluation seeds (SPEC §11)", file=sys.stderr)
    out = args.out or ROOT / "runs" / "paired" / pathlib.Path(args.policy).parent.name
    if out.exists() and not out.is_dir():
        ap.error(f"--out {out}: a folder for paired.md, paired.json and the reports, not a file")
    out.mkdir(parents=True, exist_ok=True)
    per_seed = {s: evaluate(args.policy, s, args, out) for s in seeds}
    rows = pool(per_seed)
    md = markdown(args.policy, rows, seeds, args.episodes)
    (out / "paired.json").write_text(json.dumps({"policy": args.policy, "seeds": seeds, "rows": rows}, indent=1))
    (out / "paired.md").write_text(md)
    print(md, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
