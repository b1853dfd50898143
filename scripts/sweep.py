#!/usr/bin/env python3
"""Sweeps and multi-seed experiments on Ray Tune; every trial is a real `uavroute train`.

    .venv/bin/python scripts/sweep.py SWEEP.yaml [--root runs/sweeps] [--name NAME]
        [--address auto] [--num-cpus N] [--resume] [--set key=value ...] [--seeds 1,2]

One machine by default (an embedded Ray with this machine's CPUs); `--address auto`
(or `ray://…`, `HOST:PORT`) runs the same sweep on a Ray cluster. The sweep file format,
the folder layout and the cluster commands are in docs/sweeps.md. Called as a function
(`main(argv)`) in a process where Ray is already initialised, a sweep uses that Ray
session and leaves it running.

Each trial runs `target/release/uavroute train --progress-json - --out <trial>/run` as a
subprocess and turns its progress lines into `tune.report` calls (the run folder's
checkpoint.pt as the trial's checkpoint), so schedulers such as ASHA stop poor trials
early (the trainer gets SIGTERM and leaves a consistent, resumable run folder). With
`seeds` of two or more, a trial is one configuration: `train --seeds` trains its seeds
as one batch in one process into `<trial>/run/seed<K>/`, and its metrics are over its
seeds (held-out success: the IQM of the seeds' evaluations; eval_*: the IQM of the
seeds' evaluations), so ASHA and the IQM table see seeds as replicates. A
trainer interrupted by anything but the driver (a signal from elsewhere, a lost
worker) is retried by Tune (`max_failures`) and continues from its run folder
(`uavroute train --resume`), as does every unfinished, interrupted or failed trial
after `--resume`. After the sweep: `<root>/<name>/table.csv` and `table.md` (every
trial's values and final metrics, plus IQM and a 95 % stratified-bootstrap CI across
seeds for each group), `best_config.yaml` (accepted by `uavroute train --config`) and
`manifest.tsv`.
Exit codes: 0 all trials finished or were stopped by the scheduler, 1 a trial failed
or stayed interrupted after its retries, 2 a bad sweep file or command line (nothing
started), 130 the sweep itself was interrupted (Ctrl-C, SIGINT: the shell's
convention, 128 + SIGINT; continue with `--resume`).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import rlstats  # noqa: E402

BIN = ROOT / "target" / "release" / "uavroute"

#: Metrics of every progress line of `train --progress-json`.
PROGRESS_METRICS = (
    "episode", "env_steps", "grad_steps", "rolling_success", "epsilon", "loss",
    "heldout_success", "heldout_mean_steps", "wall_s",
)
#: Metrics of the final `uavroute eval` (sweeps with an `evaluate` section).
EVAL_METRICS = (
    "eval_success", "eval_success_winnable", "eval_time_ratio", "eval_left_area", "eval_timeout",
)
SWEEP_KEYS = {
    "name", "base_config", "set", "space", "variants", "seeds", "metric", "mode",
    "num_samples", "scheduler", "search", "resources", "evaluate", "max_concurrent",
    "max_failures",
}
SPACE_KINDS = ("grid", "choice", "uniform", "loguniform", "randint")
#: Tune's retries of a trial whose trainer was interrupted or failed (sweep key
#: max_failures); each retry resumes from the trial's run folder.
MAX_FAILURES = 2
#: Exit code after Ctrl-C (SIGINT): the shell's 128 + signal number.
EXIT_INTERRUPTED = 128 + signal.SIGINT
#: In a trial folder: the driver itself stopped the trainer (e.g. ASHA), as opposed to
#: a signal from elsewhere. Written by `cleanup` before its SIGTERM.
STOPPED_BY_DRIVER = "stopped_by_driver"
#: Starts each attempt's command line in the trial's trainer.stderr.
START = "sweep.py: "


class SweepError(Exception):
    """A bad sweep file or command line: reported before anything starts, exit 2."""


# ---------------------------------------------------------------- sweep file


def load_sweep(path: pathlib.Path, extra_sets: list[str], seeds: list[int] | None) -> dict:
    """Reads and checks a sweep file; every value is validated by the trainer's own
    config code (through the `uavroute` Python module) before any trial starts."""
    try:
        spec = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"sweep file '{path}' does not exist") from None
    except yaml.YAMLError as e:
        raise SweepError(f"sweep file '{path}' is not valid YAML: {e}") from None
    if not isinstance(spec, dict):
        raise SweepError(f"sweep file '{path}' must be a mapping (see docs/sweeps.md)")
    unknown = set(spec) - SWEEP_KEYS
    if unknown:
        raise SweepError(f"{path}: unknown key(s) {sorted(unknown)}; known: {sorted(SWEEP_KEYS)}")
    spec.setdefault("name", path.stem)
    base = spec.get("base_config", "configs/default.yaml")
    base_path = (ROOT / base) if not pathlib.Path(base).is_absolute() else pathlib.Path(base)
    if not base_path.is_file():
        raise SweepError(f"{path}: base_config '{base}' does not exist")
    spec["base_config"] = str(base_path)
    fixed = dict(spec.get("set") or {})
    for s in extra_sets:
        if "=" not in s:
            raise SweepError(f"--set '{s}' is not key=value")
        k, v = s.split("=", 1)
        fixed[k.strip()] = yaml.safe_load(v)
    spec["set"] = fixed
    space = dict(spec.get("space") or {})
    if seeds is not None:
        spec["seeds"] = seeds
    if spec.get("seeds") is not None:
        if "seed" in space:
            raise SweepError(f"{path}: give the seeds either as 'seeds' or as space.seed, not both")
        if (not isinstance(spec["seeds"], list) or not spec["seeds"]
                or not all(isinstance(k, int) and not isinstance(k, bool) for k in spec["seeds"])):
            raise SweepError(f"{path}: seeds must be a non-empty list of integers")
        if len(set(spec["seeds"])) != len(spec["seeds"]):
            raise SweepError(f"{path}: seeds {spec['seeds']} name a seed twice")
        if len(spec["seeds"]) == 1:
            space["seed"] = {"grid": spec["seeds"]}
    variants = spec.get("variants")
    if variants is not None and (not isinstance(variants, dict) or not variants):
        raise SweepError(f"{path}: variants must map names to override dicts")
    if not space and not variants and batch_seeds(spec) is None:
        raise SweepError(f"{path}: the search space is empty; give 'space', 'variants' or 'seeds'")
    for key, dist in space.items():
        check_dist(path, key, dist)
    spec["space"] = space
    spec["variants"] = {str(k): dict(v or {}) for k, v in (variants or {}).items()}
    check_values(path, spec)
    spec.setdefault("mode", "max")
    if spec["mode"] not in ("min", "max"):
        raise SweepError(f"{path}: mode must be min or max, not {spec['mode']!r}")
    metrics = PROGRESS_METRICS + (EVAL_METRICS if spec.get("evaluate") else ())
    spec.setdefault("metric", "heldout_success")
    if spec["metric"] not in metrics:
        hint = "" if spec.get("evaluate") else " (eval_* metrics need an 'evaluate' section)"
        raise SweepError(f"{path}: metric '{spec['metric']}' is not reported by the trainer; "
                         f"choose one of {', '.join(metrics)}{hint}")
    if spec["metric"] == "heldout_success" and fixed.get("training.heldout_every") == 0:
        raise SweepError(f"{path}: metric heldout_success needs training.heldout_every > 0")
    sched = spec.get("scheduler")
    if sched is not None:
        if not isinstance(sched, dict) or set(sched) != {"asha"}:
            raise SweepError(f"{path}: scheduler must be {{asha: {{...}}}}")
        if spec["metric"] in EVAL_METRICS:
            raise SweepError(f"{path}: ASHA needs a metric reported during training, not {spec['metric']}")
    search = spec.get("search")
    if search not in (None, "optuna"):
        raise SweepError(f"{path}: search must be optuna or absent, not {search!r}")
    if search == "optuna" and (any("grid" in d for d in space.values()) or variants):
        raise SweepError(f"{path}: optuna samples; it cannot take grid values or variants "
                         "(a seeds list of one seed is a grid over space.seed: give it as set.seed)")
    ev = spec.get("evaluate")
    if ev is not None:
        if not isinstance(ev, dict) or set(ev) - {"policy", "episodes", "reference"}:
            raise SweepError(f"{path}: evaluate takes policy (best.pt | checkpoint.pt), episodes, reference")
        if ev.setdefault("policy", "best.pt") not in ("best.pt", "checkpoint.pt"):
            raise SweepError(f"{path}: evaluate.policy must be best.pt or checkpoint.pt")
        ev.setdefault("episodes", 5000)
        ev.setdefault("reference", True)
    spec["num_samples"] = int(spec.get("num_samples", 1))
    spec.setdefault("max_failures", MAX_FAILURES)
    mf = spec["max_failures"]
    if not isinstance(mf, int) or isinstance(mf, bool) or mf < 0:
        raise SweepError(f"{path}: max_failures must be an integer >= 0")
    spec["resources"] = {"cpu": 1, **(spec.get("resources") or {})}
    return spec


def batch_seeds(spec: dict) -> list[int] | None:
    """The seeds every trial trains as one batch (`uavroute train --seeds`, docs/seeds.md),
    so that a trial is one configuration and its seeds are replicates for ASHA and the
    IQM table: the sweep's `seeds` when it names two or more. One seed runs as a single
    run, a trial per value of `space.seed` (the batched path costs 1.3× a single run
    at S = 1)."""
    seeds = spec.get("seeds")
    return list(seeds) if seeds is not None and len(seeds) >= 2 else None


def checkpoints(run_dir: pathlib.Path, seeds: list[int] | None) -> list[pathlib.Path]:
    """The checkpoint files a trial's run folder holds once it can be resumed."""
    if seeds is None:
        return [run_dir / "checkpoint.pt"]
    return [run_dir / "seeds.json"] + [run_dir / f"seed{k}" / "checkpoint.pt" for k in seeds]


