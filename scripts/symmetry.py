#!/usr/bin/env python3
"""Mirror symmetry of a policy's decisions (East <-> West).

    .venv/bin/python scripts/symmetry.py POLICY [--episodes 500] [--seed 711] [--near-m 5000]

The task is mirror-symmetric: reflecting a state East <-> West (every azimuth field and
the East offset negated) reflects the best decision (left <-> right). POLICY is an
exported policy (`policy.pt` with its sidecar) or a baseline's name; the script flies
it on `--episodes` evaluation episodes of `--seed` (the policy's own task), keeps every
state it decided in, and reports the share of them where its decision on the mirrored
state is the mirror of its decision, over all states and over those with a zone edge
within `--near-m` (where turning away is the decision that matters). For an exported
policy the decisions are the network's own (its argmax, no safety filter).
"""
import argparse
import json
import pathlib
import re
import sys

import numpy as np
import yaml

import uavroute

# The raw fields of the paper task, routes and zones, and how the mirror changes them.
NEGATED = re.compile(r"psi_t_rad|psi_rad|dz_east_m|wp\d+_psi_t_rad|zone\d+_psi_t_rad")
KEPT = re.compile(r"d_t_m|dx_north_m|wp\d+_d_m|waypoints_left|zone\d+_(edge|radius)_m")


def mirror_map(fields, actions):
    """Sign per raw field, and each maneuver's mirror image by name (left <-> right).
    Fields whose mirror image this script does not know (wind, an approach heading,
    the bank, wall margins per maneuver) stop it rather than give a wrong share."""
    unknown = [f for f in fields if not (NEGATED.fullmatch(f) or KEPT.fullmatch(f))]
    if unknown:
        sys.exit(f"symmetry.py: no mirror image known for the raw fields {unknown}: it measures the "
                 "paper task, routes and no-fly zones")
    sign = np.array([-1.0 if NEGATED.fullmatch(f) else 1.0 for f in fields])
    swap = {"left": "right", "right": "left"}
    names = [re.sub(r"left|right", lambda m: swap[m.group(0)], a) for a in actions]
    missing = [n for n in names if n not in actions]
    if missing:
        sys.exit(f"symmetry.py: the maneuver library has no mirror image for {missing}")
    return sign, np.array([actions.index(n) for n in names])


def network_rule(path):
    """The exported network's own decisions (argmax, no safety filter) on raw rows."""
    p = uavroute.load_policy(path)
    return lambda raw, steps: p.q_values(raw).argmax(1)


def baseline_rule(name, config, n):
    """A baseline on raw rows of n envs (its per-episode plan restarts at steps == 0)."""
    b = uavroute.BaselinePolicy(name, uavroute.make_vec_env(n, config))
    return lambda raw, steps: b.act(raw, steps)


def flown_states(venv, rule, n, seed):
    """Raw rows of every decision of the n episodes of `seed`."""
    _, info = venv.reset(options={"starts": venv.episode_starts(n, seed=seed)})
    live = np.ones(n, bool)
    rows = []
    while live.any():
        a = rule(info["raw_obs"], venv.episode_steps())
        rows.append(info["raw_obs"][live].copy())
        _, _, term, trunc, info = venv.step(np.asarray(a, np.int64))
        live &= ~(term | trunc)
    return np.concatenate(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy")
    ap.add_argument("--config", help="the task of a baseline (an exported policy flies its own)")
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=711)
    ap.add_argument("--near-m", type=float, default=5000.0)
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    exported = pathlib.Path(args.policy).suffix == ".pt"
    try:
        if exported:
            if not pathlib.Path(args.policy).is_file():
                ap.error(f"no exported policy at '{args.policy}'")
            config = yaml.safe_load(uavroute.load_policy(args.policy).config.config_yaml)
            rule = network_rule(args.policy)
        else:
            config = args.config
            rule = baseline_rule(args.policy, config, args.episodes)
        venv = uavroute.make_vec_env(args.episodes, config)
        rows = flown_states(venv, rule, args.episodes, args.seed)
        if not exported:
            # A planner's choice depends on its plan: ask a fresh one on each state and
            # on its mirror image alike (steps 0: a new plan).
            rule = baseline_rule(args.policy, config, len(rows))
    except (ValueError, FileNotFoundError) as e:
        ap.error(str(e))
    sign, mirrored = mirror_map(venv.raw_fields, venv.action_names)
    fresh = np.zeros(len(rows), np.int64)
    chosen = np.asarray(rule(rows, fresh))
    back = np.asarray(rule((rows * sign).astype(np.float32), fresh))
    agree = back == mirrored[chosen]
    edges = [i for i, f in enumerate(venv.raw_fields) if re.fullmatch(r"zone\d+_edge_m", f)]
    radii = [i for i, f in enumerate(venv.raw_fields) if re.fullmatch(r"zone\d+_radius_m", f)]
    near = np.zeros(len(rows), bool)
    for e, r in zip(edges, radii):
        near |= (rows[:, r] > 0) & (rows[:, e] < args.near_m)
    doc = {"policy": args.policy, "seed": args.seed, "episodes": args.episodes, "states": int(len(rows)),
           "agreement": float(agree.mean()), "near_zone_states": int(near.sum()),
           "agreement_near_zones": float(agree[near].mean()) if near.any() else None}
    print(json.dumps(doc, indent=2))
    if args.out:
        try:
            tmp = args.out.with_suffix(".tmp")
            tmp.write_text(json.dumps(doc, indent=2))
            tmp.replace(args.out)
        except OSError as e:
            sys.exit(f"symmetry.py: cannot write '{args.out}': {e}")


if __name__ == "__main__":
    main()
