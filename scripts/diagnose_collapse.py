#!/usr/bin/env python3
"""Evidence for docs/stability.md: what the critic believes about the orbit around the
target before and after a collapse of the greedy policy.

    uavroute train --set logging.heldout_snapshots=true --set training.heldout_every=50 --out RUN
    .venv/bin/python scripts/diagnose_collapse.py RUN --out docs/img/collapse

Finds the last held-out evaluation at >= 95 % before the first one below 90 % ("before")
and that first collapsed one ("after"), loads both snapshot networks (snapshots/epN.pt),
and writes
  OUT_q.png      Q of every maneuver for the target abeam to the left at 1-4 km
                 (the relative encoding sees a circular orbit as one state), and the
                 value the greedy policy's orbit really has;
  OUT_fly.png    distance to the target when each network flies from the same starts;
  OUT_share.png  share of the last 10 000 env steps spent in episodes that time out
                 (what the replay memory of 10 000 transitions holds) next to the
                 held-out success;
  OUT.json       the numbers behind the figures.
Works for every encoding and scenario of the run's config: the states, flights and
outcomes come from the trainer's Rust task through the Python module (`uavroute`); only
the network's forward pass is computed here, in torch, from the snapshot's weights.
"""
import argparse
import csv
import json
import math
import pathlib

import numpy as np
import torch
import uavroute
import yaml


def load_net(path, dueling):
    """The online network of a snapshot (snapshots/epN.pt) as a function from encoded
    observations (numpy, (n, obs_dim)) to Q-values (numpy, (n, actions)): the
    trainer's critic, relu(x W + b) per layer and, with agent.dueling, Q = V + A - mean A."""
    sd = torch.jit.load(str(path)).state_dict()
    layers = []
    k = 0
    while f"online|l{k}|weight" in sd or f"online.l{k}.weight" in sd:
        w = sd.get(f"online|l{k}|weight", sd.get(f"online.l{k}.weight")).float()
        b = sd.get(f"online|l{k}|bias", sd.get(f"online.l{k}.bias")).float()
        layers.append((w, b))
        k += 1

    def q_values(obs):
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        with torch.no_grad():
            for i, (w, b) in enumerate(layers):
                x = torch.nn.functional.linear(x, w, b)
                if i < len(layers) - 1:
                    x = x.relu()
            if dueling:
                v, adv = x[:, :1], x[:, 1:]
                x = v + adv - adv.mean(dim=1, keepdim=True)
        return x.numpy().astype(np.float64)

    return q_values


def start_rows(env, poses):
    """Start rows (env.start_fields) for (north, east, heading) poses; the scenarios'
    columns (psi_f, wind), if any, are 0."""
    rows = np.zeros((len(poses), len(env.start_fields)))
    rows[:, :3] = poses
    return rows