def run_episodes(summary: dict) -> int:
    """Episodes a finished or interrupted run flew: a single run's, or the fewest of a
    batch's seeds (those that did not stop on an error)."""
    if "episodes" in summary:
        return summary["episodes"]
    return min((s["summary"]["episodes"] for s in summary["seeds"] if s.get("summary")), default=0)


def failed_seeds(run_dir: pathlib.Path) -> dict[int, str]:
    """{seed: error} of a batch trial's seeds that stopped on an error (empty for a
    single run)."""
    try:
        seeds = json.loads((run_dir / "summary.json").read_text()).get("seeds", [])
    except (OSError, ValueError):
        return {}
    return {r["seed"]: r["error"] for r in seeds if r.get("error")}


def check_dist(path, key: str, dist: Any) -> None:
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in SPACE_KINDS:
        raise SweepError(f"{path}: space.{key} must be one of {{grid: [...]}}, {{choice: [...]}}, "
                         f"{{uniform: [lo, hi]}}, {{loguniform: [lo, hi]}}, {{randint: [lo, hi]}}")
    kind, arg = next(iter(dist.items()))
    if not isinstance(arg, list) or not arg:
        raise SweepError(f"{path}: space.{key}.{kind} needs a non-empty list")
    if kind in ("uniform", "loguniform", "randint"):
        if len(arg) != 2 or not all(isinstance(x, (int, float)) for x in arg) or not arg[0] < arg[1]:
            raise SweepError(f"{path}: space.{key}.{kind} needs [low, high] with low < high")
        if kind == "loguniform" and arg[0] <= 0:
            raise SweepError(f"{path}: space.{key}.loguniform needs low > 0")


