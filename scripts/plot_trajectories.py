#!/usr/bin/env python3
"""Trajectory figure in the style of the paper's Fig. 10, from `uavroute eval --trajectories N`.

    python scripts/plot_trajectories.py trajectories.json --out docs/img/trajectories [--episodes 0 1 2 3]

Top row: the path in the East-North plane (East right, North up), coloured by maneuver,
with the start (red dot), the target (green dot) and its D_min circle (blue dashes);
with the approach scenario the required arrival heading psi_f as a green arrow at the
target, with wind the wind as a black arrow in the corner (labelled with its speed); on
a route the waypoints (numbered) and their capture circles, with no-fly zones the zones
(red discs).
Bottom row: the reward of every step. Writes <out>.png and <out>.svg.
"""
import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLORS = ["tab:gray", "tab:red", "tab:blue", "tab:orange", "tab:cyan", "tab:purple", "tab:green"]


def east_north(psi):
    """Unit vector of heading psi (from North, positive West) in the (East, North) plot."""
    return -np.sin(psi), np.cos(psi)


def draw_mission(ax, e):
    """The episode's waypoints with capture circles, and its no-fly zones."""
    for k, (north, east) in enumerate(e.get("waypoints") or []):
        ax.add_patch(plt.Circle((east / 1000, north / 1000), e["capture"] / 1000, fill=False, ls="--", color="blue"))
        ax.annotate(str(k + 1), (east / 1000, north / 1000), color="blue", ha="center", va="center", fontsize=9)
    for north, east, radius in e.get("zones") or []:
        ax.add_patch(plt.Circle((east / 1000, north / 1000), radius / 1000, color="red", alpha=0.25))


def draw_scenario(ax, e, span_km):
    """The episode's psi_f (arrow at the target) and wind (arrow in the corner)."""
    if e.get("psi_f") is not None:
        dx, dy = east_north(e["psi_f"])
        L = 0.12 * span_km
        ax.annotate("", xy=(L * dx, L * dy), xytext=(0, 0),
                    arrowprops=dict(arrowstyle="-|>", color="green", lw=2))
    if e.get("wind") is not None:
        speed, direction = e["wind"]
        dx, dy = east_north(direction)
        c, L = (0.12, 0.88), 0.07
        ax.annotate("", xy=(c[0] + L * dx, c[1] + L * dy), xytext=(c[0] - L * dx, c[1] - L * dy),
                    xycoords="axes fraction", arrowprops=dict(arrowstyle="-|>", color="black", lw=2))
        ax.text(c[0], c[1] - 0.11, f"wind {speed:.0f} m/s", transform=ax.transAxes,
                ha="center", fontsize=8)


def pick(episodes, n):
    """Representative episodes: failures of each cause first, then wins of varied length."""
    chosen, causes = [], set()
    for e in episodes:
        if e["outcome"] != "success" and e["outcome"] not in causes and len(chosen) < n // 2:
            chosen.append(e)
            causes.add(e["outcome"])
    wins = sorted((e for e in episodes if e["outcome"] == "success"), key=lambda e: e["steps"])
    if wins:
        for q in np.linspace(0.1, 0.9, n - len(chosen)):
            e = wins[int(q * (len(wins) - 1))]
            if e not in chosen:
                chosen.append(e)
    return chosen[:n]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trajectories")
    ap.add_argument("--out", default="trajectories")
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--episodes", type=int, nargs="*")
    args = ap.parse_args()
    doc = json.load(open(args.trajectories))
    eps = doc["episodes"]
    if args.episodes:
        eps = [e for e in eps if e["episode"] in args.episodes]
    else:
        eps = pick(eps, args.n)
    names = doc["actions"]
    fig, axes = plt.subplots(2, len(eps), figsize=(4.2 * len(eps), 7.6), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1.3]})
    for k, e in enumerate(eps):
        pts = e["points"]
        north = np.array([p["north"] for p in pts])
        east = np.array([p["east"] for p in pts])
        acts = [p["action"] for p in pts]
        ax = axes[0][k]
        for i in range(1, len(pts)):
            a = acts[i]
            ax.plot(east[i - 1:i + 1] / 1000, north[i - 1:i + 1] / 1000, color=COLORS[a % len(COLORS)], lw=1.8)
        ax.plot(east[0] / 1000, north[0] / 1000, "o", color="red", ms=7)
        ax.plot(0, 0, "o", color="green", ms=7)
        circle = plt.Circle((0, 0), doc["d_min"] / 1000, fill=False, ls="--", color="blue")
        ax.add_patch(circle)
        span = max(np.ptp(east), np.ptp(north), 2 * doc["d_min"]) / 1000
        draw_scenario(ax, e, span)
        draw_mission(ax, e)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("East (km)")
        ax.set_ylabel("North (km)")
        ref = e.get("reference_s")
        ref_txt = f", reference {ref / doc['dt']:.0f}" if ref else ""
        ax.set_title(f"episode {e['episode']}: {e['outcome']}\n{e['steps']} steps{ref_txt}", fontsize=10)
        ax.grid(alpha=0.3)
        rew = [p["reward"] for p in pts[1:]]
        axes[1][k].plot(np.arange(1, len(rew) + 1) * doc["dt"], rew, color="tab:blue")
        axes[1][k].axhline(1.0, color="green", ls=":", lw=1)
        axes[1][k].set_xlabel("time (s)")
        axes[1][k].set_ylabel("reward")
        axes[1][k].grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=COLORS[i % len(COLORS)], lw=2, label=n) for i, n in enumerate(names)]
    # A single panel is narrow: wrap the legend onto a few rows there.
    ncol = len(names) if len(eps) > 1 else min(len(names), 3)
    fig.legend(handles=handles, loc="upper center", ncol=ncol, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.95 if len(eps) > 1 else 0.9))
    for ext in ("png", "svg"):
        fig.savefig(f"{args.out}.{ext}", dpi=110)
    print(f"wrote {args.out}.png and {args.out}.svg")


if __name__ == "__main__":
    main()
