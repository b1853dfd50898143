#!/usr/bin/env python3
"""One start flown by a policy in the point mass and in JSBSim's F-16, drawn together.

    .venv/bin/python scripts/plot_jsbsim.py                      # pursuit → docs/img/jsbsim_pursuit.png
    .venv/bin/python scripts/plot_jsbsim.py --policy models/default/policy.pt --episode 12 --out /tmp/p.png

Left: the East–North plane (East right, North up) around the episode, the start (red
dot, heading arrow), the target (green dot) and its D_min circle (blue dashes), the
point mass's path (black) and the F-16's (orange, drawn from the FDM every 0.1 s).
Right: the last kilometres before the D_min circle, zoomed, with the decision points.
The title gives each one's outcome and decisions. The episode: ``--episode J`` of the
evaluation list (eval.seed, or ``--seed``); by default the first one of the first 200
whose target lies behind the aircraft (|Δψ| > 150°) within 4–12 km, so the turn shows.
Needs jsbsim and the built module (scripts/build_python.sh); torch for a .pt policy.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import uavroute  # noqa: E402
from uavroute.jsbsim import FlightState, make_env  # noqa: E402
from uavroute.jsbsim.eval import _make_policy, task_config  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


class _Cfg:
    def __init__(self, text):
        self.config_yaml = text


def pick_episode(starts: np.ndarray) -> int:
    """The first start with the target behind (|Δψ| > 150°) at 4–12 km."""
    for j, (x, z, psi) in enumerate(starts[:, :3]):
        d = math.hypot(x, z)
        psi_t = math.atan2(z, -x)
        dpsi = (psi_t - psi + math.pi) % (2 * math.pi) - math.pi
        if 4000 < d < 12000 and abs(dpsi) > math.radians(150):
            return j
    return 0


def arc(x, z, psi, w, v, dt, n=10):
    """Points of the point mass's closed-form arc over one decision (dψ/dt = w)."""
    t = np.linspace(0.0, dt, n + 1)[1:]
    if w == 0.0:
        return x + v * t * math.cos(psi), z - v * t * math.sin(psi)
    return (x + v / w * (np.sin(psi + w * t) - math.sin(psi)),
            z + v / w * (np.cos(psi + w * t) - math.cos(psi)))


def fly_point_mass(cfg, policy, start, j):
    env = uavroute.UavRouteEnv(cfg)
    _, info = env.reset(options={"start": start})
    policy.begin(j)
    rates = uavroute._native.TaskCore(None, cfg.config_yaml, []).maneuver_turn_rates()
    x, z, _, v, _, psi = env.flight_state()
    path, decisions, k, actions = [(x, z)], [(x, z)], 0, []
    while True:
        a = policy.act(info["raw_obs"], k)
        actions.append(a)
        _, _, term, trunc, info = env.step(a)
        k += 1
        xs, zs = arc(x, z, psi, rates[a], v, env._core.task["dt_s"])
        path.extend(zip(xs, zs))
        x, z, _, v, _, psi = env.flight_state()
        decisions.append((x, z))
        if term or trunc:
            return np.array(path), np.array(decisions), info["outcome"], k, actions