def check_values(path, spec: dict) -> None:
    """Every value of the space (each bound of a range) and every variant, one at a
    time on top of the base config and the fixed overrides, through the trainer's
    validation. Combinations are checked by the trainer when a trial starts."""
    try:
        import uavroute
    except ImportError:
        raise SweepError("the Python module uavroute is missing: run scripts/setup.sh") from None
    fixed = spec["set"]

    def check(label: str, sets: dict) -> None:
        try:
            uavroute.make_env(spec["base_config"], **{**fixed, **sets})
        except (ValueError, TypeError) as e:
            raise SweepError(f"{path}: {label}: {e}") from None

    check("set", {})
    for key, dist in spec["space"].items():
        kind, arg = next(iter(dist.items()))
        for v in arg:
            check(f"space.{key} = {v!r}", {key: v})
    for name, sets in spec["variants"].items():
        check(f"variant {name}", sets)


def param_space(spec: dict) -> dict:
    from ray import tune

    make = {
        "grid": tune.grid_search, "choice": tune.choice,
        "uniform": lambda a: tune.uniform(*a), "loguniform": lambda a: tune.loguniform(*a),
        "randint": lambda a: tune.randint(a[0], a[1] + 1),
    }
    space = {}
    if spec["variants"]:
        space["variant"] = tune.grid_search(list(spec["variants"]))
    for key, dist in spec["space"].items():
        kind, arg = next(iter(dist.items()))
        space[key] = make[kind](arg)
    return space


# ---------------------------------------------------------------- one trial


#: Runs between the fork and the trainer's exec, in a fresh single-threaded Python:
#: asks the kernel for SIGTERM when the parent (the trial's Ray worker) dies, undoes
#: the SIGINT block that Ray's processes pass on, then execs the trainer, which keeps
#: the pid and both settings (PR_SET_PDEATHSIG survives exec).
_LAUNCHER = """
import ctypes, os, signal, sys
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
try:
    ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
except (AttributeError, OSError):
    pass  # not Linux: a lost worker's trainer runs on to its next progress line
if os.getppid() != int(sys.argv[1]):
    sys.exit(1)  # the worker died before prctl: nobody is left to read the trainer
os.execv(sys.argv[2], sys.argv[2:])
"""


def spawn_trainer(cmd: list[str], stdout, stderr) -> subprocess.Popen:
    """Starts `cmd` so that it gets SIGTERM (and checkpoints) if the trial's worker dies.

    No `preexec_fn`: Python runs it in the child between fork and exec, and in a
    multithreaded parent such as a Ray worker that child may deadlock on a lock
    another thread held at the fork (the subprocess docs say so), whatever the
    function does; loading libc with ctypes there allocates and takes the loader's
    locks. The parent-death signal is therefore set by `_LAUNCHER`, a separate,
    single-threaded interpreter that execs the trainer. The signal follows the
    forking thread, and Tune runs a trial's methods on the worker's main thread, so
    it fires when the worker process dies. `start_new_session`: a Ctrl-C in the
    terminal goes to the driver only, which stops each trainer itself (`cleanup`),
    rather than to every trainer at once as a stop from elsewhere."""
    return subprocess.Popen(
        [sys.executable, "-I", "-S", "-c", _LAUNCHER, str(os.getpid()), *cmd],
        stdout=stdout, stderr=stderr, text=True, start_new_session=True,
    )


