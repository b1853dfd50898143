"""The run's event files, read with the real TensorBoard event reader, hold the
SPEC §8 scalars with the steps and values of the CSV mirror, name the run by its
folder, and carry the run's config as text and as HParams."""
import csv

import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.backend.event_processing.plugin_event_multiplexer import EventMultiplexer
from tensorboard.plugins.hparams import plugin_data_pb2
from tensorboard.util import tensor_util


def load(run_dir):
    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return acc


def test_runs_are_named_by_their_folder(run_dir):
    mux = EventMultiplexer().AddRunsFromDirectory(str(run_dir.parent))
    mux.Reload()
    assert list(mux.Runs()) == [run_dir.name], mux.Runs()


def test_config_is_logged_as_text_and_hparams(run_dir):
    acc = load(run_dir)
    assert "config" in acc.Tags()["tensors"]
    [event] = acc.Tensors("config")
    text = tensor_util.make_ndarray(event.tensor_proto).item().decode()
    assert text.startswith("```yaml")
    logged = yaml.safe_load(text.strip("`\n").removeprefix("yaml\n"))
    assert logged == yaml.safe_load((run_dir / "config.yaml").read_text())
    assert acc.SummaryMetadata("config").plugin_data.plugin_name == "text"
    meta = acc.SummaryMetadata("_hparams_/session_start_info")
    assert meta.plugin_data.plugin_name == "hparams"
    data = plugin_data_pb2.HParamsPluginData.FromString(meta.plugin_data.content)
    hp = data.session_start_info.hparams
    assert hp["training.episodes"].number_value == 40
    assert hp["replay.kind"].string_value == "prioritized"
    assert hp["agent.lr"].number_value == logged["agent"]["lr"]


def test_scalar_names(run_dir):
    tags = set(load(run_dir).Tags()["scalars"])
    expected = {
        "episode/return", "episode/length", "episode/outcome", "episode/success",
        "episode/rolling_success", "episode/epsilon", "learner/loss", "learner/mean_abs_td",
        "learner/mean_q", "learner/beta", "learner/lr", "learner/epsilon", "perf/env_steps_per_s",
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
