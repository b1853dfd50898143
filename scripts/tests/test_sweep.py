"""scripts/sweep.py on one Ray session with 2 CPUs, shared by this module's sweeps (the
`ray_session` fixture: most sweeps run `sweep.main` in this process, the ones signalled
from here run as their own process joined to the session with --address): a tiny grid,
ASHA stopping a bad arm, a failing trial among good ones, an interrupted and resumed
sweep, trainers interrupted from outside the sweep (and a lost worker) resuming their
run folders, and bad sweep files refused before anything starts (the command line, no
Ray). The two-node cluster test starts a cluster of its own."""
import contextlib
import csv
import io
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
from typing import NamedTuple

import pytest
import yaml

from conftest import BIN, ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import sweep as driver  # noqa: E402

SWEEP = ROOT / "scripts" / "sweep.py"
TINY = {
    "training.episodes": 60, "training.heldout_every": 20, "training.heldout_episodes": 20,
    "training.checkpoint_every": 20, "agent.warmup_steps": 300, "env.max_steps": 200,
    "logging.progress_every": 10,
}


def write_sweep(tmp_path, name, **spec):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "set": dict(TINY), **spec}))
    return path


@pytest.fixture(scope="module")
def ray_session():
    """One Ray session (2 CPUs) in this process for the module's sweeps: `sweep` runs
    `sweep.main` on it, `start_sweep` joins it with --address. Yields its address."""
    ray = pytest.importorskip("ray")
    assert not ray.is_initialized(), "another test left Ray running"
    ctx = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ctx.address_info["gcs_address"]
    finally:
        ray.shutdown()


class Run(NamedTuple):
    returncode: int
    stdout: str
    stderr: str