def wait_for_previous_trainer(pid_file: pathlib.Path, node_id: str, run_dir: pathlib.Path,
                              timeout: float = 120.0) -> None:
    """A retry after a lost worker waits until that worker's trainer (which got SIGTERM
    from the kernel) has checkpointed and exited, so that two trainers never write one
    run folder. Only on the node that ran it (its pid means nothing elsewhere); on
    another node the old trainer stops by itself on the same SIGTERM."""
    try:
        old_node, pid = pid_file.read_text().split()
        pid = int(pid)
    except (OSError, ValueError):
        return
    deadline = time.monotonic() + timeout
    while old_node == node_id and runs_trainer(pid, run_dir):
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            return
        time.sleep(0.2)


def runs_trainer(pid: int, run_dir: pathlib.Path) -> bool:
    """Whether process `pid` is alive and a trainer of `run_dir` (a zombie has no
    command line; without /proc, not Linux, nothing is known)."""
    try:
        cmdline = pathlib.Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return str(run_dir).encode() in cmdline.split(b"\0")


class TrainerInterrupted(RuntimeError):
    """The trainer stopped on a signal that the driver did not send: a `kill` from
    elsewhere, the kernel after its worker died, or a shutdown. Its run folder is
    consistent, so Tune's retry (or `--resume`) continues it."""


def check_exit(rc: int, last: dict, stderr_path: pathlib.Path) -> None:
    """Raises unless the trainer ran to its end. A trainer that exits 0 with
    `interrupted` was stopped by a signal from elsewhere: the driver's own stop
    (`cleanup`) never runs while a `step` reads the trainer."""
    if rc < 0:
        raise TrainerInterrupted(f"uavroute train was killed by signal {-rc} ({signal.strsignal(-rc)}) "
                                 f"after episode {last.get('episode', 0)}")
    if rc != 0:
        tail = attempt_stderr(stderr_path)[-5:]
        raise RuntimeError(f"uavroute train exited with {rc}: " + " | ".join(tail))
    if last.get("event") != "done" or last.get("interrupted"):
        raise TrainerInterrupted(f"uavroute train was interrupted at episode {last.get('episode', 0)} "
                                 "by a signal the sweep did not send")


def attempt_stderr(stderr_path: pathlib.Path) -> list[str]:
    """The lines the last trainer wrote to the trial's stderr file, which holds every
    attempt of a retried trial, each after its `START` line."""
    lines = stderr_path.read_text().strip().splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(START)]
    return lines[starts[-1] + 1:] if starts else lines


def trial_overrides(params: dict, spec: dict) -> list[str]:
    sets = dict(spec["set"])
    params = dict(params)
    variant = params.pop("variant", None)
    if variant is not None:
        sets.update(spec["variants"][variant])
    sets.update(params)
    return [f"{k}={json.dumps(v)}" for k, v in sets.items()]


