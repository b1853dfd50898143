#!/usr/bin/env python3
"""Env steps/s through Python: the Rust batch (`uavroute` module) against a pure-numpy
step of the same task, random actions, numpy in and numpy out.

    .venv/bin/python scripts/bench_python.py [--seconds 2] [--json out.json]

Rows, interleaved in one run (this VM's speed drifts): the single `gymnasium.Env`,
the vector env at 1, 64 and 1024 envs (NEXT_STEP), the SB3 adapter at 1024, and the
numpy baseline at the same sizes. The numpy step is the default task (five level
maneuvers flown as exact arcs, centered shaping with the step cost, the relative
encoding, uniform starts outside the D_min disk, autoreset); it is checked against the
Rust batch from the same starts before it is timed.
"""
import argparse
import json
import math
import time

import numpy as np

import uavroute


class NumpyBatch:
    """The default task in numpy, batched: exact level arcs (paper eq. 3 with θ = 0)."""

    def __init__(self, n, seed=0, half=25000.0, d_min=1000.0, v0=200.0, g=9.81, ny=3.0,
                 dt=1.0, max_steps=1000, step_cost=0.8):
        self.n, self.half, self.d_min, self.v0, self.dt = n, half, d_min, v0, dt
        self.max_steps, self.step_cost = max_steps, step_cost
        hard = g * math.sqrt(ny * ny - 1.0) / v0
        # level, right, left, slight right, slight left (heading positive West).
        self.omega = np.array([0.0, -hard, hard, -hard / 2, hard / 2])
        self.d_max = 2 * half * math.sqrt(2)
        self.rng = np.random.default_rng(seed)
        self.x, self.z, self.psi = np.zeros(n), np.zeros(n), np.zeros(n)
        self.steps = np.zeros(n, np.int64)
        self.reset_envs(np.ones(n, bool))

    def reset_envs(self, mask):
        idx = np.flatnonzero(mask)
        while idx.size:
            x = self.rng.uniform(-self.half, self.half, idx.size)
            z = self.rng.uniform(-self.half, self.half, idx.size)
            ok = np.hypot(x, z) > self.d_min
            take = idx[ok]
            self.x[take], self.z[take] = x[ok], z[ok]
            self.psi[take] = self.rng.uniform(0, 2 * math.pi, take.size)
            self.steps[take] = 0
            idx = idx[~ok]

    def obs(self):
        d = np.hypot(self.x, self.z)
        rel = np.arctan2(self.z, -self.x) - self.psi
        return np.stack([d / self.d_max, np.sin(rel), np.cos(rel)], 1).astype(np.float32)

    def fly(self, actions):
        w = self.omega[actions]
        psi0 = self.psi
        psi1 = psi0 + w * self.dt
        turning = np.abs(w) * self.dt >= 1e-9
        r = np.where(turning, self.v0 / np.where(turning, w, 1.0), 0.0)
        s0, c0, s1, c1 = np.sin(psi0), np.cos(psi0), np.sin(psi1), np.cos(psi1)
        straight = self.v0 * self.dt
        self.x = self.x + np.where(turning, r * (s1 - s0), straight * c0)
        self.z = self.z + np.where(turning, r * (c1 - c0), -straight * s0)
        self.psi = np.mod(psi1, 2 * math.pi)

    def step(self, actions):
        d0 = np.hypot(self.x, self.z)
        self.fly(actions)
        d1 = np.hypot(self.x, self.z)
        self.steps += 1
        success = d1 <= self.d_min
        left = ~success & ((np.abs(self.x) > self.half) | (np.abs(self.z) > self.half))
        timeout = ~success & ~left & (self.steps >= self.max_steps)
        reward = np.where(success, 1.0, np.where(left, 0.0, (d0 - d1) / (self.v0 * self.dt) - self.step_cost))
        terminated, truncated = success | left, timeout
        obs = self.obs()
        done = terminated | truncated
        if done.any():
            self.reset_envs(done)
        return obs, reward, terminated, truncated


def check_numpy_matches_rust(n=256, steps=50):
    """Same starts, same actions: the numpy positions follow the Rust ones."""
    vec = uavroute.make_vec_env(n)
    starts = vec.episode_starts(n)
    vec.reset(options={"starts": starts})
    nb = NumpyBatch(n)
    nb.x, nb.z, nb.psi = starts[:, 0].copy(), starts[:, 1].copy(), starts[:, 2].copy()
    rng = np.random.default_rng(3)
    for _ in range(steps):
        a = rng.integers(0, 5, n)
        vec.step(a)
        nb.fly(a)
    fs = vec.flight_states()
    live = np.asarray(vec._core.episode_steps()) == steps
    err = np.abs(fs[live, 0] - nb.x[live]).max()
    assert live.sum() > n // 2 and err < 1e-6, f"numpy baseline drifts from Rust by {err} m"


def rate(step, n, seconds, make_actions):
    """Env steps/s of `step` over about `seconds`."""
    calls, t0 = 0, time.perf_counter()
    deadline = t0 + seconds
    while True:
        for _ in range(50):
            step(make_actions())
        calls += 50
        now = time.perf_counter()
        if now >= deadline:
            return calls * n / (now - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=2.0, help="timing per row and round")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds; the median is reported")
    ap.add_argument("--json", help="also write the results here")
    a = ap.parse_args()
    check_numpy_matches_rust()
    rng = np.random.default_rng(0)

    def rows():
        env = uavroute.make_env()
        env.reset(seed=0)
        single_actions = lambda: int(rng.integers(0, 5))  # noqa: E731
        # The single env resets itself only when asked: reset on episode end, as a user does.
        def single_step(act):
            _, _, term, trunc, _ = env.step(act)
            if term or trunc:
                env.reset()
        yield "gymnasium.Env (uavroute.make_env)", 1, single_step, single_actions
        for n in (1, 64, 1024):
            vec = uavroute.make_vec_env(n)
            vec.reset(seed=0)
            acts = rng.integers(0, 5, (64, n))
            it = iter(range(10**12))
            yield f"VectorEnv (uavroute.make_vec_env), {n} envs", n, vec.step, (lambda acts=acts, it=it: acts[next(it) % 64])
        from uavroute.sb3 import make_sb3_vec_env
        sb3 = make_sb3_vec_env(1024)
        sb3.reset()
        acts = rng.integers(0, 5, (64, 1024))
        it = iter(range(10**12))
        yield "SB3 VecEnv (uavroute.sb3), 1024 envs", 1024, sb3.step, (lambda: acts[next(it) % 64])
        for n in (1, 64, 1024):
            nb = NumpyBatch(n)
            acts = rng.integers(0, 5, (64, n))
            it = iter(range(10**12))
            yield f"numpy baseline, {n} envs", n, nb.step, (lambda acts=acts, it=it: acts[next(it) % 64])

    table = {}
    for _ in range(a.rounds):
        for name, n, step, acts in rows():
            table.setdefault(name, []).append(rate(step, n, a.seconds, acts))
    print(f"{'':45s} {'env steps/s (median of ' + str(a.rounds) + ')':>28s}")
    out = {}
    for name, rates in table.items():
        out[name] = float(np.median(rates))
        print(f"{name:45s} {out[name]:>16,.0f}   (range {min(rates):,.0f}-{max(rates):,.0f})")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