def fly_jsbsim(cfg, policy, start, j, every=12):
    env = make_env(cfg)
    _, info = env.reset(options={"start": start})
    policy.begin(j)
    path = [(env.state.north_m, env.state.east_m)]
    bank = [(0.0, env.state.bank)]
    decisions = list(path)
    ap = env.autopilot
    step, frame = ap.step, [0]

    def recording_step(fdm=None):
        ok = step(fdm)
        frame[0] += 1
        if frame[0] % every == 0:
            s = FlightState.read(env.fdm)
            path.append((s.north_m, s.east_m))
            bank.append((s.t, s.bank))
        return ok

    ap.step = recording_step
    k = 0
    while True:
        a = policy.act(info["raw_obs"], k)
        _, _, term, trunc, info = env.step(a)
        k += 1
        decisions.append((env.state.north_m, env.state.east_m))
        if term or trunc:
            return np.array(path), np.array(decisions), info["outcome"], k, np.array(bank)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default="pursuit", help="a baseline name or an exported policy .pt (default pursuit)")
    ap.add_argument("--config", help="task config (baselines; a .pt flies its sidecar's)")
    ap.add_argument("--episode", type=int, help="evaluation episode index (default: see above)")
    ap.add_argument("--seed", type=int, help="evaluation seed (default eval.seed)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "img" / "jsbsim_pursuit.png"))
    args = ap.parse_args(argv)

    text, _ = task_config(args.policy, args.config, [], None, args.seed)
    cfg = _Cfg(text)
    core = uavroute._native.TaskCore(None, text, [])
    pm_env = uavroute.UavRouteEnv(cfg)
    starts = pm_env.episode_starts(200, core.eval_seed)
    j = pick_episode(starts) if args.episode is None else args.episode
    start = pm_env.episode_starts(j + 1, core.eval_seed)[j]
    pm_path, pm_dec, pm_out, pm_k, pm_actions = fly_point_mass(
        cfg, _make_policy(args.policy, cfg, core.eval_seed), start, j)
    js_path, js_dec, js_out, js_k, js_bank = fly_jsbsim(
        cfg, _make_policy(args.policy, cfg, core.eval_seed), start, j)
    m = min(len(pm_dec), len(js_dec))
    gap = np.hypot(*(pm_dec[:m] - js_dec[:m]).T)

    fig = plt.figure(figsize=(12, 5.6))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.15, 1.0))
    ax = fig.add_subplot(grid[:, 0])
    name = pathlib.Path(args.policy).name
    half, dmin = core.half, core.d_min
    ax.plot(pm_path[:, 1] / 1e3, pm_path[:, 0] / 1e3, "-", color="black", lw=1.4,
            label=f"point mass: {pm_out}, {pm_k} decisions")
    ax.plot(js_path[:, 1] / 1e3, js_path[:, 0] / 1e3, "-", color="tab:orange", lw=1.4,
            label=f"JSBSim F-16: {js_out}, {js_k} decisions")
    ax.add_patch(plt.Circle((0, 0), dmin / 1e3, fill=False, ls="--", color="tab:blue", lw=1.2,
                            label=f"D_min = {dmin / 1e3:g} km"))
    ax.plot([0], [0], "o", color="green", ms=6)
    x0, z0, psi0 = start[:3]
    ax.plot([z0 / 1e3], [x0 / 1e3], "o", color="red", ms=6)
    ax.annotate("", xy=(z0 / 1e3 - 0.6 * math.sin(psi0), x0 / 1e3 + 0.6 * math.cos(psi0)),
                xytext=(z0 / 1e3, x0 / 1e3), arrowprops=dict(arrowstyle="-|>", color="red"))
    ax.add_patch(plt.Rectangle((-half / 1e3, -half / 1e3), 2 * half / 1e3, 2 * half / 1e3,
                               fill=False, color="gray", lw=1))
    pts = np.vstack([pm_path, js_path, [[0.0, 0.0]]]) / 1e3
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, r = (lo + hi) / 2, max(hi - lo) / 2 + 1.5
    ax.set_xlim(c[1] - r, c[1] + r)
    ax.set_ylim(c[0] - r, c[0] + r)
    ax.set_aspect("equal")
    ax.set_xlabel("East (km)")
    ax.set_ylabel("North (km)")
    ax.grid(alpha=0.3)
    ax.set_title(f"evaluation episode {j} (seed {core.eval_seed}); red: start and heading", fontsize=10)
    ax.legend(loc="lower left", fontsize=8)

    ab = fig.add_subplot(grid[0, 1])
    banks = np.degrees(core.maneuver_banks())
    t_pm = np.repeat(np.arange(pm_k + 1), 2)[1:-1]
    ab.plot(t_pm, np.repeat(banks[pm_actions], 2), color="black", lw=1.2, label="point mass (bank γ, instant)")
    ab.plot(js_bank[:, 0], np.degrees(js_bank[:, 1]), color="tab:orange", lw=1.2, label="F-16 (Euler bank φ)")
    ab.set_ylabel("bank (deg, > 0 right)")
    ab.grid(alpha=0.3)
    ab.legend(fontsize=7, loc="best", framealpha=0.9)
    ab.set_title("bank over the episode", fontsize=10)
    ag = fig.add_subplot(grid[1, 1], sharex=ab)
    ag.plot(np.arange(m), gap, ".-", color="tab:purple", ms=3, lw=1)
    ag.set_xlabel("time (s) = decisions")
    ag.set_ylabel("F-16 to point mass (m)")
    ag.grid(alpha=0.3)
    fig.suptitle(f"{name}: point mass vs JSBSim F-16 (autopilot, 200 m/s, 15 000 ft); largest gap at a "
                 f"decision {gap.max():.0f} m", fontsize=11)
    fig.tight_layout()
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"episode {j}: point mass {pm_out} in {pm_k}, JSBSim {js_out} in {js_k}; "
          f"largest gap at a decision {gap.max():.1f} m; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
