#!/usr/bin/env python3
"""Fly one episode with an exported uavroute policy, in a few lines of NumPy physics.

    python scripts/fly_policy.py policy.pt [--seed 0]

The policy takes raw observations of shape [B, R] -- the fields its sidecar lists in
`raw_fields`: (D_T m, psi_T rad, psi rad), plus the position relative to the target
(dx North m, dz East m) for the `area` encoding; angles in any range -- and returns
Q-values [B, A]; the encoding is inside. The physics is the closed-form
coordinated level turn of SPEC §1: x North, z East, heading psi from North, positive
towards West, turn rate -Ny g sin(gamma) / v.
"""
import argparse
import json
import pathlib

import numpy as np
import torch


def observe(x, z, psi, fields):
    """Raw observation of a UAV at (x, z) heading psi; the target is the origin."""
    values = {"d_t_m": np.hypot(x, z), "psi_t_rad": np.arctan2(z, -x), "psi_rad": psi,
              "dx_north_m": x, "dz_east_m": z}
    return [values[f] for f in fields]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("policy", type=pathlib.Path)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    policy = torch.jit.load(str(args.policy))
    side = json.loads(args.policy.with_suffix(".json").read_text())
    t = side["task"]
    rates = [-m["ny"] * t["g"] * np.sin(np.radians(m["gamma_deg"])) / t["v0"] for m in side["maneuvers"]]

    rng = np.random.default_rng(args.seed)
    half = t["area_size"] / 2
    while True:
        x, z = rng.uniform(-half, half, size=2)
        if np.hypot(x, z) > t["d_min"]:
            break
    psi = rng.uniform(0, 2 * np.pi)
    v, dt = t["v0"], t["dt"]
    outcome = "timeout"
    for step in range(1, t["max_steps"] + 1):
        with torch.no_grad():
            q = policy(torch.tensor([observe(x, z, psi, side["raw_fields"])], dtype=torch.float32))
        w = rates[int(q.argmax(1))]
        psi1 = psi + w * dt
        if abs(w) < 1e-12:
            x, z = x + v * dt * np.cos(psi), z - v * dt * np.sin(psi)
        else:
            x, z = x + v / w * (np.sin(psi1) - np.sin(psi)), z + v / w * (np.cos(psi1) - np.cos(psi))
        psi = psi1
        if np.hypot(x, z) <= t["d_min"]:
            outcome = "success"
            break
        if abs(x) > half or abs(z) > half:
            outcome = "left_area"
            break
    print(f"outcome {outcome} after {step} steps ({side['actions']})")


if __name__ == "__main__":
    main()
