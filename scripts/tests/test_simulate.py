"""`uavroute simulate` flies a checkpoint and an exported policy (not only the
baselines) and draws the episode into a PNG."""
import csv

from conftest import uavroute


def test_simulate_flies_a_checkpoint_and_an_exported_policy_and_plots(run_dir, exported, tmp_path):
    for name, policy in [("checkpoint", run_dir / "best.pt"), ("exported", exported)]:
        out = tmp_path / f"{name}.csv"
        png = tmp_path / f"{name}.png"
        r = uavroute("simulate", "--policy", policy, "--start=-8000,3000,90", "--out", out, "--plot", png)
        assert "after" in r.stdout, r.stdout
        rows = list(csv.DictReader(open(out)))
        assert rows[0]["action"] == "start" and len(rows) >= 2
        assert abs(float(rows[0]["north_m"]) + 8000) < 1e-6
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The same start flown by the checkpoint and its export is the same episode.
    a = list(csv.DictReader(open(tmp_path / "checkpoint.csv")))
    b = list(csv.DictReader(open(tmp_path / "exported.csv")))
    assert [r["action"] for r in a] == [r["action"] for r in b]


def test_simulate_refuses_an_unknown_policy(tmp_path):
    r = uavroute("simulate", "--policy", tmp_path / "nope.pt", check=False)
    assert r.returncode == 2 and "is neither shielded_pursuit" in r.stderr
