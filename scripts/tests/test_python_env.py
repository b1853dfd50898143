"""The Python module `uavroute` (crates/uavroute-py): Gymnasium's checker, the vector
env against SyncVectorEnv, episodes against the Rust binary, an exported policy
against `uavroute eval`, the SB3 adapter, and bad input."""
import csv
import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import uavroute
from conftest import ROOT, uavroute as run_cli

# A small area so that random flight ends episodes often, by every cause.
SMALL = {"env__area_size": 10000.0, "env__max_steps": 30}


def test_import_needs_neither_torch_nor_libtorch():
    code = (
        "import sys, uavroute, uavroute.envs, uavroute._native as n;"
        "uavroute.make_vec_env(2).reset(seed=0);"
        "assert 'torch' not in sys.modules, 'torch imported';"
        "print(n.__file__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    so = out.stdout.strip()
    needed = subprocess.run(["readelf", "-d", so], capture_output=True, text=True, check=True).stdout
    assert "NEEDED" in needed
    assert "torch" not in needed and "c10" not in needed, needed


@pytest.mark.parametrize("encoding", ["paper", "relative", "area"])
def test_gymnasium_env_checker_passes(encoding):
    check_env(uavroute.make_env(observation__encoding=encoding), skip_render_check=True)
    check_env(gym.make(uavroute.ENV_ID, observation__encoding=encoding).unwrapped, skip_render_check=True)


def assert_same(a, b, where):
    """Equal observations, rewards, flags and (recursively) infos, masks included."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}.{k}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert a.shape == b.shape, where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, (
            f"{where}: {a.dtype}{a.shape} vs {getattr(b, 'dtype', type(b))}{getattr(b, 'shape', '')}"
        )
        assert np.array_equal(a, b), f"{where}: {a} vs {b}"
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_equals_sync_vector_env_over_single_envs(mode):
    n = 8
    vec = uavroute.make_vec_env(n, autoreset_mode=mode, **SMALL)
    sync = SyncVectorEnv([lambda: uavroute.make_env(**SMALL) for _ in range(n)], autoreset_mode=mode)
    assert vec.observation_space == sync.observation_space
    assert vec.action_space == sync.action_space
    assert_same(vec.reset(seed=11), sync.reset(seed=11), "reset")
    rng = np.random.default_rng(0)
    outcomes = set()
    for t in range(400):
        actions = rng.integers(0, 5, size=n)
        got, want = vec.step(actions), sync.step(actions)
        for k, (g, w) in enumerate(zip(got, want)):
            assert_same(g, w, f"step {t} item {k}")
        info = got[4].get("final_info", got[4])
        if "outcome" in info:
            outcomes.update(info["outcome"][info["_outcome"]])
    assert outcomes == {"success", "left_area", "timeout"}, outcomes
    # A second seeded reset starts over: the same episodes again.
    assert_same(vec.reset(seed=[3, None, 5, 6, 7, 8, 9, 10])[0][[0, 2]], sync.reset(seed=[3, None, 5, 6, 7, 8, 9, 10])[0][[0, 2]], "reseed")


def test_same_step_final_rows_carry_the_final_bank_and_roll_rate():
    """With roll dynamics a SAME_STEP env's final raw row (rebuilt from the episode's
    end record after the reset) is the row a NEXT_STEP env shows at the end: the final
    pose and the final bank and roll rate, not zeros."""
    over = {"scenario__roll__enabled": True, **SMALL}
    vec = uavroute.make_vec_env(1, autoreset_mode="same_step", **over)
    one = uavroute.make_env(**over)
    fields = one.raw_fields
    vec.reset(seed=4)
    one.reset(seed=4)
    rng = np.random.default_rng(1)
    ends, banked = 0, 0
    for _ in range(600):
        a = int(rng.integers(0, 5))
        _, _, term, trunc, info = one.step(a)
        _, _, vterm, vtrunc, vinfo = vec.step(np.array([a]))
        assert (vterm[0], vtrunc[0]) == (term, trunc)
        if term or trunc:
            final = vinfo["final_info"]["raw_obs"][0]
            np.testing.assert_array_equal(final, info["raw_obs"])
            banked += final[fields.index("bank_rad")] != 0 and final[fields.index("roll_rate_rad_s")] != 0
            ends += 1
            one.reset()
    assert ends >= 10 and banked >= ends // 2, (ends, banked)


def test_reset_mask_resets_only_the_masked_envs():
    vec = uavroute.make_vec_env(4, **SMALL)
    obs0, _ = vec.reset(seed=1)
    for _ in range(3):
        vec.step(np.zeros(4, np.int64))
    moved, _, _, _, _ = vec.step(np.zeros(4, np.int64))
    mask = np.array([True, False, True, False])
    obs, info = vec.reset(seed=1, options={"reset_mask": mask})
    assert np.array_equal(obs[mask], obs0[mask])
    assert np.array_equal(obs[~mask], moved[~mask])
    assert np.array_equal(info["_raw_obs"], mask)


def simulate(tmp_path, policy, start, **sets):
    """Runs `uavroute simulate`; returns (rows, outcome, steps, return)."""
    out = tmp_path / f"traj-{abs(hash((policy, start)))}.csv"
    args = ["simulate", "--policy", policy, "--start", ",".join(map(str, start)), "--out", out]
    for k, v in sets.items():
        args += ["--set", f"{k}={v}"]
    line = run_cli(*args).stdout.strip().splitlines()[0]
    # "pursuit: success after 93 steps, return 12.345; trajectory in ..."
    outcome = line.split(": ", 1)[1].split(" after ")[0]
    steps = int(line.split(" after ")[1].split(" steps")[0])
    ret = float(line.split("return ")[1].split(";")[0])
    with open(out) as f:
        rows = list(csv.DictReader(f))
    return rows, outcome, steps, ret


@pytest.mark.parametrize("start", [(12000.0, -8000.0, 30.0), (-20000.0, 3000.0, 250.0), (24000.0, 24000.0, 45.0)])
def test_episodes_equal_the_rust_binary_step_for_step(tmp_path, start):
    rows, outcome, steps, ret = simulate(tmp_path, "pursuit", start)
    env = uavroute.make_env()
    names = env.action_names
    env.reset(options={"start": (start[0], start[1], math.radians(start[2]))})
    total, ended = 0.0, None
    for k, row in enumerate(rows[1:], start=1):
        _, reward, terminated, truncated, info = env.step(names.index(row["action"]))
        total += reward
        north, east, _, _, _, psi = env.flight_state()
        if not (terminated or truncated):
            assert abs(north - float(row["north_m"])) < 1e-3 and abs(east - float(row["east_m"])) < 1e-3, k
        assert abs(reward - float(row["reward"])) < 1e-6, k
        if terminated or truncated:
            ended = (info["outcome"], k)
            break
    assert ended == (outcome, steps), (ended, outcome, steps)
    assert abs(total - ret) < 1e-3


SCENARIOS = {"scenario__approach__enabled": True, "scenario__wind__enabled": True}


@pytest.mark.parametrize("observed", [True, False])
def test_scenario_envs_pass_the_checker_and_stay_in_their_spaces(observed):
    kw = dict(SCENARIOS, scenario__wind__observed=observed, observation__encoding="area")
    env = uavroute.make_env(**kw)
    check_env(env, skip_render_check=True)
    assert env.raw_fields[-3:] == ["psi_f_rad", "wind_mps", "wind_dir_rad"]
    assert env.observation_space.shape == ((5 + 4 + 2 * observed),)
    vec = uavroute.make_vec_env(16, **kw, env__area_size=12000.0)
    obs, info = vec.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(300):
        obs, _, _, _, info = vec.step(rng.integers(0, 5, size=16))
        assert all(vec.single_observation_space.contains(o) for o in obs)
    starts = vec.episode_starts(50)
    assert starts.shape == (50, 6)
    assert vec.start_fields == ["north_m", "east_m", "heading_rad", "psi_f_rad", "wind_mps", "wind_dir_rad"]
    assert (starts[:, 4] >= 0).all() and (starts[:, 4] < 50).all()


@pytest.mark.parametrize("start", [(12000.0, -8000.0, 30.0), (-9000.0, 3000.0, 250.0)])
def test_scenario_episodes_equal_the_rust_binary_step_for_step(tmp_path, start):
    out = tmp_path / "traj.csv"
    args = ["simulate", "--policy", "pursuit", "--start", ",".join(map(str, start)), "--out", out,
            "--arrival-heading", "100", "--wind", "35,200",
            "--set", "scenario.approach.enabled=true", "--set", "scenario.wind.enabled=true"]
    line = run_cli(*args).stdout.strip().splitlines()[0]
    with open(out) as f:
        rows = list(csv.DictReader(f))
    env = uavroute.make_env(**SCENARIOS)
    names = env.action_names
    env.reset(options={"start": (start[0], start[1], math.radians(start[2]), math.radians(100), 35.0, math.radians(200))})
    for k, row in enumerate(rows[1:], start=1):
        _, reward, terminated, truncated, info = env.step(names.index(row["action"]))
        north, east, _, _, _, _ = env.flight_state()
        if not (terminated or truncated):
            assert abs(north - float(row["north_m"])) < 1e-3 and abs(east - float(row["east_m"])) < 1e-3, k
        assert abs(reward - float(row["reward"])) < 1e-6, k
        if terminated or truncated:
            assert f"{info['outcome']} after {k} steps" in line, (line, info, k)
            break
    else:
        pytest.fail("the Python episode did not end where the binary's did")


def test_a_start_row_of_the_wrong_width_names_the_columns():
    env = uavroute.make_env(**SCENARIOS)
    with pytest.raises(ValueError, match="psi_f_rad, wind_mps, wind_dir_rad"):
        env.reset(options={"start": (1000.0, 2000.0, 0.0)})
    vec = uavroute.make_vec_env(2, **SCENARIOS)
    with pytest.raises(ValueError, match="wind_mps"):
        vec.reset(options={"starts": np.array([[9e3, 0, 0, 0, 250.0, 0], [9e3, 0, 0, 0, 1.0, 0]])})


def fly_first_episodes(vec, act, starts):
    """Each env flies the episode starting at its row of `starts` under `act(raw)` (the
    actions of a batch of raw rows); returns outcome names, step counts and returns per
    episode."""
    n = len(starts)
    _, info = vec.reset(options={"starts": starts})
    raw = info["raw_obs"]
    outcome = np.full(n, None, dtype=object)
    steps = np.zeros(n, np.int64)
    ret = np.zeros(n)
    live = np.ones(n, bool)
    while live.any():
        _, reward, term, trunc, info = vec.step(act(raw))
        raw = info["raw_obs"]
        ret[live] += reward[live]
        steps[live] += 1
        done = live & (term | trunc)
        if done.any():
            outcome[done] = info["outcome"][done]
        live &= ~done
    return outcome, steps, ret


@pytest.mark.parametrize("model, n", [("default", 1000), ("route", 300)])
def test_exported_policy_in_python_matches_uavroute_eval(tmp_path, model, n):
    """Also for the route policy, which decides behind the instant safety filter:
    uavroute.load_policy composes its network and the filter as `uavroute eval` does."""
    policy_file = ROOT / "models" / model / "policy.pt"
    config = ROOT / "models" / model / "config.yaml"
    report = tmp_path / "eval.json"
    run_cli("eval", "--policy", policy_file, "--episodes", n, "--no-reference", "--out", report)
    want = json.loads(report.read_text())["reports"][0]
    policy = uavroute.load_policy(policy_file)
    assert (policy.filter is not None) == (model == "route")
    vec = uavroute.make_vec_env(n, config)
    outcome, steps, ret = fly_first_episodes(vec, policy.act, vec.episode_starts(n))
    wins = outcome == "success"
    assert int(wins.sum()) == want["successes"]
    for cause, count in want["failures"].items():
        assert int((outcome == cause).sum()) == count, cause
    assert abs(steps[wins].mean() - want["steps_to_success"]["mean"]) < 1e-9
    assert abs(ret.mean() - want["mean_return"]) < 1e-4


def test_sb3_adapter_equals_the_same_step_vector_env():
    from uavroute.sb3 import make_sb3_vec_env

    n = 6
    sb3 = make_sb3_vec_env(n, **SMALL)
    vec = uavroute.make_vec_env(n, autoreset_mode="same_step", **SMALL)
    sb3.seed(4)
    assert np.array_equal(sb3.reset(), vec.reset(seed=4)[0])
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(200):
        a = rng.integers(0, 5, size=n)
        obs, rew, dones, infos = sb3.step(a)
        vobs, vrew, term, trunc, vinfo = vec.step(a)
        assert np.array_equal(obs, vobs) and np.allclose(rew, vrew) and np.array_equal(dones, term | trunc)
        for i in np.flatnonzero(dones):
            ended += 1
            assert np.array_equal(infos[i]["terminal_observation"], vinfo["final_obs"][i])
            assert infos[i]["TimeLimit.truncated"] == bool(trunc[i])
            assert infos[i]["outcome"] == vinfo["final_info"]["outcome"][i]
    assert ended > 10


def greedy_success(predict, n):
    """Success rate of `predict(obs) -> actions` on the first n evaluation episodes."""
    vec = uavroute.make_vec_env(n)
    obs, _ = vec.reset(options={"starts": vec.episode_starts(n)})
    live, wins = np.ones(n, bool), np.zeros(n, bool)
    while live.any():
        obs, _, term, trunc, info = vec.step(predict(obs))
        done = live & (term | trunc)
        wins |= done & info.get("is_success", np.zeros(n, bool))
        live &= ~done
    return wins.mean()


def test_sb3_dqn_learns_on_the_adapter():
    """12 000 env steps of SB3's DQN (a few seconds of CPU) take the greedy policy far
    above the random baseline (1.5 % on these 200 evaluation episodes) and above its own
    untrained network (61 %: a fresh network's preference already depends on the side
    the target is on): the adapter's observations, rewards, terminal observations and
    time-out flags are what a learner needs. Seed 0 reaches 97 %; seeds 0-7 91-98.5 %."""
    import torch
    from stable_baselines3 import DQN
    from uavroute.sb3 import make_sb3_vec_env

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a 64x64 network: threads only add overhead
    try:
        learned, random, untrained = dqn_greedy_successes(DQN, make_sb3_vec_env)
    finally:
        torch.set_num_threads(threads)
    assert learned >= 0.8 and learned >= random + 0.7 and learned >= untrained + 0.2, (learned, random, untrained)


def dqn_greedy_successes(DQN, make_sb3_vec_env):
    """Greedy success after DQN learning, of the random baseline and of the untrained network."""
    n = 200
    random = uavroute.evaluate("random", episodes=n, reference=False)["success_rate"]
    assert random < 0.1
    env = make_sb3_vec_env(16)
    env.seed(0)
    model = DQN(
        "MlpPolicy", env, learning_rate=1e-3, buffer_size=10_000, learning_starts=1000,
        batch_size=64, gamma=0.99, train_freq=4, target_update_interval=1000,
        exploration_fraction=0.3, exploration_final_eps=0.02, max_grad_norm=10,
        policy_kwargs={"net_arch": [64, 64]}, seed=0, verbose=0, device="cpu",
    )
    untrained = greedy_success(lambda o: model.predict(o, deterministic=True)[0], n)
    model.learn(total_timesteps=12_000)
    actions, _ = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (16,) and actions.dtype.kind in "iu"
    learned = greedy_success(lambda o: model.predict(o, deterministic=True)[0], n)
    return learned, random, untrained


def test_observation_layout_is_the_rust_observers():
    """Field names, widths and space bounds come from the native side (the Rust
    observer), for every encoding and scenario."""
    env = uavroute.make_env(observation__encoding="area", **SCENARIOS)
    assert env.obs_fields == [
        "d_t_norm", "sin_dpsi", "cos_dpsi", "dx_north_norm", "dz_east_norm",
        "sin_psi_f_minus_psi", "cos_psi_f_minus_psi", "sin_psi_f_minus_psi_t", "cos_psi_f_minus_psi_t",
        "wind_tail", "wind_left",
    ]
    assert env.observation_space.shape == (len(env.obs_fields),)
    assert env.raw_observation_space.shape == (len(env.raw_fields),)
    # One decision's flight (v0 + the strongest wind) beyond the 50 km area, 50 m/s wind.
    p = np.float32((25_000.0 + 250.0) * (1 + 1e-6))
    assert env.raw_observation_space.high[3] == p and env.raw_observation_space.low[4] == -p
    assert env.raw_observation_space.high[-2] == 50.0
    assert env.observation_space.high[-1] == np.float32(50.0 / 200.0)
    paper = uavroute.make_env(observation__encoding="paper")
    assert paper.obs_fields == ["d_t_norm", "psi_t_turns", "psi_turns"]
    assert np.array_equal(paper.observation_space.low, np.zeros(3, np.float32))
    # A library that climbs or changes speed has unbounded distances and positions.
    climbing = uavroute.make_env(maneuvers__list=[
        {"name": "level", "nx": 0.0, "ny": 1.0, "gamma_deg": 0.0},
        {"name": "turn", "nx": 0.0, "ny": 3.0, "gamma_deg": 70.5},
        {"name": "climb", "nx": 0.3, "ny": 1.2, "gamma_deg": 0.0},
    ])
    assert np.isinf(climbing.observation_space.high[0]) and np.isinf(climbing.raw_observation_space.high[0])
    assert climbing.observation_space.high[1] == 1.0


def test_bad_config_is_a_value_error_naming_the_key():
    with pytest.raises(ValueError, match="reward.no_such_key"):
        uavroute.make_env(reward__no_such_key=1)
    with pytest.raises(ValueError, match="env.d_min"):
        uavroute.make_vec_env(4, env__d_min=-5.0)
    with pytest.raises(ValueError, match="replay.capacity"):
        uavroute.make_env({"replay": {"capacity": "many"}})
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        uavroute.make_env("nope.yaml")
    with pytest.raises(ValueError, match="num_envs"):
        uavroute.make_vec_env(0)
    assert "step_cost: 0.5" in uavroute.make_env(ROOT / "configs" / "default.yaml", reward__step_cost=0.5).config_yaml


def test_bad_actions_raise_and_leave_the_env_usable():
    env, twin = uavroute.make_env(), uavroute.make_env()
    env.reset(seed=5)
    twin.reset(seed=5)
    for bad, err in [(7, ValueError), (-1, ValueError), (1.5, TypeError), (np.array([1, 2]), TypeError), ("x", TypeError)]:
        with pytest.raises(err, match="action"):
            env.step(bad)
    assert_same(env.step(2), twin.step(2), "after bad actions")

    vec, vtwin = uavroute.make_vec_env(4), uavroute.make_vec_env(4)
    vec.reset(seed=2)
    vtwin.reset(seed=2)
    for bad, err, msg in [
        (np.array([0, 1, 9, 0]), ValueError, "action 9 of env 2 is out of range"),
        (np.array([0, 1, 2]), ValueError, r"shape \(4,\)"),
        (np.zeros((4, 1), np.int64), ValueError, r"shape \(4,\)"),
        (np.zeros(4, np.float32), TypeError, "integers"),
    ]:
        with pytest.raises(err, match=msg):
            vec.step(bad)
    a = np.array([1, 2, 3, 4])
    assert_same(vec.step(a), vtwin.step(a), "after bad actions")
    with pytest.raises(ValueError, match="starts"):
        vec.reset(options={"starts": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="finite"):
        vec.reset(options={"starts": np.full((4, 3), np.nan)})
    assert_same(vec.step(a), vtwin.step(a), "after bad resets")


MISSIONS = dict(scenario__route__enabled=True, scenario__zones__enabled=True, observation__encoding="area")


def test_mission_envs_pass_the_checker_and_their_start_rows_round_trip():
    env = uavroute.make_env(**MISSIONS)
    check_env(env, skip_render_check=True)
    assert env.raw_fields[5:] == ["wp1_d_m", "wp1_psi_t_rad", "waypoints_left",
                                  *[f"zone{k}_{f}" for k in (1, 2, 3) for f in ("edge_m", "psi_t_rad", "radius_m")]]
    assert env.observation_space.shape == (5 + 4 + 12,)
    vec = uavroute.make_vec_env(8, **MISSIONS)
    assert vec.start_fields[3:] == ["wp1_north_m", "wp1_east_m", "wp2_north_m", "wp2_east_m",
                                    *[f"zone{k}_{f}" for k in (1, 2, 3) for f in ("north_m", "east_m", "radius_m")]]
    starts = vec.episode_starts(8)
    assert starts.shape == (8, 3 + 4 + 9)
    # The drawn episodes given back as start rows fly the same first observations.
    a, _ = vec.reset(options={"starts": starts})
    b, _ = uavroute.make_vec_env(8, **MISSIONS).reset(options={"starts": starts})
    np.testing.assert_array_equal(a, b)


def test_clearance_features_are_named_bounded_and_pass_the_checker():
    env = uavroute.make_env(**MISSIONS, scenario__zones__clearance_m=1000.0,
                            observation__wall_clearance_m=1000.0)
    check_env(env, skip_render_check=True)
    fields = env.obs_fields
    assert fields[5:7] == ["wall_north_near", "wall_east_near"]
    assert fields[-6:] == [f"zone3_{f}" for f in ("edge_norm", "sin_dpsi", "cos_dpsi", "radius_norm",
                                                  "half_angle_norm", "near")]
    assert env.observation_space.shape == (len(fields),) == (7 + 4 + 18,)
    low, high = env.observation_space.low, env.observation_space.high
    assert (low[5], high[5]) == (-1.0, 1.0) and (low[-1], high[-1]) == (0.0, 1.0)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)


def test_maneuver_margins_are_named_bounded_and_pass_the_checker():
    env = uavroute.make_env(**MISSIONS, observation__wall_clearance_m=1000.0,
                            observation__maneuver_margins_m=1000.0)
    check_env(env, skip_render_check=True)
    fields, n = env.obs_fields, env.action_space.n
    assert fields[7:7 + n] == [f"margin_{m}" for m in env.action_names]
    low, high = env.observation_space.low, env.observation_space.high
    assert (low[7:7 + n] == -1.0).all() and (high[7:7 + n] == 1.0).all()
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)


def test_a_python_episode_into_a_zone_ends_as_entered_zone():
    env = uavroute.make_env(scenario__zones__enabled=True, scenario__zones__count=1)
    assert uavroute.OUTCOMES[-1] == "entered_zone"
    # 10 km South heading North; a 50 m zone whose centre lies between two decisions.
    env.reset(options={"start": (-10000.0, 0.0, 0.0, -9100.0, 0.0, 50.0)})
    for k in range(1, 6):
        _, reward, terminated, truncated, info = env.step(env.action_names.index("level"))
        if terminated:
            break
    assert (k, info["outcome"], reward) == (5, "entered_zone", 0.0)
