"""The experiment runner in quick mode: every stage (sweeps on Ray Tune, train, eval,
baselines, summary tables, figures) runs end to end on tiny budgets."""
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_quick_grid_builds_tables_and_figures(tmp_path):
    root = tmp_path / "exp"
    subprocess.run([str(ROOT / "scripts" / "experiments.sh"), "--quick", "--root", str(root), "per_vs_uer", "beta0"],
                   cwd=ROOT, check=True, capture_output=True, text=True)
    tables = (root / "results_tables.md").read_text()
    assert "PER vs UER" in tables and "β0 sweep" in tables
    for variant in ("| PER |", "| UER |", "| beta0=0.2 |", "| beta0=1.0 |", "pursuit (baseline)"):
        assert variant in tables, variant
    assert (root / "img" / "curves_per_vs_uer.png").stat().st_size > 10_000
    runs = [line.split("\t")[3] for line in (root / "manifest.tsv").read_text().splitlines()]
    assert len(runs) == 7 and all((pathlib.Path(d) / "eval.json").exists() for d in runs)
    # A second call resumes the finished sweeps: no trial runs again.
    mtimes = {d: (pathlib.Path(d) / "summary.json").stat().st_mtime for d in runs}
    subprocess.run([str(ROOT / "scripts" / "experiments.sh"), "--quick", "--root", str(root), "per_vs_uer"],
                   cwd=ROOT, check=True, capture_output=True, text=True)
    assert all((pathlib.Path(d) / "summary.json").stat().st_mtime == t for d, t in mtimes.items())
