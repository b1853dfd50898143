"""``uavroute eval`` with JSBSim's F-16 as the flight model: a policy on the evaluation
episodes, flown by :class:`uavroute.jsbsim.env.JSBSimRouteEnv` in parallel processes,
reported by the Rust report of ``uavroute eval`` (:meth:`uavroute._native.TaskCore.evaluation_report`).

    python -m uavroute.jsbsim eval --policy pursuit --episodes 200 --seed 20240607
    python -m uavroute.jsbsim eval --policy models/default/policy.pt --episodes 200 --baselines

``--policy``: a baseline (``pursuit``, ``random``, ``wind_pursuit``, ``dubins``: the Rust
policies on the raw fields, :class:`uavroute.BaselinePolicy`) or an exported TorchScript
policy ``.pt`` with its ``.json`` sidecar (torch is imported only then, in the workers;
the sidecar's config is the task, and the env must produce its raw fields). The report
is ``uavroute eval``'s: success with its Wilson 95 % interval, failures by cause, steps to
success, mean return, and against the point-mass minimum-time reference
(:func:`uavroute.reference_times`, cached in ``runs/.reference-cache``) the success among
the episodes the point mass can win and the time over that minimum. ``--baselines`` adds
every baseline that applies to the task, flown in JSBSim on the same episodes, each with
a paired McNemar exact test against the policy (the episodes only one of them wins); the
policy flown in the point mass on the same episodes is added as a column too (paired
likewise) unless ``--no-point-mass``.

The random baseline draws from a stream of its own per episode (seed: the evaluation
seed and the episode's index), so its episodes do not depend on ``--jobs``.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import pathlib
import sys
import time
import types
from typing import Any

import numpy as np

def _policy_meaning_keys() -> tuple[str, ...]:
    """Keys a learned policy's task may not be overridden on (``uavroute eval``'s list,
    from the Rust config)."""
    from uavroute import _native

    return tuple(_native.POLICY_MEANING_KEYS)


def _is_script(spec: str) -> bool:
    """An exported policy file (anything but a baseline's name that ends in .pt or exists)."""
    from uavroute import BASELINES

    return spec not in BASELINES and (spec.endswith(".pt") or os.path.isfile(spec))


def task_config(policy: str, config: str | None, overrides: list[str], episodes: int | None,
                seed: int | None) -> tuple[str, list[str]]:
    """The effective config YAML of the evaluation, and notes for the user: a baseline
    flies ``config`` (a YAML path; default: the built-in defaults), an exported policy
    its sidecar's config; ``overrides`` (``key=value``) and ``--episodes``/``--seed``
    (``eval.episodes``, ``eval.seed``) on top, validated by the Rust config reader."""
    from uavroute import _native

    notes = []
    sets = list(overrides)
    if episodes is not None:
        sets.append(f"eval.episodes={int(episodes)}")
    if seed is not None:
        sets.append(f"eval.seed={int(seed)}")
    if _is_script(policy):
        from uavroute.sidecar import read_sidecar

        try:
            side = read_sidecar(policy, required=("raw_fields", "actions"))
        except (FileNotFoundError, ValueError) as e:
            raise type(e)(f"--policy {policy}: {e}") from None

        import importlib.util

        if importlib.util.find_spec("torch") is None:
            raise ValueError(f"--policy {policy}: an exported TorchScript policy needs torch (pip install torch)")
        if config is not None:
            notes.append(f"--config {config} is not used: an exported policy flies the task of its sidecar")
        for s in overrides:
            key = s.split("=", 1)[0].strip()
            if any(key == k or key.startswith(k + ".") for k in _policy_meaning_keys()):
                raise ValueError(
                    f"a learned policy cannot fly with a different '{key}': its network reads its "
                    f"inputs and names its actions in the trained meaning; drop that --set"
                )
        core = _native.TaskCore(None, side["config"], sets)
        if list(core.raw_fields) != list(side["raw_fields"]):
            raise ValueError(f"the task's raw fields {core.raw_fields} are not the policy's {side['raw_fields']}")
        if list(core.action_names) != list(side["actions"]):
            raise ValueError(f"the task's actions {core.action_names} are not the policy's {side['actions']}")
    else:
        core = _native.TaskCore(config, None, sets)
    return core.config_yaml, notes


# -- policies (built in the workers) ----------------------------------------------------
class _Baseline:
    """A Rust baseline on raw observations; ``random`` reseeded per episode."""

    def __init__(self, name: str, cfg: Any, eval_seed: int) -> None:
        from uavroute import BaselinePolicy

        self.name, self._cfg, self._seed = name, cfg, eval_seed
        self._p = BaselinePolicy(name, cfg, seed=eval_seed)

    def begin(self, episode: int) -> None:
        if self.name == "random":
            from uavroute import BaselinePolicy

            s = (self._seed * 0x9E3779B97F4A7C15 + episode + 1) % (1 << 64)
            self._p = BaselinePolicy("random", self._cfg, seed=s)
        self._p.begin_episode(0)

    def act(self, raw: np.ndarray, steps: int, command: float | None = None) -> int:
        return self._p.act(raw, steps)


ALONE = "#network-alone"
"""Suffix of a policy spec that flies an exported policy's network with its filter off."""


class _Script:
    """An exported policy as it decides (:func:`uavroute.load_policy`: the network behind
    its safety filter, told the env's command in flight), or its network alone (argmax of
    the Q-values). ``counts``: what the Rust filter counted in the current episode."""

    COUNTED = ("decisions", "by_mask", "by_prior", "by_keep", "no_safe_action")

    def __init__(self, spec: str, cfg_text: str) -> None:
        import torch

        import uavroute

        torch.set_num_threads(1)
        self.alone = spec.endswith(ALONE)
        self._p = uavroute.load_policy(spec[: -len(ALONE)] if self.alone else spec, cfg_text)
        self._start = self._totals()

    def _totals(self) -> np.ndarray:
        c = self._p.interventions() or {}
        return np.array([c.get(k, 0) for k in self.COUNTED], np.int64)

    @property
    def counts(self) -> np.ndarray:
        return self._totals() - self._start

    def begin(self, episode: int) -> None:
        self._p.begin_episode()
        self._start = self._totals()

    def act(self, raw: np.ndarray, steps: int, command: float | None = None) -> int:
        if self.alone:
            return int(self._p.q_values(raw).argmax())
        return int(self._p.act(raw, command))


def _make_policy(spec: str, cfg: Any, eval_seed: int):
    if _is_script(spec.removesuffix(ALONE)):
        return _Script(spec, cfg.config_yaml)
    return _Baseline(spec, cfg, eval_seed)


def filter_summary(counts: np.ndarray, episodes_changed: int, episodes: int) -> dict[str, Any]:
    """What the filter changed over the episodes: counts and shares, as the Rust report's
    ``filter`` entry."""
    d, m, p, k, ns = (int(v) for v in counts)
    return {"decisions": d, "by_mask": m, "by_prior": p, "by_keep": k, "no_safe_action": ns,
            "episodes": episodes, "episodes_changed": episodes_changed,
            "changed_share": (m + p + k) / d if d else 0.0,
            "episodes_changed_share": episodes_changed / episodes if episodes else 0.0}


def filter_lines(f: dict[str, Any]) -> str:
    return (f"filter changed: decisions {f['by_mask'] + f['by_prior'] + f['by_keep']} "
            f"({100 * f['changed_share']:.3f} %): by mask / prior / keep rule "
            f"{f['by_mask']} / {f['by_prior']} / {f['by_keep']}; episodes {f['episodes_changed']} "
            f"({100 * f['episodes_changed_share']:.2f} %); no safe action (all let through) "
            f"{f['no_safe_action']}\n")


def fly_episode(env, policy, start: np.ndarray, episode: int = 0) -> tuple[str, int, float]:
    """One episode of ``policy`` in ``env`` (JSBSim or point mass) from ``start``:
    (outcome name, decisions, return)."""
    _, info = env.reset(options={"start": start})
    policy.begin(episode)
    steps, ret = 0, 0.0
    while True:
        a = policy.act(info["raw_obs"], steps, info.get("command"))
        _, r, terminated, truncated, info = env.step(a)
        steps += 1
        ret += r
        if terminated or truncated:
            return info["outcome"], steps, ret


# -- workers -----------------------------------------------------------------------------
_W: dict[str, Any] = {}


def _init(cfg_text: str, specs: list[tuple[str, str]], eval_seed: int, env_kw: dict[str, Any]) -> None:
    """Per worker: the JSBSim env, the point-mass env and the policies, built once."""
    import uavroute

    from .env import JSBSimRouteEnv

    cfg = types.SimpleNamespace(config_yaml=cfg_text)
    _W["envs"] = {"jsbsim": JSBSimRouteEnv(cfg, **env_kw), "point_mass": uavroute.UavRouteEnv(cfg)}
    _W["policies"] = [(sim, _make_policy(spec, cfg, eval_seed)) for sim, spec in specs]


def _run(task: tuple[int, int, list[float]]) -> tuple[int, int, str, int, float]:
    """Run ``k`` on episode ``j`` from its start row; returns (k, j, outcome, steps, return,
    the filter's counts for an exported policy, else None).
    Point-mass returns are summed from the env's float32 rewards; JSBSim's from TaskCore's
    float64 ones (the Rust batch's return)."""
    k, j, start = task
    sim, policy = _W["policies"][k]
    outcome, steps, ret = fly_episode(_W["envs"][sim], policy, np.asarray(start), j)
    counts = getattr(policy, "counts", None)
    return k, j, outcome, steps, ret, None if counts is None else counts.tolist()


def run_episodes(cfg_text: str, specs: list[tuple[str, str]], starts: np.ndarray, eval_seed: int,
                 jobs: int, env_kw: dict[str, Any] | None = None, progress=None):
    """Flies every (simulator, policy spec) of ``specs`` on every start: ``jobs`` spawned
    worker processes (in this process when 1). Returns, per spec, (outcomes, steps,
    returns, the filter's counts per episode or None) in start order."""
    env_kw = env_kw or {}
    n = len(starts)
    tasks = [(k, j, [float(v) for v in starts[j]]) for j in range(n) for k in range(len(specs))]
    out = [([None] * n, [0] * n, [0.0] * n, [None] * n) for _ in specs]
    done = 0

    def record(res):
        nonlocal done
        k, j, o, s, r, c = res
        out[k][0][j], out[k][1][j], out[k][2][j], out[k][3][j] = o, s, r, c
        done += 1
        if progress is not None:
            progress(done, len(tasks))

    if jobs <= 1:
        _init(cfg_text, specs, eval_seed, env_kw)
        for t in tasks:
            record(_run(t))
    else:
        ctx = mp.get_context("spawn")  # no fork of a process that may hold Rust threads
        with ctx.Pool(jobs, initializer=_init, initargs=(cfg_text, specs, eval_seed, env_kw)) as pool:
            for res in pool.imap_unordered(_run, tasks, chunksize=1):
                record(res)
    return out


def evaluate(policy: str, config: str | None = None, *, episodes: int | None = None,
             seed: int | None = None, overrides: list[str] | None = None,
             baselines: bool | list[str] = False,
             point_mass: bool = True, reference: bool = True,
             reference_cache: str | os.PathLike[str] | None = "runs/.reference-cache",
             jobs: int | None = None, heading: str = "track", rolling_reference: str = "fit",
             quiet: bool = True) -> dict[str, Any]:
    """The evaluation of ``python -m uavroute.jsbsim eval``, as a function: returns the
    JSON document (``policy``, ``seed``, ``episodes``, ``config_hash``, ``reports`` —
    ``uavroute eval``'s report per column — the table text and the episodes).
    ``rolling_reference`` (with ``reference``): ``"fit"`` adds the lag-aware reference
    with the roll model fitted to this F-16, ``"config"`` with the task's own
    ``scenario.roll``, ``"off"`` leaves it out (:func:`rolling_reference_of`)."""
    import uavroute
    from uavroute import _native

    _check_rolling(rolling_reference)
    t0 = time.perf_counter()
    cfg_text, notes = task_config(policy, config, overrides or [], episodes, seed)
    core = _native.TaskCore(None, cfg_text, [])
    cfg = types.SimpleNamespace(config_yaml=cfg_text)
    pm = uavroute.UavRouteEnv(cfg)
    eval_seed = core.eval_seed
    ep = core.eval_episodes
    starts = pm.episode_starts(ep, eval_seed, "eval")
    name = pathlib.Path(policy).name if _is_script(policy) else policy
    if not _is_script(policy) and policy not in uavroute.baselines(cfg):
        raise ValueError(
            f"--policy '{policy}' is neither a baseline of this task ({', '.join(uavroute.baselines(cfg))}) "
            f"nor an exported policy file (.pt with its .json sidecar)"
        )
    specs = [("jsbsim", policy)]
    names = [name]
    import yaml

    filtered = _is_script(policy) and ((yaml.safe_load(cfg_text) or {}).get("filter") or {}).get(
        "walls", "none") != "none"
    if filtered:
        # What decided: the same network with its filter off, on the same episodes.
        specs.append(("jsbsim", policy + ALONE))
        names.append(f"{name} (network alone)")
    if baselines:
        task_baselines = uavroute.baselines(cfg)
        chosen = task_baselines if baselines is True else list(baselines)
        for b in chosen:
            if b not in task_baselines:
                raise ValueError(f"--baselines {b}: not a baseline of this task (its baselines: {', '.join(task_baselines)})")
            if b == policy:
                notes.append(f"--baselines: {b} is the policy; flown once")
                continue
            specs.append(("jsbsim", b))
            names.append(b)
    if point_mass:
        specs.append(("point_mass", policy))
        names.append(f"{name} (point mass)")
    refs = rolling = None
    if reference:
        if core.has_reference:
            refs = uavroute.reference_times(cfg, episodes=ep, seed=eval_seed, cache_dir=reference_cache)
            rolling = rolling_reference_of(cfg_text, rolling_reference, ep, eval_seed, reference_cache, notes)
        else:
            notes.append("this task has no reference (e.g. a route with zones and roll dynamics): "
                         "reported without one")
    jobs = (os.cpu_count() or 1) if jobs is None else int(jobs)
    jobs = max(1, min(jobs, len(starts) * len(specs)))

    last = [0.0]

    def progress(done, total):
        now = time.perf_counter()
        if not quiet and (done == total or now - last[0] > 10.0):
            last[0] = now
            print(f"  {done}/{total} episodes flown ({now - t0:.0f} s)", file=sys.stderr, flush=True)

    results = run_episodes(cfg_text, specs, starts, eval_seed, jobs, {"heading": heading}, progress)
    runs = [(nm, list(o), list(s), list(r)) for nm, (o, s, r, _) in zip(names, results)]
    reports, table = _report(core, runs, [sim for sim, _ in specs], refs, rolling)
    if filtered:
        per_episode = np.asarray(results[0][3], np.int64)
        changed = int((per_episode[:, 1:4].sum(1) > 0).sum())
        reports[0]["filter"] = filter_summary(per_episode.sum(0), changed, len(per_episode))
        table += filter_lines(reports[0]["filter"])
    doc = {
        "policy": policy,
        "simulator": "jsbsim",
        "aircraft": "f16_uavroute (JSBSim 1.3.3's F-16, fixed: uavroute.jsbsim.aircraft)",
        "heading": heading,
        "seed": eval_seed,
        "episodes": len(starts),
        "config_hash": core.config_hash,
        "config_yaml": cfg_text,
        "rolling_reference": rolling_reference if rolling is not None else "off",
        "reports": reports,
        "table": table,
        "notes": notes,
        "jobs": jobs,
        "wall_s": time.perf_counter() - t0,
        "detail": {
            "start_fields": list(core.start_fields),
            "starts": np.asarray(starts).tolist(),
            "reference_times": None if refs is None else [None if not np.isfinite(t) else float(t) for t in refs],
            "rolling_verdicts": rolling,
            "runs": {nm: {"simulator": sim, "outcomes": o, "steps": s, "returns": r}
                     for (sim, _), (nm, o, s, r) in zip(specs, runs)},
        },
    }
    return doc


ROLLING_REFERENCES = ("fit", "config", "off")


def _check_rolling(which: str) -> None:
    if which not in ROLLING_REFERENCES:
        raise ValueError(f"rolling reference '{which}': expected one of {', '.join(ROLLING_REFERENCES)}")


def rolling_reference_of(cfg_text: str, which: str, episodes: int, seed: int,
                         cache: str | os.PathLike[str] | None, notes: list[str]) -> list[str | None] | None:
    """The lag-aware verdicts of the evaluation episodes (:func:`uavroute.rolling_verdicts`):
    ``"fit"`` with the roll model fitted to this F-16 (``scenario.roll``'s defaults, the
    same for every episode), ``"config"`` with the task's own roll scenario, or ``None``
    for ``"off"``. The default ``"fit"`` on a task it does not apply to (a route, zones)
    is left out with a note in ``notes``; an explicit ``"config"`` raises."""
    import uavroute

    _check_rolling(which)
    if which == "off":
        return None
    cfg = types.SimpleNamespace(config_yaml=cfg_text)
    try:
        return uavroute.rolling_verdicts(cfg, episodes=episodes, seed=seed, fitted=which == "fit", cache_dir=cache)
    except ValueError as e:
        if which == "config":
            raise
        notes.append(f"no lag-aware reference: {e}")
        return None


def _report(core, runs, simulators, refs, rolling) -> tuple[list[dict[str, Any]], str]:
    """``uavroute eval``'s reports and table of ``runs`` (the first is the policy), each
    report marked with its simulator; no latency rows (``uavroute eval`` measures the
    policy's decision time in the point mass)."""
    reports, table = core.evaluation_report(
        runs, None if refs is None else [float(t) for t in refs], rolling)
    table = "".join(line for line in table.splitlines(keepends=True)
                    if not line.startswith(("latency", "batched decisions")))
    for rep, sim in zip(reports, simulators):
        rep["simulator"] = sim
    return reports, table


def rereport(doc: dict[str, Any], *, rolling_reference: str = "fit",
             reference_cache: str | os.PathLike[str] | None = "runs/.reference-cache",
             config_yaml: str | None = None) -> dict[str, Any]:
    """The document of an earlier ``eval`` reported again from its episodes (no episode
    is flown): the reports and table recomputed with the current reference and the
    lag-aware one (``rolling_reference``). A document written before it kept its config
    needs ``config_yaml``, whose evaluation episodes must be the document's starts."""
    import uavroute
    from uavroute import _native

    _check_rolling(rolling_reference)
    if doc.get("config_yaml") and config_yaml is not None:
        raise ValueError("the document holds its config: drop --config and --set")
    cfg_text = doc.get("config_yaml") or config_yaml
    if cfg_text is None:
        raise ValueError("the document does not hold its config: give the --config and --set the run used")
    notes = list(doc.get("notes", []))
    core = _native.TaskCore(None, cfg_text, [])
    if core.config_hash != doc["config_hash"]:
        notes.append("the config's hash is not the run's (the config tree may have gained keys since); "
                     "its evaluation episodes are the document's")
    cfg = types.SimpleNamespace(config_yaml=cfg_text)
    starts = uavroute.UavRouteEnv(cfg).episode_starts(doc["episodes"], doc["seed"], "eval")
    if not np.array_equal(np.asarray(starts), np.asarray(doc["detail"]["starts"], dtype=np.float64)):
        raise ValueError(
            "the config's evaluation episodes are not the document's starts: give the --config and --set the run used")
    detail = doc["detail"]
    runs_in = detail["runs"]
    names = [rep["policy"] for rep in doc["reports"]]
    runs = [(nm, runs_in[nm]["outcomes"], runs_in[nm]["steps"], runs_in[nm]["returns"]) for nm in names]
    refs = rolling = None
    if detail.get("reference_times") is not None:
        refs = list(uavroute.reference_times(cfg, episodes=doc["episodes"], seed=doc["seed"],
                                             cache_dir=reference_cache))
        rolling = rolling_reference_of(cfg_text, rolling_reference, doc["episodes"], doc["seed"],
                                       reference_cache, notes)
    elif rolling_reference != "off":
        notes.append("the run was evaluated without a reference (--no-reference): none added")
    reports, table = _report(core, runs, [runs_in[nm]["simulator"] for nm in names], refs, rolling)
    if "filter" in doc["reports"][0]:
        reports[0]["filter"] = doc["reports"][0]["filter"]
        table += filter_lines(reports[0]["filter"])
    out = dict(doc, reports=reports, table=table, config_yaml=cfg_text, notes=notes,
               rolling_reference=rolling_reference if rolling is not None else "off")
    out["detail"] = dict(detail, rolling_verdicts=rolling,
                         reference_times=None if refs is None else
                         [None if not np.isfinite(t) else float(t) for t in refs])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m uavroute.jsbsim eval",
        description="uavroute eval with JSBSim's F-16 (fixed) as the flight model: the evaluation "
        "episodes flown by the autopilot, reported as uavroute eval reports.",
    )
    add_arguments(ap)
    return run(ap.parse_args(argv))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--policy", required=True,
                    help="pursuit, wind_pursuit, dubins, random, or an exported policy .pt (with its .json sidecar)")
    ap.add_argument("--episodes", type=int, help="episodes (default: eval.episodes)")
    ap.add_argument("--seed", type=int, help="evaluation seed (default: eval.seed)")
    ap.add_argument("--config", help="YAML config of the task (baselines; an exported policy flies its sidecar's)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="config override, as uavroute eval --set (repeatable)")
    ap.add_argument("--baselines", nargs="*", metavar="NAME",
                    help="also fly baselines of the task in JSBSim on the same episodes, paired with the policy: "
                         "the ones named, or every one without a name (e.g. --baselines pursuit)")
    ap.add_argument("--no-point-mass", action="store_true",
                    help="leave out the column of the policy flown in the point mass on the same episodes")
    ap.add_argument("--no-reference", action="store_true", help="skip the point-mass minimum-time reference")
    ap.add_argument("--reference-cache", default="runs/.reference-cache",
                    help="reference cache folder (uavroute eval's; default runs/.reference-cache)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    ap.add_argument("--heading", choices=("track", "body"), default="track",
                    help="observed heading: the ground track (default, the point mass's ψ) or the nose")
    ap.add_argument("--rolling-reference", choices=ROLLING_REFERENCES, default="fit",
                    help="the lag-aware reference (which episodes a rolling aircraft can win at all) with the "
                         "roll model fitted to this F-16 (fit, default), the task's scenario.roll (config), or none")
    ap.add_argument("--out", default="eval.json", help="report file (default eval.json)")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")


def add_report_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("document", help="the JSON document of an earlier eval")
    ap.add_argument("--rolling-reference", choices=ROLLING_REFERENCES, default="fit",
                    help="as eval's (default fit)")
    ap.add_argument("--reference-cache", default="runs/.reference-cache", help="as eval's")
    ap.add_argument("--config", help="for a document without its config: the --config of its run")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="for a document without its config: the --set of its run (repeatable)")
    ap.add_argument("--out", help="write the new document here (default: print only)")


