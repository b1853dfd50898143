"""The baselines, the evaluation report and the minimum-time references of the Python
module (`uavroute.evaluate`, `uavroute.reference_times`, `uavroute.BaselinePolicy`)
against `uavroute eval` on the same 1000 episodes: the same numbers, exactly."""
import json

import numpy as np
import pytest

import uavroute
from conftest import ROOT, uavroute as run_cli

N = 400  # episodes per report: enough for every outcome and the references to occur
# config (None: the built-in defaults), the baselines `eval --baselines` adds.
CONFIGS = {
    "default": (None, ["pursuit", "random"]),
    "wind": ("configs/wind.yaml", ["wind_pursuit", "pursuit", "random"]),
    "approach": ("configs/approach.yaml", ["dubins", "pursuit", "random"]),
    "route": ("configs/route.yaml", ["dubins_route_search", "dubins_route_disk", "dubins_route",
                                     "waypoint_pursuit", "random"]),
    "zones": ("configs/zones.yaml", ["zone_gap_pursuit", "tangent_graph", "zone_pursuit", "pursuit", "random"]),
}
# The roll model fitted to the JSBSim F-16, for every episode.
ONE_AIRCRAFT = {"scenario__roll__tau_s": [0.12, 0.12], "scenario__roll__max_rate_deg_s": [97.0, 97.0],
                "scenario__roll__delay_s": [0.27, 0.27]}
# Timing and the pairing with the evaluated policy are the binary's alone.
NOT_COMPARED = {"latency", "paired"}


def cli_eval(tmp_path, config, *args):
    out = tmp_path / "eval.json"
    cfg = ["--config", ROOT / config] if config else []
    run_cli("eval", *cfg, "--episodes", N, "--out", out, *args)
    return json.loads(out.read_text())


@pytest.fixture(scope="module", params=sorted(CONFIGS))
def case(request, tmp_path_factory):
    """(config path or None, expected baselines, eval.json of `eval --policy <the first
    baseline> --baselines`, reference cache folder for the Python side)."""
    name = request.param
    config, expected = CONFIGS[name]
    tmp = tmp_path_factory.mktemp(f"eval-{name}")
    # The cheapest baseline (random, last) as the policy: its report comes first.
    doc = cli_eval(tmp, config, "--policy", expected[-1], "--baselines")
    return (None if config is None else ROOT / config), expected, doc, tmp / "reference-cache"


def test_every_report_equals_uavroute_eval(case):
    config, expected, doc, cache = case
    assert uavroute.baselines(config) == expected
    assert [r["policy"] for r in doc["reports"]] == [expected[-1], *expected]
    for want in doc["reports"]:
        got = uavroute.evaluate(want["policy"], config, episodes=N, cache_dir=cache)
        keys = set(want) - NOT_COMPARED
        assert keys <= set(got), sorted(keys - set(got))
        # Every report field, exactly: successes, failures by cause, steps to success,
        # mean return, the Wilson interval, the reference's winnable count and ratios.
        for k in sorted(keys):
            assert got[k] == want[k], (want["policy"], k, got[k], want[k])
        assert got["latency"] is None
        assert (got["seed"], got["config_hash"]) == (doc["seed"], doc["config_hash"])
        # The episodes behind the report.
        outcomes, steps, rets, ref = got["outcomes"], got["steps"], got["returns"], got["reference_times"]
        assert outcomes.shape == steps.shape == rets.shape == ref.shape == (N,)
        wins = outcomes == "success"
        assert int(wins.sum()) == want["successes"]
        for cause, count in want["failures"].items():
            assert int((outcomes == cause).sum()) == count, cause
        if wins.any():
            assert steps[wins].mean() == pytest.approx(want["steps_to_success"]["mean"], rel=1e-12)
        assert rets.mean() == pytest.approx(want["mean_return"], rel=1e-12)
        winnable = ~np.isnan(ref)
        assert int(winnable.sum()) == want["reference"]["winnable"]
        won = wins & winnable
        dt = uavroute.make_env(config)._core.task["dt_s"]
        ratio = steps[won] * dt / ref[won]
        if not won.any():  # random completes no route
            assert want["reference"]["time_ratio"] is None
            continue
        assert ratio.mean() == pytest.approx(want["reference"]["time_ratio"]["mean"], rel=1e-12)
        faster = int((ratio < 1 - 1e-9).sum())
        assert faster == want["reference"]["faster_than_reference"]
        # Only a route's reference (a feasible path, not a bound) may be beaten.
        assert faster == 0 or want["reference"]["feasible_only"]
        assert got["starts"].shape == (N, len(got["start_fields"]))