def trainer_trial_class():
    """The Tune trainable, built on first use so that importing this script needs no Ray."""
    from ray import tune

    class TrainerTrial(tune.Trainable):
        """One `uavroute train` subprocess; each `step` returns its next progress line
        that holds the sweep's metric. `cleanup` (Tune's graceful stop, e.g. by ASHA)
        sends the trainer SIGTERM and waits, so it writes its checkpoint and exits.
        Any other end short of the last episode raises, so Tune retries the trial
        and the retry resumes from the run folder."""

        def setup(self, config: dict, spec: dict) -> None:
            self.spec, self.params = spec, dict(config)
            storage = getattr(self, "_storage", None)
            self.trial_dir = pathlib.Path(storage.trial_fs_path if storage else self.logdir)
            self.run_dir = self.trial_dir / "run"
            self.proc = None
            self.last: dict[str, Any] = {}
            import ray

            self.node_id = ray.get_runtime_context().get_node_id()
            self.node = self.node_id[:12]

        def start(self) -> None:
            spec = self.spec
            self.trial_dir.mkdir(parents=True, exist_ok=True)
            pid_file = self.trial_dir / "trainer.pid"
            wait_for_previous_trainer(pid_file, self.node_id, self.run_dir)
            (self.trial_dir / STOPPED_BY_DRIVER).unlink(missing_ok=True)
            seeds = batch_seeds(spec)
            if all(p.is_file() for p in checkpoints(self.run_dir, seeds)):
                cmd = [str(BIN), "train", "--quiet", "--resume", str(self.run_dir)]
            else:
                cmd = [str(BIN), "train", "--quiet", "--force", "--config", spec["base_config"],
                       "--out", str(self.run_dir)]
                if seeds is not None:
                    cmd += ["--seeds", ",".join(map(str, seeds))]
                else:
                    cmd += ["--set", "seeds=null"]  # one seed: never the base config's list
                for s in trial_overrides(self.params, spec):
                    cmd += ["--set", s]
            cmd += ["--progress-json", "-"]
            self.stderr_path = self.trial_dir / "trainer.stderr"
            self.err = open(self.stderr_path, "a")
            # One line per start: a retried or resumed trial shows each attempt.
            self.err.write(f"{START}{' '.join(cmd)}\n")
            self.err.flush()
            self.proc = spawn_trainer(cmd, stdout=subprocess.PIPE, stderr=self.err)
            pid_file.write_text(f"{self.node_id} {self.proc.pid}\n")

        def step(self) -> dict:
            if self.proc is None:
                self.start()
            metric = self.spec["metric"]
            for line in self.proc.stdout:
                if not line.startswith("{"):
                    continue
                self.last = json.loads(line)
                event = self.last["event"]
                if event != "done" and self.last.get(metric) is not None:
                    return {**metrics_of(self.last, event == "checkpoint"), "node": self.node}
            rc = self.proc.wait()
            self.err.close()
            # A batch whose other seeds finished when one stopped on an error (a
            # deterministic divergence: a retry would diverge again) is a result, the
            # failed seeds left out of its figures and named in the table.
            if not (rc == 1 and failed_seeds(self.run_dir) and self.last.get("event") == "done"
                    and not self.last.get("interrupted")):
                check_exit(rc, self.last, self.stderr_path)
            final = metrics_of(self.last, should_checkpoint=True)
            if self.spec.get("evaluate"):
                final.update(evaluate_trial(self.run_dir, self.spec))
            final.setdefault(metric, float("nan"))
            return {**final, "node": self.node, "finished": True, "done": True}

        def save_checkpoint(self, checkpoint_dir: str) -> None:
            files = checkpoints(self.run_dir, batch_seeds(self.spec))
            files += [p.parent / "config.yaml" for p in files if p.name == "checkpoint.pt"]
            files.append(self.run_dir / "config.yaml")
            for src in dict.fromkeys(files):
                if src.is_file():
                    dst = pathlib.Path(checkpoint_dir) / src.relative_to(self.run_dir)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    # checkpoint.pt is replaced atomically, so an open file is always whole.
                    with open(src, "rb") as f, open(dst, "wb") as g:
                        shutil.copyfileobj(f, g)

        def load_checkpoint(self, checkpoint_dir: str) -> None:
            # The run folder normally survives, and its checkpoints (written when the
            # trainer was stopped) are newer than Tune's copy; this rebuilds it where not.
            if not all(p.is_file() for p in checkpoints(self.run_dir, batch_seeds(self.spec))):
                shutil.copytree(checkpoint_dir, self.run_dir, dirs_exist_ok=True)

        def cleanup(self) -> None:
            if self.proc is not None and self.proc.poll() is None:
                (self.trial_dir / STOPPED_BY_DRIVER).write_text(f"{self.last.get('episode', 0)}\n")
                self.proc.send_signal(signal.SIGTERM)
                try:
                    self.proc.wait(timeout=120)
                except subprocess.TimeoutExpired:
                    self.proc.kill()

    return TrainerTrial


def metrics_of(line: dict, should_checkpoint: bool) -> dict:
    """A progress line as Tune metrics (known values only)."""
    m = {k: v for k, v in line.items() if k not in ("event", "interrupted") and v is not None}
    m["should_checkpoint"] = should_checkpoint
    return m


def evaluate_trial(run_dir: pathlib.Path, spec: dict) -> dict:
    """The trial's eval_* metrics: its run's, or for a batch the IQM over its seeds of
    each seed's (each seed's eval.json in its own folder)."""
    sweeps_root = run_dir.parent.parent.parent
    seeds = batch_seeds(spec)
    if seeds is None:
        return evaluate(run_dir, spec["evaluate"], sweeps_root)
    failed = failed_seeds(run_dir)
    per_seed = [evaluate(run_dir / f"seed{k}", spec["evaluate"], sweeps_root) for k in seeds if k not in failed]
    # Imported here: this runs in a Ray worker, which has the checkout (as it has the
    # trainer's binary) but not scripts/ on its path.
    sys.path.insert(0, str(ROOT / "scripts"))
    import rlstats as stats
    out = {}
    for key in per_seed[0]:
        xs = [m[key] for m in per_seed if m[key] is not None]
        out[key] = stats.iqm(xs) if xs else None
    return out