def sweep(path, root, *args, check=None):
    """scripts/sweep.py's `main` in this process, on the Ray session of `ray_session`
    (which the calling test must use)."""
    import ray

    assert ray.is_initialized(), "use the ray_session fixture"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = driver.main([str(path), "--root", str(root), *map(str, args)])
    assert ray.is_initialized(), "the sweep left the session running for the next one"
    r = Run(rc, out.getvalue(), err.getvalue())
    if check is not None:
        assert r.returncode == check, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def sweep_cli(path, root, *args, check=None):
    """scripts/sweep.py as a command, with its own embedded Ray (for the exit codes of
    bad sweep files, which stop before Ray starts)."""
    r = subprocess.run([sys.executable, str(SWEEP), str(path), "--root", str(root), "--num-cpus", "2", *args],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    if check is not None:
        assert r.returncode == check, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def table(root, name):
    with open(root / name / "table.csv") as f:
        return list(csv.DictReader(f))


def start_sweep(address, path, root, *args):
    """scripts/sweep.py as its own process (to be signalled) on the shared Ray session."""
    return subprocess.Popen([sys.executable, str(SWEEP), str(path), "--root", str(root), "--address", address, *args],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def trainer_pids(under):
    """The running `uavroute train` processes whose run folder lies under `under`."""
    pids = []
    for d in pathlib.Path("/proc").iterdir():
        try:
            argv = (d / "cmdline").read_bytes().split(b"\0") if d.name.isdigit() else []
        except OSError:
            continue
        if argv[:2] == [bytes(BIN), b"train"] and any(str(under).encode() in a for a in argv):
            pids.append(int(d.name))
    return pids


def mid_run_trainer(exp, sweep_proc, episodes=30, timeout=300):
    """The pid of the trainer of the single trial under `exp` once it has written a
    checkpoint and `episodes` episodes, well before its last one."""
    deadline = time.time() + timeout
    while time.time() < deadline and sweep_proc.poll() is None:
        csvs = list(exp.glob("*/run/episodes.csv"))
        if csvs and list(exp.glob("*/run/checkpoint.pt")) and len(csvs[0].read_text().splitlines()) > episodes:
            pids = trainer_pids(exp)
            if len(pids) == 1:
                return pids[0]
        time.sleep(0.2)
    sweep_proc.kill()
    pytest.fail("no trainer in the middle of its run: " + sweep_proc.communicate()[0][-3000:])


def starts(trial_dir):
    """The trainer commands the driver ran for a trial, one line per start."""
    lines = (trial_dir / "trainer.stderr").read_text().splitlines()
    return [line for line in lines if line.startswith(driver.START)]


def assert_resumed_to_the_end(trial_dir, episodes, attempts=2):
    run = trial_dir / "run"
    cmds = starts(trial_dir)
    assert len(cmds) == attempts, cmds
    assert "--force" in cmds[0] and all(f"--resume {run}" in c for c in cmds[1:]), cmds
    summary = json.loads((run / "summary.json").read_text())
    assert summary["episodes"] == episodes and not summary["interrupted"], summary
    logged = [line.split(",")[0] for line in (run / "episodes.csv").read_text().splitlines()[1:]]
    assert logged == [str(i) for i in range(1, episodes + 1)], "each episode once across the interruption"


def test_tiny_grid_runs_every_trial_as_a_batch_of_real_runs(ray_session, tmp_path):
    """A trial per configuration, its two seeds trained as one batch (`train --seeds`):
    each seed's folder a real run, the trial's held-out success the IQM of its seeds'."""
    path = write_sweep(tmp_path, "grid", seeds=[1, 2], space={"replay.alpha": {"grid": [0.4, 0.8]}})
    sweep(path, tmp_path, check=0)
    rows = table(tmp_path, "grid")
    assert sorted((float(r["replay.alpha"]), r["seeds"]) for r in rows) == [(0.4, "1,2"), (0.8, "1,2")]
    for r in rows:
        assert r["status"] == "finished", r
        batch = pathlib.Path(r["run"])
        assert json.loads((batch / "seeds.json").read_text())["seeds"] == [1, 2]
        finals = []
        for seed in (1, 2):
            run = batch / f"seed{seed}"
            cfg = yaml.safe_load((run / "config.yaml").read_text())
            assert cfg["replay"]["alpha"] == float(r["replay.alpha"]) and cfg["seed"] == seed
            assert cfg["training"]["episodes"] == 60
            assert (run / "checkpoint.pt").stat().st_size > 0 and (run / "best.pt").is_file()
            assert list(run.glob("events.out.tfevents.*")), "TensorBoard events"
            assert json.loads((run / "summary.json").read_text())["episodes"] == 60
            finals.append(float((run / "heldout.csv").read_text().splitlines()[-1].split(",")[2]))
        assert float(r["heldout_success"]) == pytest.approx(sum(finals) / 2), "the IQM of two is their mean"
    md = (tmp_path / "grid" / "table.md").read_text()
    assert "IQM" in md and "replay.alpha=0.4 | 2 |" in md and "replay.alpha=0.8 | 2 |" in md
    best = tmp_path / "grid" / "best_config.yaml"
    import uavroute

    uavroute.make_env(best)  # the trainer's validation accepts it
    manifest = (tmp_path / "grid" / "manifest.tsv").read_text().splitlines()
    assert len(manifest) == 4 and all(line.startswith("grid\treplay.alpha=") for line in manifest)
    assert sorted(line.split("\t")[2] for line in manifest) == ["1", "1", "2", "2"]
    assert all(pathlib.Path(line.split("\t")[3]).name.startswith("seed") for line in manifest)


def test_a_batch_trial_evaluates_each_seed_and_reports_their_iqm(ray_session, tmp_path):
    path = write_sweep(tmp_path, "batch_eval", seeds=[1, 2], variants={"plain": {}},
                       metric="eval_success", evaluate={"policy": "checkpoint.pt", "episodes": 20, "reference": False})
    sweep(path, tmp_path, check=0)
    [row] = table(tmp_path, "batch_eval")
    runs = [pathlib.Path(line.split("\t")[3])
            for line in (tmp_path / "batch_eval" / "manifest.tsv").read_text().splitlines()]
    assert [r.name for r in runs] == ["seed1", "seed2"]
    success = [json.loads((r / "eval.json").read_text())["reports"][0]["success_rate"] for r in runs]
    assert float(row["eval_success"]) == pytest.approx(sum(success) / 2)
    assert "| variant=plain | 2 |" in (tmp_path / "batch_eval" / "table.md").read_text()


def test_asha_stops_the_clearly_worse_arm(ray_session, tmp_path):
    path = write_sweep(
        tmp_path, "asha", seeds=[1, 2], space={"agent.lr": {"grid": [1e-3, 1e-12]}},
        scheduler={"asha": {"grace_period": 20, "max_t": 60, "reduction_factor": 2}},
        max_concurrent=1,
    )
    sweep(path, tmp_path, check=0)
    rows = table(tmp_path, "asha")
    bad = [r for r in rows if float(r["agent.lr"]) == 1e-12]
    assert len(bad) == 1 and all(r["status"] == "stopped early" for r in bad), rows
    assert any(r["status"] == "finished" for r in rows if float(r["agent.lr"]) == 1e-3), rows
    stopped = [r for r in rows if r["status"] == "stopped early"]
    for r in stopped:  # a consistent, resumable run folder
        assert "stopped by the scheduler" in r["note"], r
        batch = pathlib.Path(r["run"])
        summary = json.loads((batch / "summary.json").read_text())
        assert summary["interrupted"] and driver.run_episodes(summary) < 60
        for seed in (1, 2):
            run = batch / f"seed{seed}"
            assert (run / "checkpoint.pt").is_file() and not list(run.glob(".*.tmp"))


def test_a_failing_trial_is_reported_and_the_others_finish(ray_session, tmp_path):
    # Each value alone is valid; together area 3000 m and D_min 1600 m are not.
    path = write_sweep(tmp_path, "fail", space={"env.area_size": {"grid": [50000.0, 3000.0]},
                                                "env.d_min": {"grid": [1000.0, 1600.0]}})
    sweep(path, tmp_path, check=1)
    rows = table(tmp_path, "fail")
    failed = [x for x in rows if x["status"] == "failed"]
    assert len(failed) == 1 and float(failed[0]["env.area_size"]) == 3000.0 and float(failed[0]["env.d_min"]) == 1600.0
    assert "env.d_min = 1600 must be less than half of env.area_size" in failed[0]["note"]
    assert "sweep.py: " not in failed[0]["note"], "the last attempt's stderr only"
    assert sum(x["status"] == "finished" for x in rows) == 3, rows


def test_an_interrupted_sweep_resumes_and_runs_every_trial_once(ray_session, tmp_path):
    path = write_sweep(tmp_path, "intr", seeds=[1],
                       variants={"short": {"training.episodes": 20}, "long": {"training.episodes": 700}},
                       max_concurrent=2)
    p = start_sweep(ray_session, path, tmp_path)
    exp = tmp_path / "intr"
    deadline = time.time() + 300
    while not list(exp.glob("*/run/summary.json")) and time.time() < deadline:
        time.sleep(0.5)
    short = list(exp.glob("*/run/summary.json"))
    assert short, "the short trial finished"
    time.sleep(2)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 130, out[-2000:]  # the documented exit code of an interrupted sweep
    assert "continue with --resume" in out
    rows = table(tmp_path, "intr")
    assert sorted(r["status"] for r in rows) == ["finished", "unfinished"], rows
    long_run = [d for d in exp.glob("*/run") if d / "summary.json" not in short]
    assert len(long_run) == 1
    mid = json.loads((long_run[0] / "summary.json").read_text())
    assert mid["interrupted"] and mid["episodes"] < 700, "stopped in the middle, checkpoint written"
    short_mtime = short[0].stat().st_mtime
    sweep(path, tmp_path, "--resume", check=0)
    rows = table(tmp_path, "intr")
    assert sorted(r["variant"] for r in rows) == ["long", "short"]
    assert all(r["status"] == "finished" for r in rows), rows
    assert short[0].stat().st_mtime == short_mtime, "the finished trial was not run again"
    episodes = [line.split(",")[0] for line in (long_run[0] / "episodes.csv").read_text().splitlines()[1:]]
    assert episodes == [str(i) for i in range(1, 701)], "each episode once across the interruption"


LONG = 400  # episodes: long enough to be signalled in the middle


@pytest.mark.parametrize("victim", ["trainer", "worker"])
def test_an_interrupted_trainer_is_retried_from_its_run_folder(ray_session, tmp_path, victim):
    """SIGTERM to the trainer from outside the sweep, or SIGKILL to its Ray worker (the
    trainer then gets SIGTERM from the kernel): Tune retries the trial, which resumes
    the run folder (train --resume) and finishes with every episode trained once."""
    path = write_sweep(tmp_path, victim, seeds=[1], set={**TINY, "training.episodes": LONG})
    p = start_sweep(ray_session, path, tmp_path)
    exp = tmp_path / victim
    pid = mid_run_trainer(exp, p)
    if victim == "trainer":
        os.kill(pid, signal.SIGTERM)
    else:
        worker = int(pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        assert b"ray::" in pathlib.Path(f"/proc/{worker}/cmdline").read_bytes(), "the trainer's parent is its worker"
        os.kill(worker, signal.SIGKILL)
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 0, out[-3000:]
    [row] = table(tmp_path, victim)
    assert row["status"] == "finished" and int(row["episode"]) == LONG, row
    trial = pathlib.Path(row["run"]).parent
    first = (trial / "trainer.stderr").read_text().split(driver.START)[1]
    assert "train interrupted; checkpoint written" in first, "SIGTERM (from the kernel for a lost worker)"
    assert_resumed_to_the_end(trial, LONG)


def test_an_interrupted_trial_without_retries_is_continued_by_resume(ray_session, tmp_path):
    """With max_failures: 0 a trainer interrupted from outside ends the sweep as
    `interrupted` (not `stopped early`: the scheduler did not stop it), exit 1, and
    --resume continues it from its run folder to the last episode."""
    path = write_sweep(tmp_path, "noretry", seeds=[1], max_failures=0, set={**TINY, "training.episodes": LONG})
    p = start_sweep(ray_session, path, tmp_path)
    os.kill(mid_run_trainer(tmp_path / "noretry", p), signal.SIGTERM)
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 1, out[-3000:]
    [row] = table(tmp_path, "noretry")
    assert row["status"] == "interrupted" and "--resume" in row["note"], row
    assert "scheduler" not in row["note"], row
    trial = pathlib.Path(row["run"]).parent
    mid = json.loads((trial / "run" / "summary.json").read_text())
    assert mid["interrupted"] and mid["episodes"] < LONG
    sweep(path, tmp_path, "--resume", check=0)
    [row] = table(tmp_path, "noretry")
    assert row["status"] == "finished" and int(row["episode"]) == LONG, row
    assert_resumed_to_the_end(trial, LONG)


CHILD = """
import ctypes, os, pathlib, signal, sys, time
out = pathlib.Path(sys.argv[1])
signal.signal(signal.SIGTERM, lambda *_: (out.joinpath("sigterm").write_text("1"), sys.exit(0)))
sig = ctypes.c_int()
ctypes.CDLL(None).prctl(2, ctypes.byref(sig))  # PR_GET_PDEATHSIG
blocked = int(next(l for l in open("/proc/self/status") if l.startswith("SigBlk:")).split()[1], 16)
out.joinpath("ready").write_text(f"{sig.value} {os.getsid(0)} {blocked >> (signal.SIGINT - 1) & 1}")
time.sleep(60)
"""

PARENT = """
import signal, subprocess, sys, threading, time
sys.path.insert(0, sys.argv[1])
import sweep
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})  # as in Ray's processes


def busy():
    while True:
        time.sleep(0.001)


for _ in range(4):  # a multithreaded parent, like a Ray worker
    threading.Thread(target=busy, daemon=True).start()
p = sweep.spawn_trainer([sys.executable, "-c", sys.argv[2], sys.argv[3]], stdout=subprocess.DEVNULL, stderr=None)
print(p.pid, flush=True)
time.sleep(60)
"""


def test_the_trainer_is_started_without_preexec_fn_and_dies_with_its_worker(tmp_path, monkeypatch):
    """spawn_trainer runs no Python between fork and exec in the (multithreaded) worker,
    yet its child has PR_SET_PDEATHSIG = SIGTERM, its own session and SIGINT unblocked,
    and gets SIGTERM when the parent is killed."""
    seen = {}
    monkeypatch.setattr(driver.subprocess, "Popen", lambda cmd, **kw: seen.update(kw))
    driver.spawn_trainer(["true"], stdout=None, stderr=None)
    assert seen.get("preexec_fn") is None and seen["start_new_session"], seen
    monkeypatch.undo()

    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(ROOT / "scripts"), CHILD, str(tmp_path)],
                              stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    deadline = time.time() + 30
    while not (tmp_path / "ready").exists() and time.time() < deadline:
        time.sleep(0.05)
    pdeathsig, sid, sigint_blocked = map(int, (tmp_path / "ready").read_text().split())
    assert pdeathsig == signal.SIGTERM
    assert sid == child and sid != os.getsid(parent.pid), "its own session"
    assert sigint_blocked == 0, "the trainer handles SIGINT as it should"
    parent.kill()
    parent.wait()
    while not (tmp_path / "sigterm").exists() and time.time() < deadline:
        time.sleep(0.05)
    assert (tmp_path / "sigterm").exists(), "SIGTERM when the parent died"


def test_the_exit_codes_agree_with_the_docs():
    """130 after an interruption (asserted on a real sweep above), documented in the
    driver's docstring (its --help) and in docs/sweeps.md alongside 0, 1 and 2."""
    assert driver.EXIT_INTERRUPTED == 130
    doc = " ".join(driver.__doc__.split())
    assert "Exit codes: 0" in doc and "1 a trial failed" in doc and "2 a bad sweep file" in doc
    assert "130 the sweep itself was interrupted" in doc, doc
    md = " ".join((ROOT / "docs" / "sweeps.md").read_text().split())
    assert "130 the sweep was interrupted" in md


@pytest.mark.parametrize("spec, message", [
    ({"space": {"replay.alpah": {"grid": [0.5]}}}, "replay.alpah"),
    ({"space": {"replay.alpha": {"grid": [0.5, 7.0]}}}, "replay.alpha"),
    ({"space": {}}, "search space is empty"),
    ({"space": {"replay.alpha": {"uniform": [0.9, 0.1]}}}, "low < high"),
    ({"seeds": [1], "metric": "accuracy"}, "metric 'accuracy' is not reported"),
    ({"seeds": [1], "metric": "eval_success"}, "need an 'evaluate' section"),
    ({"seeds": [1], "scheduler": {"hyperband": {}}}, "scheduler must be"),
    ({"seeds": [1], "colour": "blue"}, "unknown key"),
    ({"seeds": [1], "max_failures": -1}, "max_failures must be an integer"),
])
def test_bad_sweep_files_are_refused_before_any_trial(tmp_path, spec, message):
    path = write_sweep(tmp_path, "bad", **spec)
    r = sweep_cli(path, tmp_path, check=2)
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "bad").exists(), "nothing started"


def test_the_tiny_sweep_runs_on_a_two_node_cluster(tmp_path):
    """Ray's ray.cluster_utils.Cluster: a head and a second node, 1 CPU each, on this
    machine, with token authentication on; scripts/sweep.py --address places trials
    on both."""
    path = write_sweep(tmp_path, "cluster", seeds=[1, 2], space={"replay.alpha": {"grid": [0.4, 0.8]}})
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep_cluster.py"), str(path), "--root", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = table(tmp_path, "cluster")
    assert len(rows) == 2 and all(x["status"] == "finished" for x in rows), rows
    assert len({x["node"] for x in rows}) == 2, "trials ran on both nodes"
    assert "cluster: 2 nodes" in r.stdout
    # With token authentication on (Ray 2.61's default): the cluster refused a client
    # with no token and one with a wrong token before the sweep ran.
    assert "cluster: token authentication on" in r.stdout, r.stdout[-3000:] + r.stderr[-3000:]


def test_optuna_samples_within_the_ranges(ray_session, tmp_path):
    path = write_sweep(tmp_path, "optuna", num_samples=2, search="optuna",
                       space={"agent.lr": {"loguniform": [1e-4, 1e-2]}, "replay.alpha": {"uniform": [0.2, 0.9]}})
    sweep(path, tmp_path, check=0)
    rows = table(tmp_path, "optuna")
    assert len(rows) == 2 and all(r["status"] == "finished" for r in rows)
    assert all(1e-4 <= float(r["agent.lr"]) <= 1e-2 and 0.2 <= float(r["replay.alpha"]) <= 0.9 for r in rows)


@pytest.mark.parametrize("path", sorted((ROOT / "configs" / "sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_the_shipped_sweep_files_pass_the_checks(path):
    spec = driver.load_sweep(path, [], None)
    assert spec["space"] or spec["variants"]
