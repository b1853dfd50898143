#!/usr/bin/env python3
"""Summary tables and figures of an experiment grid made by scripts/experiments.sh.

    python scripts/summarize.py runs/experiments [--img DIR]

Writes DIR/../results_tables.md (one Markdown table per experiment: mean and min-max
over seeds of each figure) and one learning-curve figure per experiment.
"""
import argparse
import collections
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import plot_curves  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

TITLES = {
    "paper": "1. Paper reproduction (configs/paper.yaml)",
    "per_vs_uer": "2. PER vs UER (paper Fig. 8)",
    "beta0": "3. β0 sweep (paper Fig. 9)",
    "reward": "4. Reward shaping: paper vs centered",
    "observation": "5. Observation encoding: paper vs relative",
    "best": "6. Best configuration (configs/default.yaml)",
}


def fmt(vals, scale=1.0, prec=2, pct=False):
    vals = [v for v in vals if v is not None]
    if not vals:
        return "–"
    m = sum(vals) / len(vals) * scale
    unit = "%" if pct else ""
    if len(vals) == 1:
        return f"{m:.{prec}f}{unit}"
    return f"{m:.{prec}f}{unit} ({min(vals) * scale:.{prec}f}–{max(vals) * scale:.{prec}f})"


def row(label, runs):
    reps = [json.load(open(d / "eval.json"))["reports"][0] for d in runs]
    sums = [json.load(open(d / "summary.json")) for d in runs]
    ref = [r.get("reference") or {} for r in reps]
    tr = [(g.get("time_ratio") or {}).get("mean") for g in ref]
    cells = [
        label,
        str(len(runs)),
        fmt([r["success_rate"] for r in reps], 100, 2, True),
        fmt([r["failures"].get("left_area", 0) for r in reps], 1, 1),
        fmt([r["failures"].get("timeout", 0) for r in reps], 1, 1),
        fmt([(r["steps_to_success"] or {}).get("mean") for r in reps], 1, 1),
        fmt([g.get("success_among_winnable") for g in ref], 100, 2, True),
        fmt(tr, 1, 3),
        fmt([s["episodes_to_90"] for s in sums], 1, 0),
        fmt([s["rolling_success"] for s in sums], 100, 1, True),
        fmt([(r.get("latency") or {}).get("single_p50_us") for r in reps], 1, 1),
        fmt([s["wall_s"] for s in sums], 1, 0),
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = ("| variant | seeds | success (5000 eval) | left_area | timeout | steps to success | "
          "success where winnable | time / reference | episodes to 90 % rolling | final rolling | "
          "latency p50 µs | train wall s |\n|" + "---|" * 12)


def baseline_rows(root):
    out = []
    for b in ("pursuit", "random"):
        p = root / "baselines" / f"{b}.json"
        if not p.exists():
            continue
        r = json.load(open(p))["reports"][0]
        g = r.get("reference") or {}
        steps = (r["steps_to_success"] or {}).get("mean")
        tr = (g.get("time_ratio") or {}).get("mean")
        cells = [f"{b} (baseline)", "–", f"{100 * r['success_rate']:.2f}%", str(r["failures"].get("left_area", 0)),
                 str(r["failures"].get("timeout", 0)), "–" if steps is None else f"{steps:.1f}",
                 f"{100 * g.get('success_among_winnable', 0):.2f}%", "–" if tr is None else f"{tr:.3f}",
                 "–", "–", "–", "–"]
        out.append("| " + " | ".join(cells) + " |")
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root", type=pathlib.Path)
    ap.add_argument("--img", type=pathlib.Path)
    args = ap.parse_args()
    img = args.img or args.root / "img"
    img.mkdir(parents=True, exist_ok=True)
    grid = collections.OrderedDict()
    for line in open(args.root / "manifest.tsv"):
        exp, var, seed, d = line.rstrip("\n").split("\t")
        grid.setdefault(exp, collections.OrderedDict()).setdefault(var, []).append(pathlib.Path(d))
    lines = []
    for exp, variants in grid.items():
        done = {v: [d for d in ds if (d / "eval.json").exists()] for v, ds in variants.items()}
        lines += [f"### {TITLES.get(exp, exp)}", "", HEADER]
        lines += [row(v, ds) for v, ds in done.items() if ds]
        lines += baseline_rows(args.root) + [""]
        fig_groups = [f"{v}=" + ",".join(str(d) for d in ds) for v, ds in done.items() if ds]
        if fig_groups:
            sys.argv = ["plot_curves.py", *fig_groups, "--out", str(img / f"curves_{exp}"), "--title", TITLES.get(exp, exp)]
            plot_curves.main()
            plt.close("all")
            lines += [f"![{exp}](img/curves_{exp}.png)", ""]
    out = args.root / "results_tables.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
