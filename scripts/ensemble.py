#!/usr/bin/env python3
"""A Q-ensemble of exported policies: one TorchScript module whose Q-values are the
mean of its members' (each member encodes the raw observation itself; `--rule vote`:
whose scores elect the action most members choose, a tie broken by the mean Q), with
a sidecar
that `uavroute eval`, `uavroute simulate`, the Python env and the JSBSim check read as
they read any exported policy.

    .venv/bin/python scripts/ensemble.py runs/f16-s1/policy.pt runs/f16-s2/policy.pt \\
        --out runs/f16-ens/policy.pt
    .venv/bin/python scripts/ensemble.py --batch runs/f16-seeds1-10 [--members 1,3,5] \\
        --out runs/f16-ens/policy.pt

`--batch` takes the folder of a `uavroute train --seeds` run: each chosen seed's final
network (`seed<K>/checkpoint.pt`, or `best.pt` with `--checkpoint best`) is exported to
`members/seed<K>.pt` beside the ensemble, and those are its members.

Why: networks trained on different seeds err on different starts (the wall starts a
rolling aircraft loses, docs/jsbsim.md); averaging their Q-values keeps what they agree
on. The members must be exports of one task: the same raw fields, actions, maneuvers,
encoding and task constants (their configs may differ only in `seed`), so the mean is
over Q-values of the same actions on the same inputs. The sidecar is the first
member's, with the probe's Q-values recomputed from the ensemble (each member is first
checked against its own sidecar's probe) and an `ensemble` entry listing the members
(file relative to the ensemble's folder, config hash). Both files are written to
temporaries and then renamed, so a failure leaves any previous pair as it was.

`--set KEY=VALUE` sets a key of the ensemble's config, validated as `uavroute train
--set` is: the safety filter that makes a shipped policy what it is (`filter.walls`,
`filter.pursuit_prior`, `filter.keep_winning_pursuit`; models/f16 is the ten members
behind `filter.walls=rolling`, prior 1, the keep rule). The graph stays the networks
alone; the sidecar's `filter` entry and its config name the filter, and
`uavroute eval` and `uavroute.load_policy` compose the two (docs/python.md).
"""
import argparse
import json
import os
import pathlib
import sys
import subprocess
import tempfile
import types

import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]

# What must agree between members for their Q-values to be averaged.
SAME = ("format", "version", "input", "output", "raw_fields", "raw_ranges", "actions",
        "maneuvers", "encoding", "d_max", "task")


def fail(msg):
    print(f"ensemble: {msg}", file=sys.stderr)
    sys.exit(2)


# Keys every sidecar of `uavroute export` has, beyond `SAME`.
REQUIRED = SAME + ("config", "config_hash", "probe")


def sidecar_of(policy):
    """The member's sidecar, checked to be one (the module's reader)."""
    from uavroute.sidecar import read_sidecar

    try:
        side = read_sidecar(policy, REQUIRED)
    except (FileNotFoundError, ValueError) as e:
        fail(str(e))
    probe = side["probe"]
    if not (isinstance(probe, dict) and isinstance(probe.get("raw"), list)
            and isinstance(probe.get("q"), list)):
        fail(f"'{policy}': `probe` must hold the lists `raw` and `q`")
    try:
        cfg = yaml.safe_load(side["config"])
    except yaml.YAMLError as e:
        fail(f"'{policy}': `config` is not YAML: {e}")
    if not isinstance(cfg, dict):
        fail(f"'{policy}': `config` is not a YAML mapping")
    return side


def config_without_seed(sidecar):
    """The member's config less `seed` and `seeds` (exports before the `seeds` key lack
    it; every member's is null)."""
    cfg = yaml.safe_load(sidecar["config"])
    cfg.pop("seed", None)
    cfg.pop("seeds", None)
    return cfg