def evaluate(run_dir: pathlib.Path, ev: dict, sweeps_root: pathlib.Path) -> dict:
    """`uavroute eval` of a run's policy on the evaluation episodes (eval.json in the
    run folder) as eval_* metrics. The reference cache sits in the sweeps root
    (`<root>/.reference-cache`), shared by every sweep there."""
    out = run_dir / "eval.json"
    cmd = [str(BIN), "eval", "--policy", str(run_dir / ev["policy"]), "--episodes", str(ev["episodes"]),
           "--out", str(out), "--set", f"logging.runs_dir={sweeps_root}"]
    if not ev["reference"]:
        cmd.append("--no-reference")
    r = subprocess.run(cmd, capture_output=True, text=True)
    (run_dir / "eval.log").write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        raise RuntimeError(f"uavroute eval exited with {r.returncode}: {r.stderr.strip()[-500:]}")
    return eval_metrics(out)


def eval_metrics(report: pathlib.Path) -> dict:
    """The eval_* metrics of an eval.json."""
    rep = json.loads(report.read_text())["reports"][0]
    ref = rep.get("reference") or {}
    return {
        "eval_success": rep["success_rate"],
        "eval_success_winnable": ref.get("success_among_winnable"),
        "eval_time_ratio": (ref.get("time_ratio") or {}).get("mean"),
        "eval_left_area": rep["failures"].get("left_area", 0),
        "eval_timeout": rep["failures"].get("timeout", 0),
    }


# ---------------------------------------------------------------- the sweep


def build_tuner(spec: dict, exp_dir: pathlib.Path, resume: bool):
    from ray import cloudpickle, tune
    from ray.tune.schedulers import ASHAScheduler

    if __name__ != "__main__":
        # Imported (`main` called from another program): a Ray worker need not be able to
        # import this script by name, so the trainable's functions travel by value, as
        # they do when the script runs as __main__.
        cloudpickle.register_pickle_by_value(sys.modules[__name__])
    trainable = tune.with_resources(
        tune.with_parameters(trainer_trial_class(), spec=spec), {"cpu": spec["resources"]["cpu"]}
    )
    if resume:
        # Errored trials too: an interrupted or failed trainer left a consistent run
        # folder, and the trainable continues from it (`train --resume`), not from zero.
        return tune.Tuner.restore(str(exp_dir), trainable, resume_unfinished=True,
                                  resume_errored=True, restart_errored=False)
    scheduler = None
    if spec.get("scheduler"):
        a = {"time_attr": "episode", "grace_period": 500, "reduction_factor": 2,
             **spec["scheduler"]["asha"]}
        scheduler = ASHAScheduler(**a)
    search = None
    if spec.get("search") == "optuna":
        try:
            from ray.tune.search.optuna import OptunaSearch
        except ImportError:
            raise SweepError("search: optuna needs the optuna package (scripts/setup.sh installs it)") from None
        search = OptunaSearch()
    tune_config = tune.TuneConfig(
        metric=spec["metric"], mode=spec["mode"], num_samples=spec["num_samples"],
        scheduler=scheduler, search_alg=search,
        max_concurrent_trials=spec.get("max_concurrent"),
        # Plain folder names: the trial's values are in its config.yaml and the table.
        trial_dirname_creator=lambda t: f"trial_{t.trial_id}",
    )
    run_config = tune.RunConfig(
        name=exp_dir.name, storage_path=str(exp_dir.parent),
        # A retry resumes the trial's run folder: a trainer interrupted from elsewhere
        # or a lost worker costs only the episodes since the last checkpoint.
        failure_config=tune.FailureConfig(max_failures=spec["max_failures"]),
        checkpoint_config=tune.CheckpointConfig(num_to_keep=1, checkpoint_at_end=True),
        verbose=1,
    )
    return tune.Tuner(trainable, param_space=param_space(spec), tune_config=tune_config,
                      run_config=run_config)


def trial_rows(results, spec: dict) -> list[dict]:
    """One row per trial: its values, status and final metrics."""
    keys = (["variant"] if spec["variants"] else []) + list(spec["space"])
    # The experiment state Ray saved at the end: a trial interrupted with the sweep is
    # saved PENDING (to be resumed), a finished or scheduler-stopped one TERMINATED.
    from ray.tune import ExperimentAnalysis

    saved = {t.trial_id: t.status for t in ExperimentAnalysis(results.experiment_path).trials}
    states = [saved.get((r.metrics or {}).get("trial_id"), "PENDING") for r in results]
    rows = []
    for r, state in zip(results, states):
        m = r.metrics or {}
        trial_dir = pathlib.Path(r.path)
        status, note = run_status(trial_dir, r.error, state)
        df = r.metrics_dataframe
        best_heldout = None
        if df is not None and "heldout_success" in df:
            best_heldout = df["heldout_success"].max()
        row = {"trial": m.get("trial_id") or trial_dir.name.removeprefix("trial_"),
               **{k: (r.config or {}).get(k) for k in keys}, "status": status}
        if batch_seeds(spec) is not None:
            row["seeds"] = ",".join(map(str, batch_seeds(spec)))
        for k in ("episode", "env_steps", "heldout_success", "rolling_success", "wall_s") + EVAL_METRICS:
            if k.startswith("eval_") and not spec.get("evaluate"):
                continue
            row[k] = m.get(k)
        row["best_heldout_success"] = best_heldout
        row["node"] = m.get("node")
        row["run"] = str(trial_dir / "run")
        row["note"] = note
        rows.append(row)
    order = list(spec["variants"])
    rows.sort(key=lambda x: [order.index(x["variant"]) if order else 0,
                             *[str(x.get(k)) for k in keys]])
    return rows


