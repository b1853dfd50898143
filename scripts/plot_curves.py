#!/usr/bin/env python3
"""Learning curves from run folders (the paper's Fig. 8 and 9), read from the CSV
mirrors of the TensorBoard scalars.

    python scripts/plot_curves.py runs/a runs/b --labels PER UER --out docs/img/curves

Left: rolling success over the last 100 episodes vs episode. Right: training loss vs
gradient step (smoothed). Several seeds of one variant can be given as a glob-like
group `label=dir1,dir2,...`: the mean is drawn with the min-max band.
"""
import argparse
import csv
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def column(path, x, y):
    rows = list(csv.DictReader(open(path)))
    return np.array([float(r[x]) for r in rows]), np.array([float(r[y]) for r in rows])


def smooth(v, w):
    if len(v) < w:
        return v
    return np.convolve(v, np.ones(w) / w, mode="valid")


def groups(args):
    out = []
    for i, spec in enumerate(args.runs):
        if "=" in spec:
            label, dirs = spec.rsplit("=", 1)
            dirs = dirs.split(",")
        else:
            label = args.labels[i] if args.labels and i < len(args.labels) else pathlib.Path(spec).name
            dirs = [spec]
        out.append((label, [pathlib.Path(d) for d in dirs]))
    return out


def band(ax, series, label):
    n = min(len(s[1]) for s in series)
    x = series[0][0][:n]
    ys = np.stack([s[1][:n] for s in series])
    line, = ax.plot(x, ys.mean(0), label=label, lw=1.4)
    if len(series) > 1:
        ax.fill_between(x, ys.min(0), ys.max(0), color=line.get_color(), alpha=0.2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--labels", nargs="*")
    ap.add_argument("--out", default="curves")
    ap.add_argument("--title", default="")
    args = ap.parse_args()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for label, dirs in groups(args):
        band(a1, [column(d / "episodes.csv", "episode", "rolling_success") for d in dirs], label)
        loss = []
        for d in dirs:
            x, y = column(d / "learner.csv", "grad_step", "loss")
            loss.append((x[len(x) - len(smooth(y, 10)):], smooth(y, 10)))
        band(a2, loss, label)
    a1.set_xlabel("episode")
    a1.set_ylabel("rolling success (last 100 episodes)")
    a1.set_ylim(0, 1.02)
    a1.grid(alpha=0.3)
    a1.legend()
    a2.set_xlabel("gradient step")
    a2.set_ylabel("training loss (smoothed)")
    a2.set_yscale("log")
    a2.grid(alpha=0.3)
    if args.title:
        fig.suptitle(args.title)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(f"{args.out}.{ext}", dpi=110)
    print(f"wrote {args.out}.png and {args.out}.svg")


if __name__ == "__main__":
    main()
