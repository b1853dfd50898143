"""The stability protocol's collapse count (scripts/stability.py) on hand-made runs."""
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import stability  # noqa: E402


def fake_run(folder, curve, reference=True):
    """A run folder with held-out success `curve` (every 100 episodes) and a final eval
    (without a reference, as routes with zones are evaluated, when `reference` is false)."""
    folder.mkdir()
    rows = ["episode,env_steps,success_rate,mean_steps"]
    rows += [f"{100 * (k + 1)},0,{s},90.0" for k, s in enumerate(curve)]
    (folder / "heldout.csv").write_text("\n".join(rows) + "\n")
    (folder / "summary.json").write_text(json.dumps({"wall_s": 1.0}))
    report = {"success_rate": 0.9, "reference": {"success_among_winnable": 0.95, "time_ratio": {"mean": 1.1}}
              if reference else None}
    (folder / "eval_final.json").write_text(json.dumps({"reports": [report]}))
    return folder


def test_a_collapse_counts_only_after_the_run_reaches_the_threshold(tmp_path):
    run = fake_run(tmp_path / "a", [0.80, 0.88, 0.93, 0.91, 0.85, 0.92])
    default = stability.seed_metrics(1, run, 0.95, 0.90)
    assert default["first_reach_episode"] is None and default["collapses"] == 0
    scaled = stability.seed_metrics(1, run, 0.91, 0.86)
    assert scaled["first_reach_episode"] == 300
    assert scaled["collapses"] == 1 and scaled["min_after_reach"] == 0.85


def test_thresholds_out_of_order_are_a_usage_error(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "stability.py"), "configs/zones.yaml",
                        "--out", str(tmp_path), "--reach", "0.8", "--collapse", "0.9"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and "must satisfy 0 < collapse < reach" in r.stderr


def test_a_task_without_a_reference_reports_plain_success(tmp_path):
    """Routes with zones have no reference: the seed's winnable share and time ratio are
    absent (a dash in the table), and the summary is over plain final success."""
    runs = [stability.seed_metrics(k, fake_run(tmp_path / f"s{k}", [0.96, 0.97], reference=False), 0.95, 0.90)
            for k in (1, 2)]
    assert runs[0]["final_success"] == 0.9 and runs[0]["final_success_among_winnable"] is None
    agg = {"seeds": 2, "seeds_without_collapse": 2, "final_measure": "final_success",
           "final_success": stability.rlstats.summary([r["final_success"] for r in runs])}
    md = stability.table(runs, agg, 0.95, 0.90)
    assert "| 90.00 % | – | – |" in md and "no reference" in md and "winnable episodes" not in md