def test_reference_times_are_the_evaluation_references(case):
    config, expected, doc, cache = case
    got = uavroute.evaluate(expected[-1], config, episodes=N, cache_dir=cache)
    # Computed afresh (no cache) on a prefix: episode j's start depends on j alone.
    fresh = uavroute.reference_times(config, episodes=200)
    assert fresh.dtype == np.float64 and fresh.shape == (200,)
    np.testing.assert_array_equal(fresh, got["reference_times"][:200])
    # The same episodes given as start rows.
    env = uavroute.make_env(config)
    rows = uavroute.reference_times(config, starts=env.episode_starts(200))
    np.testing.assert_array_equal(rows, fresh)
    assert np.isnan(got["reference_times"]).sum() == N - doc["reports"][0]["reference"]["winnable"]


@pytest.mark.parametrize(
    "name, config",
    [("pursuit", None), ("random", None), ("wind_pursuit", "configs/wind.yaml"), ("dubins", "configs/approach.yaml"),
     ("dubins_route_disk", "configs/route.yaml"), ("tangent_graph", "configs/zones.yaml"),
     ("zone_gap_pursuit", "configs/route_zones.yaml"), ("zone_gap_route", "configs/route_zones.yaml"),
     ("zone_route_search", "configs/route_zones.yaml"),
     ("shielded_pursuit", "configs/f16.yaml")],
)
def test_the_policy_step_by_step_flies_the_evaluated_episodes(name, config):
    """A BaselinePolicy on a vector env's raw observations, one env per evaluation
    episode (eval.num_envs = 1000 envs, as the rollout runs them), gives the episodes
    of `uavroute.evaluate`: the same outcomes and decisions, episode by episode. (With
    roll dynamics the evaluation draws each episode's aircraft and a start made by hand
    flies the centre of the ranges, so the ranges are made one point.)"""
    config = None if config is None else ROOT / config
    over = ONE_AIRCRAFT if name == "shielded_pursuit" else {}
    want = uavroute.evaluate(name, config, episodes=N, reference=False, **over)
    assert want["reference_times"] is None and want["reference"] is None
    venv = uavroute.make_vec_env(N, config, **over)
    policy = uavroute.BaselinePolicy(name, venv)
    assert policy.name == name
    _, info = venv.reset(options={"starts": venv.episode_starts(N)})
    live = np.ones(N, bool)
    outcome = np.full(N, None, dtype=object)
    steps = np.zeros(N, np.int64)
    ret = np.zeros(N)
    while live.any():
        actions = policy.act(info["raw_obs"], venv.episode_steps())
        assert actions.dtype == np.int64 and actions.shape == (N,)
        _, reward, term, trunc, info = venv.step(actions)
        ret[live] += reward[live]
        steps[live] += 1
        done = live & (term | trunc)
        if done.any():
            outcome[done] = info["outcome"][done]
        live &= ~done
    np.testing.assert_array_equal(outcome, want["outcomes"])
    np.testing.assert_array_equal(steps, want["steps"])
    # The env's rewards are float32, the report's returns sums of float64.
    np.testing.assert_allclose(ret, want["returns"], atol=1e-3)


def test_random_follows_the_evaluation_seed_in_effect(tmp_path):
    # `eval --seed S --baselines` seeds its random baseline with S; so does evaluate.
    doc = cli_eval(tmp_path, None, "--policy", "pursuit", "--seed", 7, "--baselines", "--no-reference")
    want = next(r for r in doc["reports"] if r["policy"] == "random")
    got = uavroute.evaluate("random", episodes=N, seed=7, reference=False)
    assert (got["successes"], got["failures"], got["mean_return"]) == (
        want["successes"], want["failures"], want["mean_return"])
    assert got["seed"] == 7 == doc["seed"]