def check_members(paths, sidecars):
    """Every member against the first, naming the first field that differs."""
    first = sidecars[0]
    for path, s in zip(paths[1:], sidecars[1:]):
        for key in SAME:
            if s[key] != first[key]:
                fail(f"'{path}' differs from '{paths[0]}' in `{key}`: "
                     "the members must be exports of one task")
        if config_without_seed(s) != config_without_seed(first):
            fail(f"'{path}' was trained with another config than '{paths[0]}' "
                 "(beyond `seed`): average policies of one recipe")


def load_member(torch, path, side):
    """The member's module, checked against its own sidecar's probe (the `.pt` and the
    `.json` must be one export: the mean is only as right as each member)."""
    try:
        module = torch.jit.load(str(path))
        with torch.no_grad():
            q = module(torch.tensor(side["probe"]["raw"], dtype=torch.float32))
    except (RuntimeError, ValueError) as e:
        fail(f"'{path}' is not a TorchScript policy of its sidecar's shape: "
             f"{str(e).strip().splitlines()[0]}")
    want = torch.tensor(side["probe"]["q"], dtype=torch.float32)
    if q.shape != want.shape or not torch.allclose(q, want, rtol=1e-5, atol=1e-5):
        fail(f"'{path}' does not reproduce the probe of '{path.with_suffix('.json')}': "
             "the module and the sidecar are not one export")
    return module


def layers_of(torch, module):
    """The (weight [in, out], bias [out]) of each affine layer of an exported member, in
    order: `uavroute export` traces its MLP as a chain of `addmm(bias, x, weight)` with
    the parameters as constants. None when the graph is not such a chain (a dueling
    head, say)."""
    graph = module.inlined_graph
    layers = []
    for node in graph.nodes():
        kind = node.kind()
        if kind == "aten::addmm":
            bias, _, weight = list(node.inputs())[:3]
            if bias.node().kind() != "prim::Constant" or weight.node().kind() != "prim::Constant":
                return None
            layers.append((weight.node().t("value"), bias.node().t("value")))
        elif layers and kind not in ("aten::relu", "prim::Constant"):
            return None  # something other than ReLU between or after the layers
    return layers or None


def reducer(torch, vote):
    """The ensemble's scores from the members' Q-values `[S, B, A]`: their mean (rule
    `mean_q`), or (rule `vote`) each action's count of members whose largest it is plus
    its rank by the mean Q-value over A (0, 1/A, …, (A−1)/A): a tie of votes goes to the
    higher mean Q, and the rank never outweighs one vote. A rank, not a squashed mean
    Q-value: exact in float32 however far apart the Q-values are."""

    class Reduce(torch.nn.Module):
        def __init__(self, vote: bool):
            super().__init__()
            self.vote = vote

        def forward(self, q: torch.Tensor) -> torch.Tensor:
            mean = q.mean(0)
            if not self.vote:
                return mean
            # A member votes for its largest Q-value (an exact tie, two votes); no
            # one_hot, whose range check costs a reduction and a sync per call.
            votes = (q == q.amax(2, keepdim=True)).sum(0)
            return votes + mean.argsort(1).argsort(1) / q.shape[2]

    return Reduce(vote)


