"""IQM and the stratified bootstrap of scripts/rlstats.py against hand computations."""
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import rlstats  # noqa: E402


def test_iqm_by_hand():
    # n = 8: cut int(0.25 * 8) = 2 from each end -> mean(3, 4, 5, 6) = 4.5.
    assert rlstats.iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)
    # n = 10: cut 2 -> mean(3..8) = 5.5; an outlier at either end does not move it.
    assert rlstats.iqm(list(range(1, 11))) == pytest.approx(5.5)
    assert rlstats.iqm([1, 2, 3, 4, 5, 6, 7, 8, 9, 1000]) == pytest.approx(5.5)
    # n = 3: cut 0 -> the plain mean (scipy.stats.trim_mean(x, 0.25) agrees).
    assert rlstats.iqm([1, 2, 9]) == pytest.approx(4.0)
    with pytest.raises(ValueError):
        rlstats.iqm([])


def test_bootstrap_ci_contains_the_iqm_and_collapses_for_identical_seeds():
    lo, hi = rlstats.stratified_bootstrap_ci([0.99] * 10)
    assert lo == hi == pytest.approx(0.99)
    scores = [0.95, 0.97, 0.98, 0.99, 0.99, 0.995, 0.996, 0.997, 0.998, 0.999]
    lo, hi = rlstats.stratified_bootstrap_ci(scores, reps=4000)
    assert lo <= rlstats.iqm(scores) <= hi
    assert min(scores) <= lo < hi <= max(scores)


def test_bootstrap_is_stratified_by_task():
    # Two tasks of very different scores: every resample keeps 3 runs of each, so
    # the mean of a resample can never fall outside [mean of lows, mean of highs].
    runs = {"a": [0.0, 0.0, 0.0], "b": [1.0, 1.0, 1.0]}
    lo, hi = rlstats.stratified_bootstrap_ci(runs, stat=lambda x: sum(x) / len(x), reps=500)
    assert lo == hi == pytest.approx(0.5)


def test_summary_fields():
    s = rlstats.summary([0.9, 1.0, 0.95, 0.97])
    assert s["n"] == 4 and s["min"] == 0.9 and s["max"] == 1.0
    assert s["ci95"][0] <= s["iqm"] <= s["ci95"][1]