def run_report(args: argparse.Namespace) -> int:
    path = pathlib.Path(args.document)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable eval document ({e})") from e
    if not isinstance(doc, dict) or not {"reports", "detail", "config_hash", "seed", "episodes"} <= doc.keys():
        raise ValueError(f"{path}: not a document of python -m uavroute.jsbsim eval")
    cfg_text = None
    try:
        if "config_yaml" not in doc:
            cfg_text, _ = task_config(doc["policy"], args.config, args.overrides, doc["episodes"], doc["seed"])
        elif args.config or args.overrides:
            raise ValueError(f"{path} holds its config: drop --config and --set")
        new = rereport(doc, rolling_reference=args.rolling_reference, reference_cache=args.reference_cache,
                       config_yaml=cfg_text)
    except (KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a document of python -m uavroute.jsbsim eval (missing or bad {e})") from e
    for note in new["notes"][len(doc.get("notes", [])):]:
        print(f"note: {note}", file=sys.stderr)
    print(f"{path} reported again: JSBSim F-16 ({new['heading']} heading), {new['episodes']} evaluation "
          f"episodes, seed {new['seed']}")
    print(new["table"], end="")
    if args.out:
        _write(pathlib.Path(args.out), new)
        print(f"report: {args.out}")
    return 0


def _write(out: pathlib.Path, doc: dict[str, Any]) -> None:
    """Writes ``doc`` to ``out`` atomically."""
    if out.parent != pathlib.Path(""):
        out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, out)


def run(args: argparse.Namespace) -> int:
    doc = evaluate(
        args.policy, args.config, episodes=args.episodes, seed=args.seed, overrides=args.overrides,
        baselines=False if args.baselines is None else (args.baselines or True), point_mass=not args.no_point_mass, reference=not args.no_reference,
        reference_cache=args.reference_cache, jobs=args.jobs, heading=args.heading,
        rolling_reference=args.rolling_reference, quiet=args.quiet,
    )
    for note in doc["notes"]:
        print(f"note: {note}", file=sys.stderr)
    print(f"JSBSim F-16 ({doc['heading']} heading), {doc['episodes']} evaluation episodes, seed "
          f"{doc['seed']}, {doc['jobs']} job(s), {doc['wall_s']:.0f} s")
    print(doc["table"], end="")
    _write(pathlib.Path(args.out), doc)
    print(f"report: {args.out}")
    return 0
