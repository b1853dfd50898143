"""Aggregates across seeds as in Agarwal et al. 2021 ("Deep RL at the edge of the
statistical precipice", the rliable library): the interquartile mean and a
stratified-bootstrap confidence interval.

IQM: the mean of the middle 50 % of the scores, cut as
scipy.stats.trim_mean cuts them (rliable computes IQM as
``trim_mean(scores, 0.25)`` over the flattened runs). With one task the stratified
bootstrap resamples the seeds with replacement; with several tasks (a dict of arrays)
it resamples seeds within each task, so every task keeps its number of runs.
"""
import math
import random


def iqm(scores):
    """Interquartile mean: ``scipy.stats.trim_mean(scores, 0.25)``.

    trim_mean cuts ``int(0.25 * n)`` values from each end and averages the rest.
    """
    xs = sorted(float(s) for s in scores)
    n = len(xs)
    if n == 0:
        raise ValueError("iqm of no scores")
    cut = int(0.25 * n)
    kept = xs[cut:n - cut]
    return sum(kept) / len(kept)


def stratified_bootstrap_ci(runs, stat=iqm, reps=2000, level=0.95, seed=0):
    """Percentile CI of ``stat`` over stratified bootstrap resamples.

    ``runs``: a list of per-seed scores (one task) or a dict task -> list.
    Returns ``(low, high)``.
    """
    strata = runs if isinstance(runs, dict) else {"task": runs}
    rng = random.Random(seed)
    values = []
    for _ in range(reps):
        sample = []
        for xs in strata.values():
            sample.extend(rng.choice(xs) for _ in xs)
        values.append(stat(sample))
    values.sort()
    lo = values[int(math.floor((1 - level) / 2 * (reps - 1)))]
    hi = values[int(math.ceil((1 + level) / 2 * (reps - 1)))]
    return lo, hi


def summary(scores, reps=2000, seed=0):
    """IQM, its 95 % CI, min and max of a list of per-seed scores."""
    lo, hi = stratified_bootstrap_ci(list(scores), reps=reps, seed=seed)
    return {"iqm": iqm(scores), "ci95": [lo, hi], "min": min(scores), "max": max(scores), "n": len(scores)}