def build_stacked(torch, encoder, members, vote):
    """One network for the ensemble: the shared encoder, then every layer of all S
    members as one batched matmul `[S, B, in] × [S, in, out]`, the mean over S: about
    the ops of one member (`scripts/bench.sh`). None when a member is not a plain chain."""
    stacks = [layers_of(torch, m) for m in members]
    if any(s is None for s in stacks) or len({len(s) for s in stacks}) != 1:
        return None
    weights = [torch.stack([s[k][0] for s in stacks]) for k in range(len(stacks[0]))]
    biases = [torch.stack([s[k][1] for s in stacks]).unsqueeze(1) for k in range(len(stacks[0]))]
    if any(len({tuple(t.shape) for t in (s[k][0] for s in stacks)}) != 1 for k in range(len(weights))):
        return None

    class Stacked(torch.nn.Module):
        """Mean Q-values of S stacked members, `[B, R]` raw observations to `[B, A]`."""

        def __init__(self, encoder, weights, biases, vote: bool):
            super().__init__()
            self.encoder = encoder
            self.weights = weights
            self.biases = biases
            self.reduce = reducer(torch, vote)

        def forward(self, raw: torch.Tensor) -> torch.Tensor:
            x = self.encoder(raw)
            h = x.unsqueeze(0).expand(self.weights[0].shape[0], x.shape[0], x.shape[1])
            last = len(self.weights) - 1
            for k, (w, b) in enumerate(zip(self.weights, self.biases)):
                h = torch.baddbmm(b, h, w)
                if k < last:
                    h = torch.relu(h)
            return self.reduce(h)

    return torch.jit.script(Stacked(encoder, weights, biases, vote).eval())


def build_loop(torch, members, vote):
    class Ensemble(torch.nn.Module):
        """The members' scores by the rule, `[B, R]` raw observations to `[B, A]`."""

        def __init__(self, members, vote: bool):
            super().__init__()
            self.members = torch.nn.ModuleList(members)
            self.reduce = reducer(torch, vote)

        def forward(self, raw: torch.Tensor) -> torch.Tensor:
            qs = [m(raw) for m in self.members]
            return self.reduce(torch.stack(qs))

    try:
        return torch.jit.script(Ensemble(members, vote).eval())
    except RuntimeError as e:
        fail(f"the members do not script into one module: {str(e).strip().splitlines()[0]}")