def run_status(trial_dir: pathlib.Path, error, state: str) -> tuple[str, str]:
    """finished | stopped early (by the driver's scheduler) | interrupted (by a signal
    from elsewhere, retries used up) | failed | unfinished (interrupted with the
    sweep), from Ray's trial state and the trial folder itself."""
    run_dir = trial_dir / "run"
    if error is not None:
        last = str(error).strip().splitlines()[-1][:300]
        if TrainerInterrupted.__name__ in str(error):
            return "interrupted", f"{last}; no retries left: continue with --resume"
        return "failed", last
    if state != "TERMINATED":
        return "unfinished", "interrupted with the sweep: continue with --resume"
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return "unfinished", "no summary.json: interrupted, continue with --resume"
    try:
        planned = yaml.safe_load((run_dir / "config.yaml").read_text())["training"]["episodes"]
    except (OSError, KeyError, TypeError):
        planned = None
    episodes = run_episodes(summary)
    if summary.get("interrupted") and (planned is None or episodes < planned):
        if (trial_dir / STOPPED_BY_DRIVER).is_file():
            return "stopped early", f"stopped by the scheduler at episode {episodes}"
        return "interrupted", (f"interrupted at episode {episodes} by a signal the "
                               "sweep did not send: uavroute train --resume continues it")
    failed = failed_seeds(run_dir)
    if failed:
        k, e = next(iter(failed.items()))
        return "finished", (f"seed(s) {', '.join(map(str, failed))} stopped on an error, left out "
                            f"of the figures (seed {k}: {e[:200]})")
    return "finished", ""


def fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def seed_final(run: pathlib.Path, metric: str) -> float | None:
    """One seed's final `metric`, read from its run folder: the last held-out
    evaluation, its eval.json, or its summary.json."""
    try:
        if metric == "heldout_success":
            with open(run / "heldout.csv") as f:
                rows = list(csv.DictReader(f))
            return float(rows[-1]["success_rate"]) if rows else None
        if metric in EVAL_METRICS:
            return eval_metrics(run / "eval.json")[metric]
        summary = json.loads((run / "summary.json").read_text())
        return summary.get({"episode": "episodes"}.get(metric, metric))
    except (OSError, ValueError, KeyError):
        return None


