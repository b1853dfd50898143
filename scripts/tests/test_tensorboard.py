"""The run's event files, read with the real TensorBoard event reader, hold the
SPEC §8 scalars with the steps and values of the CSV mirror."""
import csv

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def load(run_dir):
    acc = EventAccumulator(str(run_dir / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    return acc


def test_scalar_names(run_dir):
    tags = set(load(run_dir).Tags()["scalars"])
    expected = {
        "episode/return", "episode/length", "episode/outcome", "episode/success",
        "episode/rolling_success", "episode/epsilon", "learner/loss", "learner/mean_abs_td",
        "learner/mean_q", "learner/beta", "learner/epsilon", "perf/env_steps_per_s",
        "perf/grad_steps_per_s", "heldout/success_rate", "heldout/mean_steps",
    }
    assert expected <= tags, expected - tags


def test_episode_scalars_match_csv(run_dir):
    acc = load(run_dir)
    rows = list(csv.DictReader(open(run_dir / "episodes.csv")))
    assert len(rows) == 40
    ret = acc.Scalars("episode/return")
    assert [e.step for e in ret] == list(range(1, 41))
    for e, r in zip(ret, rows):
        assert abs(e.value - float(r["return"])) < 1e-3 * max(1.0, abs(float(r["return"])))
    length = acc.Scalars("episode/length")
    assert [int(e.value) for e in length] == [int(r["length"]) for r in rows]
    rolling = [e.value for e in acc.Scalars("episode/rolling_success")]
    assert all(0.0 <= v <= 1.0 for v in rolling)


def test_learner_scalars_match_csv(run_dir):
    acc = load(run_dir)
    rows = list(csv.DictReader(open(run_dir / "learner.csv")))
    loss = acc.Scalars("learner/loss")
    assert len(loss) == len(rows) > 0
    assert [e.step for e in loss] == [int(r["grad_step"]) for r in rows]
    for e, r in zip(loss, rows):
        assert abs(e.value - float(r["loss"])) <= 1e-4 * max(1.0, float(r["loss"]))
    beta = [e.value for e in acc.Scalars("learner/beta")]
    assert all(b1 >= b0 for b0, b1 in zip(beta, beta[1:])), "beta anneals upwards"