def encoder_of(torch, member):
    """The members' observation encoder, traced by `uavroute export --encoder-of`."""
    binary = ROOT / "target" / "release" / "uavroute"
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "encoder.pt"
        r = subprocess.run([str(binary), "export", "--encoder-of", str(member), "--out", str(out)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            return None
        return torch.jit.load(str(out))


def build(torch, paths, members, sidecars, vote):
    """The stacked ensemble where the members are plain chains and it reproduces every
    member's probe Q-values (to 1e-4 relative) and the loop ensemble's; else the loop
    over the members."""
    loop = build_loop(torch, members, vote)
    if len(members) < 2:
        return loop, "single"
    encoder = encoder_of(torch, paths[0])
    # Compared by their mean Q-values: a vote's scores jump by whole votes on a near tie.
    stacked = None if encoder is None else build_stacked(torch, encoder, members, False)
    if stacked is None:
        return loop, "loop"
    mean_loop = build_loop(torch, members, False) if vote else loop
    with torch.no_grad():
        for side in sidecars:
            raw = torch.tensor(side["probe"]["raw"], dtype=torch.float32)
            a, b = stacked(raw), mean_loop(raw)
            if a.shape != b.shape or not torch.allclose(a, b, rtol=1e-4, atol=1e-4):
                return loop, "loop"
    if vote:
        stacked = build_stacked(torch, encoder, members, True)
    return stacked, "stacked"


def with_settings(side, sets):
    """The sidecar with `sets` applied to its config (validated by the Rust config) and
    its `filter` entry the resulting filter section."""
    import uavroute

    try:
        env = uavroute.UavRouteEnv(types.SimpleNamespace(config_yaml=side["config"]),
                                   **{k.replace(".", "__"): yaml.safe_load(v) for k, v in sets})
    except (ValueError, TypeError) as e:
        fail(f"--set: {e}")
    from uavroute import _native

    side = dict(side)
    side["config"] = env.config_yaml
    side["config_hash"] = _native.fingerprint(env.config_yaml)
    side["filter"] = yaml.safe_load(env.config_yaml)["filter"]
    side["version"] = 3
    if side["filter"]["walls"] != "none":
        side["output"] = ("float32 [B, A] Q-values of the network alone; the policy acts behind the "
                          "safety filter named in `filter` (uavroute.load_policy composes both)")
    return side


def write_pair(pt, save_module, side):
    """Both files to temporaries, synced, then renamed one after the other: a failure
    before the renames leaves any previous pair untouched."""
    umask = os.umask(0)
    os.umask(umask)
    tmps = []
    try:
        for path, write in ((pt, save_module),
                            (pt.with_suffix(".json"),
                             lambda t: pathlib.Path(t).write_text(json.dumps(side, indent=2)))):
            fd, tmp = tempfile.mkstemp(dir=pt.parent, prefix=f".{path.name}.")
            os.close(fd)
            tmps.append((tmp, path))
            write(tmp)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would hide the file from others
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        for tmp, path in tmps:
            os.replace(tmp, path)
        dirfd = os.open(pt.parent, os.O_RDONLY)
        try:
            os.fsync(dirfd)
        finally:
            os.close(dirfd)
    except BaseException:
        for tmp, _ in tmps:
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise


def batch_members(batch, chosen, which, out):
    """Exports the chosen seeds of a `train --seeds` folder to `members/seed<K>.pt` beside
    the ensemble `out`; returns their paths."""
    listing = batch / "seeds.json"
    try:
        seeds = json.loads(listing.read_text())["seeds"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        fail(f"--batch '{batch}' is not a `uavroute train --seeds` folder ('{listing}': {e})")
    if chosen is not None:
        unknown = [k for k in chosen if k not in seeds]
        if unknown:
            fail(f"--members {unknown} are not seeds of '{batch}' (it holds {seeds})")
        if len(set(chosen)) != len(chosen):
            fail(f"--members {chosen} names a seed twice")
        seeds = chosen
    for k in seeds:
        check_trained(batch, k)
    folder = out.parent / "members"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in seeds:
        checkpoint = batch / f"seed{k}" / f"{which}.pt"
        member = folder / f"seed{k}.pt"
        with tempfile.TemporaryDirectory(dir=folder) as d:
            fresh = pathlib.Path(d) / member.name
            r = subprocess.run([str(ROOT / "target" / "release" / "uavroute"), "export", "--checkpoint",
                                str(checkpoint), "--out", str(fresh)], capture_output=True, text=True)
            if r.returncode != 0:
                fail(f"exporting '{checkpoint}': {r.stderr.strip()}")
            # Another ensemble in this folder may list a member of that name: refuse to
            # replace it with another network (the probe's Q-values tell them apart).
            if member.with_suffix(".json").is_file():
                old = json.loads(member.with_suffix(".json").read_text()).get("probe")
                if old != json.loads(fresh.with_suffix(".json").read_text())["probe"]:
                    fail(f"'{member}' holds another network (another ensemble's member?): "
                         "write this ensemble into another folder")
            for f in (fresh, fresh.with_suffix(".json")):
                os.replace(f, folder / f.name)
        paths.append(member)
    return paths


def check_trained(batch, k):
    """Refuses a seed of the batch that stopped on an error or did not finish."""
    try:
        errors = {r["seed"]: r.get("error") for r in json.loads((batch / "summary.json").read_text())["seeds"]}
    except (OSError, ValueError, KeyError):
        errors = {}
    if errors.get(k):
        fail(f"seed {k} of '{batch}' stopped on an error ({errors[k]}): leave it out with --members")
    run = batch / f"seed{k}"
    try:
        done = json.loads((run / "summary.json").read_text())
    except (OSError, ValueError):
        fail(f"seed {k} of '{batch}' has no summary.json: it has not finished training "
             "(resume the batch, or leave it out with --members)")
    if done.get("interrupted"):
        fail(f"seed {k} of '{batch}' was interrupted before its last episode: resume the batch "
             "(uavroute train --resume), or leave it out with --members")


def seed_list(text):
    try:
        return [int(k) for k in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a list of seeds like 1,3,5")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("members", nargs="*", type=pathlib.Path,
                    help="exported policy.pt files (one, with --set)")
    ap.add_argument("--batch", type=pathlib.Path, help="a `uavroute train --seeds` folder: its seeds are the members")
    ap.add_argument("--members", dest="chosen", type=seed_list, help="with --batch: these seeds only, e.g. 1,3,5")
    ap.add_argument("--checkpoint", choices=("checkpoint", "best"), default="checkpoint",
                    help="with --batch: each seed's final network (checkpoint) or its best.pt")
    ap.add_argument("--out", type=pathlib.Path, required=True, help="ensemble policy.pt")
    ap.add_argument("--rule", choices=("mean", "vote"), default="mean",
                    help="mean: argmax of the mean Q-values; vote: the action most members choose, "
                         "ties broken by the mean Q")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="set a key of the ensemble's config, e.g. filter.walls=rolling (repeatable)")
    a = ap.parse_args()
    sets = []
    for kv in a.set:
        k, eq, v = kv.partition("=")
        if not eq or not k.strip():
            fail(f"--set '{kv}' is not KEY=VALUE (e.g. --set filter.walls=rolling)")
        sets.append((k.strip(), v))
    if a.out.suffix != ".pt":
        fail(f"--out '{a.out}' must end in .pt (the sidecar is written beside it as .json)")
    if a.batch is not None:
        if a.members:
            fail("give the members either as files or as --batch, not both")
        a.members = batch_members(a.batch, a.chosen, a.checkpoint, a.out)
    elif a.chosen is not None:
        fail("--members picks seeds of a --batch folder")
    if len(a.members) < 2 and not sets:
        fail("an ensemble needs at least two members (one is enough with --set: that network "
             "with another filter)")
    for p in a.members:
        if not p.is_file():
            fail(f"'{p}' does not exist")
    out = a.out.resolve()
    for p in a.members:
        if out in (p.resolve(), p.resolve().with_suffix(".pt")):
            fail(f"--out '{a.out}' is the member '{p}': write the ensemble elsewhere")
    sidecars = [sidecar_of(p) for p in a.members]
    check_members(a.members, sidecars)

    import torch

    vote = a.rule == "vote"
    module, form = build(torch, a.members, [load_member(torch, p, s) for p, s in zip(a.members, sidecars)],
                         sidecars, vote)
    side = with_settings(sidecars[0], sets)
    if vote and side["filter"].get("pursuit_prior", 0.0) != 0.0:
        fail("--rule vote with filter.pursuit_prior: the prior is in Q-value units and the vote's "
             "scores are counts of members; use --rule mean, or set filter.pursuit_prior=0")
    probe = sidecars[0]["probe"]
    with torch.no_grad():
        q = module(torch.tensor(probe["raw"], dtype=torch.float32))
    # The ensemble's own Q-values on the probe (each member was checked against its
    # sidecar's, the Rust critic's, above).
    side["probe"] = {"raw": probe["raw"], "q": q.tolist()}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    side["ensemble_form"] = form
    # mean_q: the argmax of the members' mean Q-values; vote: the action most members
    # choose, a tie broken by the mean Q-value (the output is then scores, not Q-values).
    side["ensemble_rule"] = "vote" if vote else "mean_q"
    if vote:
        filtered = "" if side["filter"]["walls"] == "none" else (
            "; the policy acts behind the safety filter named in `filter`")
        side["output"] = ("float32 [B, A] scores: members choosing each action plus sigmoid(mean Q - "
                          f"max mean Q) in (0, 0.5], which breaks ties; the argmax is the decision{filtered}")
    side["ensemble"] = [
        {"policy": os.path.relpath(p.resolve(), out.parent), "config_hash": s["config_hash"]}
        for p, s in zip(a.members, sidecars)]
    write_pair(a.out, lambda t: module.save(t), side)
    print(f"ensemble of {len(a.members)} ({form}): {a.out} (+ {a.out.with_suffix('.json').name})")


if __name__ == "__main__":
    main()