def test_one_env_gets_an_int_and_the_same_maneuvers():
    env = uavroute.make_env()
    policy = uavroute.BaselinePolicy("pursuit", env)
    venv = uavroute.make_vec_env(4)
    starts = venv.episode_starts(4)
    _, vinfo = venv.reset(options={"starts": starts})
    want = policy.act(vinfo["raw_obs"])
    for i in range(4):
        _, info = env.reset(options={"start": starts[i]})
        a = policy.act(info["raw_obs"], env.episode_steps())
        assert isinstance(a, int) and a == want[i]
        assert policy(info["raw_obs"]) == a


def test_dubins_replans_for_a_new_episode():
    """Without steps the policy counts its calls; begin_episode starts a new count and
    drops the plan, so the second episode is flown as a fresh first one."""
    cfg = ROOT / "configs" / "approach.yaml"
    env = uavroute.make_env(cfg)
    starts = env.episode_starts(2)

    def fly(policy, start, use_steps):
        _, info = env.reset(options={"start": start})
        if not use_steps:
            policy.begin_episode(0)
        actions = []
        while True:
            a = policy.act(info["raw_obs"], env.episode_steps() if use_steps else None)
            actions.append(a)
            _, _, term, trunc, info = env.step(a)
            if term or trunc:
                return actions

    fresh = fly(uavroute.BaselinePolicy("dubins", cfg), starts[1], True)
    for use_steps in (True, False):
        p = uavroute.BaselinePolicy("dubins", cfg)
        fly(p, starts[0], use_steps)
        assert fly(p, starts[1], use_steps) == fresh


def test_bad_names_and_inputs_say_what_to_give():
    with pytest.raises(ValueError, match="dubins, wind_pursuit, dubins_route_disk"):
        uavroute.BaselinePolicy("nope")
    with pytest.raises(ValueError, match="approach"):
        uavroute.BaselinePolicy("dubins")
    with pytest.raises(ValueError, match="wind"):
        uavroute.evaluate("wind_pursuit", episodes=10)
    with pytest.raises(ValueError, match="reward.no_such_key"):
        uavroute.evaluate("pursuit", episodes=10, reward__no_such_key=1)
    with pytest.raises(FileNotFoundError):
        uavroute.reference_times("nope.yaml", episodes=10)
    with pytest.raises(ValueError, match="not both"):
        uavroute.reference_times(starts=np.zeros((2, 3)), cache_dir="x")
    with pytest.raises(ValueError, match="eval.episodes = 0"):
        uavroute.evaluate("pursuit", episodes=0)
    p = uavroute.BaselinePolicy("pursuit")
    with pytest.raises(ValueError, match="d_t_m, psi_t_rad, psi_rad"):
        p.act(np.zeros((2, 5), np.float32))
    with pytest.raises(ValueError, match="one per env"):
        p.act(np.zeros((2, 3), np.float32), np.zeros(3, np.uint32))
    with pytest.raises(TypeError, match="steps"):
        p.act(np.zeros((2, 3), np.float32), np.array([-1, 0]))
    # The registry's order: of those that apply, the strongest first.
    assert uavroute.BASELINES == ("shielded_pursuit", "dubins_route_search", "zone_route_search", "zone_gap_route", "zone_gap_pursuit",
                                  "tangent_graph", "zone_pursuit", "dubins",
                                  "wind_pursuit", "dubins_route_disk", "dubins_route", "pursuit", "waypoint_pursuit",
                                  "random")
    assert uavroute.baselines(scenario__approach__enabled=True, scenario__wind__enabled=True) == [
        "dubins", "wind_pursuit", "pursuit", "random"]
    assert uavroute.baselines(scenario__route__enabled=True, scenario__zones__enabled=True) == [
        "zone_gap_route", "zone_gap_pursuit", "tangent_graph", "zone_pursuit", "dubins_route_disk", "dubins_route",
        "waypoint_pursuit", "random"]
    # 5 km South of the target heading North: straight to the 1 km disk at 200 m/s.
    assert uavroute.reference_times(starts=[[-5000.0, 0.0, 0.0]])[0] == pytest.approx(20.0, abs=1e-9)
