#!/usr/bin/env python3
"""Fly episodes with an exported uavroute policy from Python.

    python scripts/fly_policy.py policy.pt [--seed 0] [--episodes 1]

The policy is `uavroute export`'s pair: the TorchScript network (raw observations
[B, R] -- the fields its sidecar lists in `raw_fields`, which the env hands over as
`info["raw_obs"]`; the encoding is inside -- to Q-values [B, A]) and its `.json`
sidecar. `uavroute.load_policy` decides as `uavroute eval` does: the argmax of the
Q-values, behind the safety filter where the sidecar names one. The episodes are flown
by the Python module's env (`uavroute.make_env` with the sidecar's config: the task and
flight model the policy was trained on, Rust code), so any export flies: the paper's
task, roll dynamics, approach headings, wind, routes and zones. `--seed S` gives the
env's episode starts under seed S (later episodes continue its stream).
"""
import argparse
import pathlib
import sys

import uavroute


def fly(env, policy, seed=None):
    """One episode; returns (outcome, decisions, return)."""
    _, info = env.reset(seed=seed)
    policy.begin_episode()
    steps, ret = 0, 0.0
    while True:
        _, r, terminated, truncated, info = env.step(policy.act(info["raw_obs"]))
        steps += 1
        ret += r
        if terminated or truncated:
            return info["outcome"], steps, ret


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy", type=pathlib.Path, help="exported policy .pt (with its .json sidecar)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the episode starts (default 0)")
    ap.add_argument("--episodes", type=int, default=1, help="episodes to fly (default 1)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    try:
        policy = uavroute.load_policy(args.policy)
        env = uavroute.make_env(policy.config)
    except (FileNotFoundError, ValueError) as e:
        print(f"fly_policy: {e}", file=sys.stderr)
        return 2
    side = policy.sidecar
    if env.raw_fields != side["raw_fields"] or env.action_names != side["actions"]:
        print(f"fly_policy: the sidecar's task observes {env.raw_fields} with actions {env.action_names}, "
              f"not the policy's {side['raw_fields']} / {side['actions']}: export it again", file=sys.stderr)
        return 2
    walls = (side.get("filter") or {}).get("walls", "none")
    print(f"{args.policy}: actions {side['actions']}, raw fields {side['raw_fields']}, "
          f"safety filter {walls}")
    for k in range(args.episodes):
        outcome, steps, ret = fly(env, policy, args.seed if k == 0 else None)
        print(f"episode {k}: outcome {outcome} after {steps} steps, return {ret:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
