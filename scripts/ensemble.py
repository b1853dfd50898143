#!/usr/bin/env python3
"""A Q-ensemble of exported policies: one TorchScript module whose Q-values are the
mean of its members' (each member encodes the raw observation itself), with a sidecar
that `uavroute eval`, `uavroute simulate`, the Python env and the JSBSim check read as
they read any exported policy.

    .venv/bin/python scripts/ensemble.py runs/f16-s1/policy.pt runs/f16-s2/policy.pt \\
        --out runs/f16-ens/policy.pt

Why: networks trained on different seeds err on different starts (the wall starts a
rolling aircraft loses, docs/jsbsim.md); averaging their Q-values keeps what they agree
on. The members must be exports of one task: the same raw fields, actions, maneuvers,
encoding and task constants (their configs may differ only in `seed`), so the mean is
over Q-values of the same actions on the same inputs. The sidecar is the first
member's, with the probe's Q-values recomputed from the ensemble and an `ensemble`
entry listing the members (file and config hash). Writes are atomic.
"""
import argparse
import json
import os
import pathlib
import sys
import tempfile

import yaml

# What must agree between members for their Q-values to be averaged.
SAME = ("format", "version", "input", "output", "raw_fields", "raw_ranges", "actions",
        "maneuvers", "encoding", "d_max", "task")


def fail(msg):
    print(f"ensemble: {msg}", file=sys.stderr)
    sys.exit(2)


def sidecar_of(policy):
    path = policy.with_suffix(".json")
    if not path.is_file():
        fail(f"'{policy}' has no sidecar '{path}' (export it with `uavroute export`)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        fail(f"'{path}' is not JSON: {e}")


def config_without_seed(sidecar):
    cfg = yaml.safe_load(sidecar["config"])
    cfg.pop("seed", None)
    return cfg


def check_members(paths, sidecars):
    """Every member against the first, naming the first field that differs."""
    first = sidecars[0]
    for path, s in zip(paths[1:], sidecars[1:]):
        for key in SAME:
            if s.get(key) != first.get(key):
                fail(f"'{path}' differs from '{paths[0]}' in `{key}`: "
                     "the members must be exports of one task")
        if config_without_seed(s) != config_without_seed(first):
            fail(f"'{path}' was trained with another config than '{paths[0]}' "
                 "(beyond `seed`): average policies of one recipe")


def build(paths):
    import torch

    class Ensemble(torch.nn.Module):
        """Mean Q-values of the members, `[B, R]` raw observations to `[B, A]`."""

        def __init__(self, members):
            super().__init__()
            self.members = torch.nn.ModuleList(members)

        def forward(self, raw: torch.Tensor) -> torch.Tensor:
            qs = [m(raw) for m in self.members]
            return torch.stack(qs).mean(0)

    members = []
    for p in paths:
        try:
            members.append(torch.jit.load(str(p)))
        except RuntimeError as e:
            fail(f"'{p}' is not a TorchScript policy: {str(e).splitlines()[0]}")
    return torch.jit.script(Ensemble(members).eval())


def write_atomic(path, write):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would hide the file from others
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("members", nargs="+", type=pathlib.Path, help="exported policy.pt files")
    ap.add_argument("--out", type=pathlib.Path, required=True, help="ensemble policy.pt")
    a = ap.parse_args()
    if len(a.members) < 2:
        fail("an ensemble needs at least two members")
    for p in a.members:
        if not p.is_file():
            fail(f"'{p}' does not exist")
    if a.out.suffix != ".pt":
        fail(f"--out '{a.out}' must end in .pt (the sidecar is written beside it as .json)")
    sidecars = [sidecar_of(p) for p in a.members]
    check_members(a.members, sidecars)
    module = build(a.members)

    import torch

    probe = sidecars[0]["probe"]
    with torch.no_grad():
        q = module(torch.tensor(probe["raw"], dtype=torch.float32))
    side = dict(sidecars[0])
    side["probe"] = {"raw": probe["raw"], "q": q.tolist()}
    side["ensemble"] = [{"policy": str(p), "config_hash": s["config_hash"]}
                        for p, s in zip(a.members, sidecars)]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(a.out, lambda t: module.save(t))
    write_atomic(a.out.with_suffix(".json"),
                 lambda t: pathlib.Path(t).write_text(json.dumps(side, indent=2)))
    print(f"ensemble of {len(a.members)}: {a.out} (+ {a.out.with_suffix('.json').name})")


if __name__ == "__main__":
    main()