def seed_groups(rows: list[dict], spec: dict) -> list[tuple[str, list[float]]]:
    """Final metric per group of trials that differ only in their seed, or per trial of
    a batch of seeds (each seed's final from its own folder)."""
    keys = (["variant"] if spec["variants"] else []) + [k for k in spec["space"] if k != "seed"]
    seeds = batch_seeds(spec)
    if seeds is not None:
        groups = []
        for r in rows:
            if r["status"] == "failed":
                continue
            failed = failed_seeds(pathlib.Path(r["run"]))
            xs = [seed_final(pathlib.Path(r["run"]) / f"seed{k}", spec["metric"]) for k in seeds if k not in failed]
            xs = [float(x) for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
            if xs:
                groups.append((", ".join(f"{k}={fmt(r.get(k))}" for k in keys) or "all", xs))
        return groups
    if "grid" not in spec["space"].get("seed", {}):
        return []
    groups: dict[str, list[float]] = {}
    for r in rows:
        v = r.get(spec["metric"])
        if r["status"] == "failed" or v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        label = ", ".join(f"{k}={fmt(r.get(k))}" for k in keys) or "all"
        groups.setdefault(label, []).append(float(v))
    return list(groups.items())


def write_outputs(rows: list[dict], spec: dict, exp_dir: pathlib.Path, best) -> None:
    cols = list(rows[0]) if rows else []
    with open(exp_dir / "table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    md = [f"# Sweep {spec['name']}", "",
          f"metric `{spec['metric']}` ({spec['mode']}), {len(rows)} trials; base config "
          f"`{os.path.relpath(spec['base_config'], ROOT)}`", "",
          "| " + " | ".join(c for c in cols if c != "run") + " |",
          "|" + "---|" * (len(cols) - 1)]
    md += ["| " + " | ".join(fmt(r[c]) for c in cols if c != "run") + " |" for r in rows]
    groups = seed_groups(rows, spec)
    if groups:
        md += ["", f"Across seeds (SPEC §11): IQM of the final `{spec['metric']}` with a 95 % "
               "stratified-bootstrap CI", "", "| group | seeds | IQM | 95 % CI | min | max |", "|---|---|---|---|---|---|"]
        for label, xs in groups:
            s = rlstats.summary(xs)
            md.append(f"| {label} | {len(xs)} | {s['iqm']:.4f} | {s['ci95'][0]:.4f}–{s['ci95'][1]:.4f} "
                      f"| {min(xs):.4f} | {max(xs):.4f} |")
    if best is not None:
        md += ["", f"Best trial: `{pathlib.Path(best.path).name}` → `best_config.yaml`"]
    (exp_dir / "table.md").write_text("\n".join(md) + "\n")
    # experiment, variant, seed, run folder: what scripts/summarize.py reads.
    keys = [k for k in spec["space"] if k != "seed"]
    with open(exp_dir / "manifest.tsv", "w") as f:
        for r in rows:
            if r["status"] != "failed":
                label = r.get("variant") or ",".join(f"{k}={fmt(r.get(k))}" for k in keys) or r["trial"]
                if batch_seeds(spec) is None:
                    f.write(f"{spec['name']}\t{label}\t{r.get('seed', '')}\t{r['run']}\n")
                    continue
                failed = failed_seeds(pathlib.Path(r["run"]))
                for k in (k for k in batch_seeds(spec) if k not in failed):
                    f.write(f"{spec['name']}\t{label}\t{k}\t{pathlib.Path(r['run']) / f'seed{k}'}\n")
    if best is not None:
        shutil.copyfile(pathlib.Path(best.path) / "run" / "config.yaml", exp_dir / "best_config.yaml")


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=pathlib.Path, help="sweep file (YAML, docs/sweeps.md)")
    ap.add_argument("--root", type=pathlib.Path, default=ROOT / "runs" / "sweeps", help="sweeps folder")
    ap.add_argument("--name", help="experiment name (default: the sweep's name)")
    ap.add_argument("--address", help="Ray cluster address (auto, HOST:PORT, ray://…); default: embedded")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the embedded Ray (default: all)")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override for every trial")
    ap.add_argument("--seeds", help="replace the sweep's seeds, e.g. 1,2,3")
    ap.add_argument("--eval-episodes", type=int, help="replace evaluate.episodes")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",")] if a.seeds else None
    except ValueError:
        print(f"sweep: --seeds '{a.seeds}' must be integers like 1,2,3", file=sys.stderr)
        return 2
    try:
        spec = load_sweep(a.sweep, a.set, seeds)
        if a.eval_episodes is not None and spec.get("evaluate"):
            spec["evaluate"]["episodes"] = a.eval_episodes
        if a.name:
            spec["name"] = a.name
        if not BIN.is_file():
            raise SweepError(f"{BIN} is missing: run cargo build --release")
        exp_dir = (a.root / spec["name"]).resolve()
        if a.resume and not (exp_dir / "tuner.pkl").exists():
            raise SweepError(f"--resume: no sweep to continue in '{exp_dir}'")
        if not a.resume and exp_dir.exists() and any(exp_dir.iterdir()):
            raise SweepError(f"'{exp_dir}' already holds a sweep: --resume it, or give another --name")
    except SweepError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    import ray

    # Short tiny-budget trials checkpoint often; Ray's warning about it is noise here.
    os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")
    if ray.is_initialized():
        # A caller that already runs Ray in this process (several sweeps in one Python,
        # the tests): the sweep uses that session and leaves it running.
        if a.address or a.num_cpus is not None:
            print("sweep: note: Ray is already initialised in this process; "
                  "--address and --num-cpus are not used", file=sys.stderr)
    elif a.address:
        ray.init(address=a.address, log_to_driver=False)
    else:
        ray.init(num_cpus=a.num_cpus, include_dashboard=False, log_to_driver=False)
    exp_dir.mkdir(parents=True, exist_ok=True)
    (exp_dir / "sweep.yaml").write_text(yaml.safe_dump({k: v for k, v in spec.items()}, sort_keys=False))
    try:
        tuner = build_tuner(spec, exp_dir, a.resume)
    except SweepError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    try:
        results = tuner.fit()
    except KeyboardInterrupt:  # a second Ctrl-C while Tune was saving
        print("sweep: interrupted; continue with --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    rows = trial_rows(results, spec)
    ok = [r for r in results if r.error is None and r.metrics
          and not math.isnan(r.metrics.get(spec["metric"], math.nan))]
    best = None
    if ok:
        best = max(ok, key=lambda r: r.metrics[spec["metric"]] * (1 if spec["mode"] == "max" else -1))
    write_outputs(rows, spec, exp_dir, best)
    print((exp_dir / "table.md").read_text())
    if any(r["status"] == "unfinished" for r in rows):
        print("sweep: interrupted; continue with --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if results.num_errors or any(r["status"] == "interrupted" for r in rows):
        print("sweep: a trial failed or stayed interrupted (see the table's notes); "
              "--resume retries it from its run folder", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
