"""scripts/paired.py: the exact McNemar test, the pooling over seeds, and a real run."""
import json
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import paired  # noqa: E402


def test_mcnemar_matches_the_binomial_test():
    # scipy.stats.binomtest(k, n, 0.5).pvalue for (2, 10), (0, 5), (8, 20).
    assert abs(paired.mcnemar_exact(2, 8) - 0.109375) < 1e-12
    assert abs(paired.mcnemar_exact(0, 5) - 0.0625) < 1e-12
    assert abs(paired.mcnemar_exact(8, 12) - 0.5034446716308594) < 1e-12
    assert paired.mcnemar_exact(0, 0) == 1.0


def test_the_mcnemar_test_is_the_one_of_uavroute_evals_report():
    """No copy: paired.py pools with the test `uavroute eval` pairs policies with (Rust
    evaluate::report), the same p-values as the report's paired rows."""
    import uavroute

    assert paired.mcnemar_exact is uavroute.mcnemar_exact
    assert uavroute.mcnemar_exact(8, 2) == uavroute.mcnemar_exact(2, 8)
    assert abs(uavroute.mcnemar_exact(2, 8) - 0.109375) < 1e-12
    assert abs(uavroute.mcnemar_exact(43, 0) - 2.0 ** -42) < 1e-24
    ev = uavroute.evaluate("pursuit", episodes=60, env__area_size=10000.0)
    rnd = uavroute.evaluate("random", episodes=60, env__area_size=10000.0)
    won = [o == "success" for o in ev["outcomes"]], [o == "success" for o in rnd["outcomes"]]
    b = sum(x and not y for x, y in zip(*won))
    c = sum(y and not x for x, y in zip(*won))
    assert b > c
    core = uavroute._native.TaskCore(None, None, ["env.area_size=10000"])
    runs = [(r["policy"], list(r["outcomes"]), r["steps"].tolist(), r["returns"].tolist()) for r in (ev, rnd)]
    (_, rep), _ = core.evaluation_report(runs)
    assert (rep["paired"]["only_a_wins"], rep["paired"]["only_b_wins"]) == (b, c)
    assert rep["paired"]["mcnemar_p"] == uavroute.mcnemar_exact(b, c)
    for bad in (-1, 1.5, None):
        with pytest.raises(TypeError):
            uavroute.mcnemar_exact(bad, 3)


def report(name, wins, only_a=None, only_b=None):
    r = {"policy": name, "successes": wins}
    if only_a is not None:
        r["paired"] = {"only_a_wins": only_a, "only_b_wins": only_b, "mean_steps_both": [10.0, 11.0]}
    return r


def test_a_verdict_needs_every_seed_and_the_pooled_test():
    # 3 more wins on each of three seeds: 9 vs 0 pooled, p = 0.0039 -> better.
    seeds = {s: [report("critic", 100), report("pursuit", 97, 3, 0)] for s in (1, 2, 3)}
    rows = paired.pool(seeds)
    assert rows["pursuit"]["only_policy"] == 9 and rows["pursuit"]["verdict"] == "policy better"
    # The same pooled counts but one seed the other way: no claim.
    seeds[3] = [report("critic", 97), report("pursuit", 98, 1, 2)]
    assert paired.pool(seeds)["pursuit"]["verdict"] == "no significant difference"


def test_a_real_run_on_three_seeds(tmp_path):
    out = tmp_path / "p"
    assert paired.main(["pursuit", "--episodes", "60", "--seeds", "1,2,3", "--out", str(out)]) == 0
    doc = json.loads((out / "paired.json").read_text())
    assert doc["seeds"] == [1, 2, 3]
    # pursuit against itself ties exactly; random loses to it on every seed.
    assert doc["rows"]["pursuit"]["only_policy"] == doc["rows"]["pursuit"]["only_baseline"] == 0
    assert doc["rows"]["random"]["verdict"] == "policy better"


def test_an_out_that_is_a_file_is_a_usage_error_naming_it(tmp_path, capsys):
    f = tmp_path / "paired.md"
    f.write_text("kept")
    with pytest.raises(SystemExit) as e:
        paired.main(["pursuit", "--episodes", "5", "--out", str(f)])
    assert e.value.code == 2
    assert "not a file" in capsys.readouterr().err and f.read_text() == "kept"
