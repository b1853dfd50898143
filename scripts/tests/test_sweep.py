"""scripts/sweep.py on an embedded Ray with 2 CPUs: a tiny grid, ASHA stopping a bad
arm, a failing trial among good ones, an interrupted and resumed sweep, and bad sweep
files refused before anything starts."""
import csv
import json
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml

from conftest import ROOT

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


def sweep(path, root, *args, check=None):
    r = subprocess.run([sys.executable, str(SWEEP), str(path), "--root", str(root), "--num-cpus", "2", *args],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    if check is not None:
        assert r.returncode == check, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def table(root, name):
    with open(root / name / "table.csv") as f:
        return list(csv.DictReader(f))


def test_tiny_grid_runs_every_trial_as_a_real_run(tmp_path):
    path = write_sweep(tmp_path, "grid", seeds=[1, 2], space={"replay.alpha": {"grid": [0.4, 0.8]}})
    sweep(path, tmp_path, check=0)
    rows = table(tmp_path, "grid")
    assert sorted((float(r["replay.alpha"]), int(r["seed"])) for r in rows) == [(0.4, 1), (0.4, 2), (0.8, 1), (0.8, 2)]
    for r in rows:
        assert r["status"] == "finished", r
        run = pathlib.Path(r["run"])
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        assert cfg["replay"]["alpha"] == float(r["replay.alpha"]) and cfg["seed"] == int(r["seed"])
        assert cfg["training"]["episodes"] == 60
        assert (run / "checkpoint.pt").stat().st_size > 0 and (run / "best.pt").is_file()
        assert list(run.glob("events.out.tfevents.*")), "TensorBoard events"
        assert json.loads((run / "summary.json").read_text())["episodes"] == 60
        assert float(r["heldout_success"]) == float(r["heldout_success"]), "a number"
    md = (tmp_path / "grid" / "table.md").read_text()
    assert "IQM" in md and "replay.alpha=0.4" in md and "replay.alpha=0.8" in md
    best = tmp_path / "grid" / "best_config.yaml"
    import uavroute

    uavroute.make_env(best)  # the trainer's validation accepts it
    manifest = (tmp_path / "grid" / "manifest.tsv").read_text().splitlines()
    assert len(manifest) == 4 and all(line.startswith("grid\treplay.alpha=") for line in manifest)


def test_asha_stops_the_clearly_worse_arm(tmp_path):
    path = write_sweep(
        tmp_path, "asha", seeds=[1, 2], space={"agent.lr": {"grid": [1e-3, 1e-12]}},
        scheduler={"asha": {"grace_period": 20, "max_t": 60, "reduction_factor": 2}},
        max_concurrent=1,
    )
    sweep(path, tmp_path, check=0)
    rows = table(tmp_path, "asha")
    bad = [r for r in rows if float(r["agent.lr"]) == 1e-12]
    assert len(bad) == 2 and all(r["status"] == "stopped early" for r in bad), rows
    assert any(r["status"] == "finished" for r in rows if float(r["agent.lr"]) == 1e-3), rows
    stopped = [r for r in rows if r["status"] == "stopped early"]
    for r in stopped:  # a consistent, resumable run folder
        run = pathlib.Path(r["run"])
        summary = json.loads((run / "summary.json").read_text())
        assert summary["interrupted"] and summary["episodes"] < 60
        assert (run / "checkpoint.pt").is_file() and not list(run.glob(".*.tmp"))


def test_a_failing_trial_is_reported_and_the_others_finish(tmp_path):
    # Each value alone is valid; together area 3000 m and D_min 1600 m are not.
    path = write_sweep(tmp_path, "fail", space={"env.area_size": {"grid": [50000.0, 3000.0]},
                                                "env.d_min": {"grid": [1000.0, 1600.0]}})
    sweep(path, tmp_path, check=1)
    rows = table(tmp_path, "fail")
    failed = [x for x in rows if x["status"] == "failed"]
    assert len(failed) == 1 and float(failed[0]["env.area_size"]) == 3000.0 and float(failed[0]["env.d_min"]) == 1600.0
    assert "env.d_min = 1600 must be less than half of env.area_size" in failed[0]["note"]
    assert sum(x["status"] == "finished" for x in rows) == 3, rows


def test_an_interrupted_sweep_resumes_and_runs_every_trial_once(tmp_path):
    path = write_sweep(tmp_path, "intr", seeds=[1],
                       variants={"short": {"training.episodes": 20}, "long": {"training.episodes": 700}},
                       max_concurrent=2)
    p = subprocess.Popen([sys.executable, str(SWEEP), str(path), "--root", str(tmp_path), "--num-cpus", "2"],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    exp = tmp_path / "intr"
    deadline = time.time() + 300
    while not list(exp.glob("*/run/summary.json")) and time.time() < deadline:
        time.sleep(0.5)
    short = list(exp.glob("*/run/summary.json"))
    assert short, "the short trial finished"
    time.sleep(2)
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=300)
    assert p.returncode != 0, out[-2000:]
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


@pytest.mark.parametrize("spec, message", [
    ({"space": {"replay.alpah": {"grid": [0.5]}}}, "replay.alpah"),
    ({"space": {"replay.alpha": {"grid": [0.5, 7.0]}}}, "replay.alpha"),
    ({"space": {}}, "search space is empty"),
    ({"space": {"replay.alpha": {"uniform": [0.9, 0.1]}}}, "low < high"),
    ({"seeds": [1], "metric": "accuracy"}, "metric 'accuracy' is not reported"),
    ({"seeds": [1], "metric": "eval_success"}, "need an 'evaluate' section"),
    ({"seeds": [1], "scheduler": {"hyperband": {}}}, "scheduler must be"),
    ({"seeds": [1], "colour": "blue"}, "unknown key"),
])
def test_bad_sweep_files_are_refused_before_any_trial(tmp_path, spec, message):
    path = write_sweep(tmp_path, "bad", **spec)
    r = sweep(path, tmp_path, check=2)
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "bad").exists(), "nothing started"


def test_the_tiny_sweep_runs_on_a_two_node_cluster(tmp_path):
    """Ray's ray.cluster_utils.Cluster: a head and a second node, 1 CPU each, on this
    machine; scripts/sweep.py --address places trials on both."""
    path = write_sweep(tmp_path, "cluster", seeds=[1, 2], space={"replay.alpha": {"grid": [0.4, 0.8]}})
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep_cluster.py"), str(path), "--root", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = table(tmp_path, "cluster")
    assert len(rows) == 4 and all(x["status"] == "finished" for x in rows), rows
    assert len({x["node"] for x in rows}) == 2, "trials ran on both nodes"
    assert "cluster: 2 nodes" in r.stdout


def test_optuna_samples_within_the_ranges(tmp_path):
    path = write_sweep(tmp_path, "optuna", num_samples=2, search="optuna",
                       space={"agent.lr": {"loguniform": [1e-4, 1e-2]}, "replay.alpha": {"uniform": [0.2, 0.9]}})
    sweep(path, tmp_path, check=0)
    rows = table(tmp_path, "optuna")
    assert len(rows) == 2 and all(r["status"] == "finished" for r in rows)
    assert all(1e-4 <= float(r["agent.lr"]) <= 1e-2 and 0.2 <= float(r["replay.alpha"]) <= 0.9 for r in rows)


@pytest.mark.parametrize("path", sorted((ROOT / "configs" / "sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_the_shipped_sweep_files_pass_the_checks(path):
    sys.path.insert(0, str(ROOT / "scripts"))
    import sweep as driver

    spec = driver.load_sweep(path, [], None)
    assert spec["space"] or spec["variants"]