def fly(env, q_values, start):
    """Greedy episode of the network in the env (the trainer's flight model, encoding
    and termination); returns the distances to the target and the outcome."""
    obs, _ = env.reset(options={"start": start})
    dist = [math.hypot(start[0], start[1])]
    while True:
        a = int(np.argmax(q_values(obs[None])[0]))
        obs, _, terminated, truncated, info = env.step(a)
        north, east = env.flight_state()[:2]
        dist.append(math.hypot(north, east))
        if terminated or truncated:
            return dist, info["outcome"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=pathlib.Path)
    ap.add_argument("--out", type=pathlib.Path, required=True, help="prefix of the output files")
    a = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = yaml.safe_load((a.run / "config.yaml").read_text())
    env = uavroute.make_env(a.run / "config.yaml")
    task = env._core.task
    half, d_min = task["area_half_m"], task["d_min_m"]
    gamma = cfg.get("agent", {}).get("gamma", 0.99)
    step_cost = cfg.get("reward", {}).get("step_cost", 0.0)
    dueling = bool(cfg.get("agent", {}).get("dueling", False))
    with open(a.run / "heldout.csv") as f:
        rows = [(int(r["episode"]), float(r["success_rate"])) for r in csv.DictReader(f)]
    snaps = {int(p.stem[2:]): p for p in (a.run / "snapshots").glob("ep*.pt")}
    after_i = next((i for i, (_, s) in enumerate(rows) if s < 0.90 and any(t >= 0.95 for _, t in rows[:i])), None)
    if after_i is None:
        raise SystemExit(f"{a.run}: no collapse (no held-out evaluation < 90 % after one >= 95 %)")
    before_i = max(i for i in range(after_i) if rows[i][1] >= 0.95)
    (eb, sb), (ea, sa) = rows[before_i], rows[after_i]
    nets = {"before": load_net(snaps[eb], dueling), "after": load_net(snaps[ea], dueling)}
    names = [n.replace("_", " ") for n in env.action_names]

    # 1. Q along the abeam line: the UAV d East of the target heading North, so the
    #    target lies 90 deg to the left; at d = the hard-turn radius a hard left turn
    #    circles the target forever (the relative encoding sees the whole circle as
    #    this one state).
    dists = np.linspace(1000.0, 4000.0, 61)
    abeam = uavroute.make_vec_env(len(dists), a.run / "config.yaml")
    states, _ = abeam.reset(options={"starts": start_rows(abeam, [(0.0, d, 0.0) for d in dists])})
    qs = {k: q(states) for k, q in nets.items()}
    orbit_value = -step_cost / (1 - gamma)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, (k, q) in zip(axes, qs.items()):
        for j in range(q.shape[1]):
            ax.plot(dists / 1000, q[:, j], label=names[j] if j < len(names) else f"a{j}")
        ax.axhline(orbit_value, color="k", ls=":", lw=1, label="true value of orbiting")
        ax.axvline(task["turn_radius_m"] / 1000, color="grey", ls="--", lw=1, label="hard-turn radius")
        ax.set_title(f"{k} the collapse: episode {eb if k == 'before' else ea} "
                     f"(held-out {100 * (sb if k == 'before' else sa):.1f} %)", fontsize=9)
        ax.set_xlabel("distance to the target, target 90° to the left (km)")
    axes[0].set_ylabel("Q(s, a)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{a.out}_q.png", dpi=120)

    # 2. Fly both from the same starts.
    rng = np.random.default_rng(0)
    starts = start_rows(env, [(rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(0, 2 * math.pi))
                              for _ in range(12)])
    fig, ax = plt.subplots(figsize=(7, 3.8))
    outcomes = {}
    for k, style in [("before", "-"), ("after", "--")]:
        outcomes[k] = []
        for s in starts:
            d, o = fly(env, nets[k], s)
            outcomes[k].append(o)
            ax.plot(np.array(d) / 1000, style, lw=0.8, color="C0" if k == "before" else "C3")
    ax.set_yscale("log")
    ax.axhline(d_min / 1000, color="g", lw=1)
    ax.set_xlabel("decision step")
    ax.set_ylabel("distance to the target (km)")
    ax.set_title("12 starts flown by the network before (blue) and after (red, dashed) the collapse", fontsize=9)
    fig.tight_layout()
    fig.savefig(f"{a.out}_fly.png", dpi=120)

    # 3. What the replay memory holds: share of recent env steps from time-out episodes.
    with open(a.run / "episodes.csv") as f:
        eps = [(int(r["episode"]), int(r["length"]), r["outcome"]) for r in csv.DictReader(f)]
    share, window, cap = [], [], cfg.get("replay", {}).get("capacity", 10000)
    total = 0
    for e, length, o in eps:
        window.append((length, o == "timeout"))
        total += length
        while total - window[0][0] >= cap:
            total -= window.pop(0)[0]
        share.append((e, sum(l for l, t in window if t) / max(1, total)))
    fig, ax = plt.subplots(figsize=(7, 3.8))
    e, s = zip(*share)
    ax.plot(e, [100 * v for v in s], color="C3", lw=0.8, label="time-out share of the last replay.capacity env steps")
    he, hs = zip(*rows)
    ax.plot(he, [100 * v for v in hs], "o-", color="C0", ms=3, label="held-out greedy success")
    ax.set_xlabel("training episode")
    ax.set_ylabel("%")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{a.out}_share.png", dpi=120)

    summary = {
        "run": str(a.run), "before_episode": eb, "before_heldout": sb, "after_episode": ea, "after_heldout": sa,
        "orbit_true_value": orbit_value,
        "abeam_q": {k: {f"{d:.0f}": [round(float(v), 3) for v in row] for d, row in zip(dists[::10], q[::10])}
                    for k, q in qs.items()},
        "fly_outcomes": outcomes,
    }
    pathlib.Path(f"{a.out}.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
