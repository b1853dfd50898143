"""The JSBSim check's task side (uavroute._native.TaskCore, uavroute.jsbsim.env and
.eval, python -m uavroute.jsbsim eval). TaskCore against the Rust batch needs no JSBSim;
the rest is skipped without it. Needs the built module (scripts/build_python.sh)."""
import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import uavroute
from uavroute import _native
from conftest import ROOT

# Small area and time limit: pursuit and fixed patterns end by every outcome.
SMALL = {"env__area_size": 10000.0, "env__max_steps": 30}
CONFIGS = {
    "default": {},
    "small": SMALL,
    "area_paper_cost": {"observation__encoding": "area", "reward__shaping": "paper", "reward__step_cost": 0.3},
    "approach_dubins": {"scenario__approach__enabled": True, "reward__potential": "dubins", **SMALL},
    "roll": {"scenario__roll__enabled": True, "scenario__roll__tau_s": [0.05, 0.3], **SMALL},
    "paper_encoding": {"observation__encoding": "paper"},
    "route_zones": {"scenario__route__enabled": True, "scenario__zones__enabled": True,
                    "observation__encoding": "area"},
    "route_potential_around": {"scenario__route__enabled": True, "scenario__route__potential": "route",
                               "scenario__zones__enabled": True, "scenario__zones__potential": "around",
                               "scenario__zones__clearance_m": 1000.0, "scenario__zones__count": 6},
    "route_potential_planner": {"scenario__route__enabled": True, "scenario__zones__enabled": True,
                                "scenario__zones__potential": "planner", "observation__encoding": "area"},
}


def arc_points(x, z, psi, omega, v, dt, n):
    """The n − 1 points strictly inside the level arc flown from (x, z, ψ) at turn rate ω
    (task frame: North, East, ψ from North positive West): the track TaskCore tests."""
    out = []
    for i in range(1, n):
        t = dt * i / n
        if abs(omega) < 1e-12:
            out.append((x + v * t * math.cos(psi), z - v * t * math.sin(psi)))
        else:
            p1 = psi + omega * t
            out.append((x + v / omega * (math.sin(p1) - math.sin(psi)), z + v / omega * (math.cos(p1) - math.cos(psi))))
    return out


def core_of(overrides):
    return _native.TaskCore(None, None, uavroute._config.override_strings(overrides))


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_task_core_gives_the_batchs_observations_rewards_and_outcomes(name):
    """Fly the point-mass env (the Rust batch), feed every pose to TaskCore: the same raw
    and encoded observations, the same (float32) rewards, the same outcomes, and on a
    route the same captures (the leg), with the zones tested on the arc's points."""
    over = CONFIGS[name]
    env = uavroute.make_env(**over)
    core = core_of(over)
    assert core.raw_fields == env.raw_fields and core.obs_fields == env.obs_fields
    assert core.action_names == env.action_names and core.start_fields == env.start_fields
    task = env._core.task
    assert (core.dt, core.v0, core.half, core.d_min, core.max_steps) == (
        task["dt_s"], task["v0_mps"], task["area_half_m"], task["d_min_m"], task["max_steps"])
    banks = core.maneuver_banks()
    assert banks[0] == 0.0 and banks[1] == pytest.approx(math.acos(1 / 3)) and banks[2] == -banks[1]
    assert core.maneuver_turn_rates()[1] == pytest.approx(-9.81 * math.tan(banks[1]) / 200.0)
    starts = env.episode_starts(12)
    roll = "roll" in core.scenarios
    fields = env.raw_fields
    attitude = (lambda raw: (float(raw[fields.index("bank_rad")]), float(raw[fields.index("roll_rate_rad_s")]))) \
        if roll else (lambda raw: (0.0, 0.0))
    route = "route" in core.scenarios
    policy = uavroute.BaselinePolicy("waypoint_pursuit" if route else "pursuit", env)
    rates, legs = core.maneuver_turn_rates(), set()
    seen, steps_total = set(), 0
    for j, row in enumerate(starts):
        obs, info = env.reset(options={"start": row})
        x, z, _, _, _, psi = env.flight_state()
        raw_c, obs_c = core.observe(x, z, psi, 0.0, 0.0, row)
        np.testing.assert_array_equal(raw_c, info["raw_obs"])
        np.testing.assert_array_equal(obs_c, obs)
        leg = 0
        for k in range(1, 2000):
            # Pursuit, broken by a fixed pattern on odd episodes (wrong turns, walls).
            a = policy.act(info["raw_obs"], k - 1) if j % 2 == 0 or k % 9 < 5 else (k // 9 + j) % 5
            obs, r, term, trunc, info = env.step(a)
            nx, nz, _, _, _, npsi = env.flight_state()
            track = arc_points(x, z, psi, rates[a], core.v0, core.dt, 400) if route else None
            r_c, outcome, leg = core.reward_and_outcome(x, z, nx, nz, npsi, k, row, prev_psi=psi, leg=leg,
                                                        track=track)
            assert outcome == info.get("outcome"), (name, j, k)
            assert np.float32(r_c) == np.float32(r), (name, j, k, r_c, r)
            bank, rate = attitude(info["raw_obs"])
            raw_c, obs_c = core.observe(nx, nz, npsi, bank, rate, row, leg)
            np.testing.assert_array_equal(raw_c, info["raw_obs"])
            if roll:
                np.testing.assert_allclose(obs_c, obs, rtol=0, atol=1e-6)
            else:
                np.testing.assert_array_equal(obs_c, obs)
            x, z, psi = nx, nz, npsi
            legs.add(leg)
            steps_total += 1
            if term or trunc:
                assert term == (outcome != "timeout")
                seen.add(outcome)
                break
    assert steps_total > 100
    if name in ("small", "approach_dubins", "roll"):
        assert {"success", "left_area", "timeout"} <= seen, seen
    if route:
        assert {"success", "entered_zone"} <= seen and legs == {0, 1, 2}, (seen, legs)
    # The batch's rule order: a failed flight first, then success before the walls.
    r, o, _ = core.reward_and_outcome(-1500.0, 0.0, -800.0, 0.0, 0.0, 5, starts[0][:len(core.start_fields)],
                                      prev_psi=0.0, in_envelope=False)
    assert o == "left_envelope" and r == core.r_failure


def test_task_core_reports_as_uavroute_evaluate():
    """The report of episodes flown elsewhere is uavroute eval's (Rust report code)."""
    ev = uavroute.evaluate("pursuit", episodes=40, **SMALL)
    rnd = uavroute.evaluate("random", episodes=40, **SMALL)
    core = core_of(SMALL)
    runs = [(r["policy"], list(r["outcomes"]), r["steps"].tolist(), r["returns"].tolist()) for r in (ev, rnd)]
    reports, table = core.evaluation_report(runs, ev["reference_times"].tolist())
    for rep, want in zip(reports, (ev, rnd)):
        for key in ("policy", "episodes", "successes", "success_rate", "failures", "steps_to_success",
                    "mean_return", "reference"):
            assert rep[key] == want[key], key
        assert tuple(rep["success_ci95"]) == tuple(want["success_ci95"])
    p = reports[1]["paired"]
    won = lambda r: r["outcomes"] == "success"  # noqa: E731
    assert p["against"] == "pursuit"
    assert (p["only_a_wins"], p["only_b_wins"]) == (int((won(ev) & ~won(rnd)).sum()), int((~won(ev) & won(rnd)).sum()))
    assert "McNemar" in table and "pursuit" in table
    with pytest.raises(ValueError, match="outcome 'crashed'"):
        core.evaluation_report([("x", ["crashed"], [1], [0.0])])
    with pytest.raises(ValueError, match="prev_psi"):
        core_of(CONFIGS["approach_dubins"]).reward_and_outcome(0.0, 5e3, 0.0, 4.8e3, 0.0, 1, [0.0, 5e3, 0.0, 1.0])
    with pytest.raises(ValueError, match="start_row"):
        core.observe(0.0, 5e3, 0.0, 0.0, 0.0, [0.0, 5e3])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_task_core_refuses_non_finite_states_naming_the_argument(bad):
    """A NaN or infinite pose would give a NaN reward and no outcome (an episode that
    never ends): observe and reward_and_outcome refuse it, naming the argument."""
    core = core_of(CONFIGS["roll"])
    row = [3000.0, 1000.0, 0.5]
    good = {"north": 2000.0, "east": 500.0, "psi": 0.3, "bank": 0.2, "roll_rate": 0.1}
    core.observe(*good.values(), row)
    for name in good:
        with pytest.raises(ValueError, match=rf"^{name} = .*finite"):
            core.observe(*{**good, name: bad}.values(), row)
    step = {"prev_north": 3000.0, "prev_east": 1000.0, "north": 2800.0, "east": 1000.0, "psi": 0.5}
    r, outcome, leg = core.reward_and_outcome(*step.values(), 1, row, prev_psi=0.5)
    assert math.isfinite(r) and outcome is None and leg == 0
    with pytest.raises(ValueError, match="leg = 1: the route has waypoints 0..=0"):
        core.reward_and_outcome(*step.values(), 1, row, prev_psi=0.5, leg=1)
    for name in step:
        with pytest.raises(ValueError, match=rf"^{name} = .*finite"):
            core.reward_and_outcome(*{**step, name: bad}.values(), 1, row, prev_psi=0.5)
        with pytest.raises(ValueError, match=rf"^{name} = .*finite"):  # also for a failed flight
            core.reward_and_outcome(*{**step, name: bad}.values(), 1, row, in_envelope=False)
    with pytest.raises(ValueError, match=r"^prev_psi = .*finite"):
        core_of(CONFIGS["approach_dubins"]).reward_and_outcome(0.0, 5e3, 0.0, 4.8e3, 0.0, 1, [0.0, 5e3, 0.0, 1.0],
                                                             prev_psi=bad)


def test_task_core_config_hash_is_uavroute_evals():
    """TaskCore.config_hash is the Rust FNV-1a of config_yaml, the config_hash that
    uavroute eval reports (the JSBSim eval writes it; no Python copy of FNV-1a)."""
    import re

    from uavroute.jsbsim import eval as jeval

    hashes = set()
    for name in ("default", "small", "roll"):
        core = core_of({**CONFIGS[name], "eval__episodes": 3})
        assert re.fullmatch("[0-9a-f]{16}", core.config_hash)
        assert core.config_hash == uavroute.evaluate("pursuit", episodes=3, **CONFIGS[name])["config_hash"]
        assert _native.TaskCore(None, core.config_yaml, []).config_hash == core.config_hash
        hashes.add(core.config_hash)
    assert len(hashes) == 3
    assert not hasattr(jeval, "fnv1a")


def test_the_lag_aware_reference_refines_the_report():
    """uavroute.rolling_verdicts decides exactly the reference-winnable episodes, the fit
    is the roll block's defaults, and the report counts what the verdicts say."""
    small = {"env__area_size": 10000.0}
    n = 200
    refs = uavroute.reference_times(episodes=n, **small)
    fit = uavroute.rolling_verdicts(episodes=n, fitted=True, **small)
    assert len(fit) == n
    assert [v is None for v in fit] == list(np.isnan(refs))
    assert set(fit) <= {None, "winnable", "unwinnable", "undecided"}
    assert fit.count("unwinnable") >= 3, fit.count("unwinnable")  # a 10 km area has many wall starts
    assert uavroute.rolling_verdicts(episodes=n, scenario__roll__enabled=True, **small) == fit
    with pytest.raises(ValueError, match="needs roll dynamics"):
        uavroute.rolling_verdicts(episodes=n, **small)
    # Pursuit flown with the fitted roll dynamics (an instant bank may win them).
    rolling = {"scenario__roll__enabled": True, **small}
    ev = uavroute.evaluate("pursuit", episodes=n, **rolling)
    rnd = uavroute.evaluate("random", episodes=n, **rolling)
    core = core_of(rolling)
    runs = [(r["policy"], list(r["outcomes"]), r["steps"].tolist(), r["returns"].tolist()) for r in (ev, rnd)]
    (rep, rnd_rep), table = core.evaluation_report(runs, refs.tolist(), fit)
    won = [o == "success" for o in ev["outcomes"]]
    can = [i for i, v in enumerate(fit) if v in ("winnable", "undecided")]
    g = rep["reference"]["rolling"]
    assert (g["winnable"], g["unwinnable"], g["undecided"]) == (len(can), fit.count("unwinnable"), fit.count("undecided"))
    assert g["success_among_winnable"] == pytest.approx(sum(won[i] for i in can) / len(can))
    # Neither pursuit nor random (whose episodes are not the search's witnesses) wins
    # what the search proved unwinnable in the same roll model.
    assert g["wins_on_unwinnable"] == 0 and rnd_rep["reference"]["rolling"]["wins_on_unwinnable"] == 0
    assert "rolling aircraft can win" in table
    (plain, _), _ = core.evaluation_report(runs, refs.tolist())
    assert "rolling" not in plain["reference"]
    with pytest.raises(ValueError, match="rolling verdict 'maybe'"):
        core.evaluation_report(runs, refs.tolist(), ["maybe"] * n)
    with pytest.raises(ValueError, match="give reference_times too"):
        core.evaluation_report(runs, None, fit)
    with pytest.raises(ValueError, match="3 rolling verdicts for 200 episodes"):
        core.evaluation_report(runs, refs.tolist(), fit[:3])
    with pytest.raises(ValueError, match="a verdict where the reference cannot win"):
        core.evaluation_report(runs, refs.tolist(), ["winnable"] * n)
    with pytest.raises(ValueError, match="single target"):
        uavroute.rolling_verdicts(episodes=n, fitted=True, scenario__route__enabled=True)
    # A witness replays to a win in the point mass with the fitted roll dynamics, and an
    # episode proven unwinnable has none.
    env = uavroute.make_env(**rolling)
    starts = env.episode_starts(n)
    j = next(i for i, v in enumerate(fit) if v == "winnable" and not won[i])
    verdict, witness = uavroute.rolling_witness(j, fitted=True, **small)
    assert verdict == "winnable"
    env.reset(options={"start": starts[j]})
    for a in witness:
        _, _, term, trunc, info = env.step(a)
    assert (term, info["outcome"]) == (True, "success")
    assert uavroute.rolling_witness(fit.index("unwinnable"), fitted=True, **small) == ("unwinnable", None)


# -- JSBSim ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def jsb():
    pytest.importorskip("jsbsim")
    from uavroute import jsbsim as J

    return J


def test_jsbsim_env_passes_the_checker_and_flies_an_episode(jsb):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(jsb.JSBSIM_ENV_ID).unwrapped
    pm = uavroute.make_env()
    assert env.observation_space == pm.observation_space and env.action_space == pm.action_space
    assert (env.raw_fields, env.obs_fields, env.action_names) == (pm.raw_fields, pm.obs_fields, pm.action_names)
    check_env(env, skip_render_check=True)
    # Default starts: the evaluation episodes in order; the first observation is the point mass's.
    env = jsb.make_env()
    starts = pm.episode_starts(2)
    obs, info = env.reset()
    np.testing.assert_array_equal(env.start, starts[0])
    obs_pm, info_pm = pm.reset(options={"start": starts[0]})
    np.testing.assert_array_equal(obs, obs_pm)
    np.testing.assert_array_equal(info["raw_obs"], info_pm["raw_obs"])
    policy = uavroute.BaselinePolicy("pursuit")
    ret, k = 0.0, 0
    while True:
        a = policy.act(info["raw_obs"], env.episode_steps())
        obs, r, term, trunc, info = env.step(a)
        k += 1
        ret += r
        assert obs.dtype == np.float32 and isinstance(r, float)
        assert env.observation_space.contains(obs) and env.episode_steps() == k
        s = env.state
        assert abs(s.altitude_m - 15000 * 0.3048) < 10.0 and abs(s.tas_mps - 200.0) < 3.0
        assert math.isclose(info["raw_obs"][0], math.hypot(s.north_m, s.east_m), rel_tol=1e-6)
        if term or trunc:
            break
    assert info["outcome"] == "success" and info["is_success"] and term and not trunc
    assert 20 < k < 200 and ret > 0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    # Seeds: the point-mass env's stream; explicit starts and evaluation episode indices.
    env.reset(seed=5)
    pm.reset(seed=5)
    np.testing.assert_allclose(env.start, pm.flight_state()[[0, 1, 5]], rtol=0, atol=1e-9)
    env.reset(options={"episode": 1})
    np.testing.assert_array_equal(env.start, starts[1])
    with pytest.raises(ValueError, match="out of range"):
        env.step(7)
    with pytest.raises(ValueError, match="wind"):
        jsb.make_env(scenario__wind__enabled=True)
    with pytest.raises(ValueError, match="heading"):
        jsb.make_env(heading="nose")


def test_the_observed_roll_rate_is_the_bank_rate_phidot_not_the_body_rate_p(jsb):
    """With roll dynamics the raw roll_rate_rad_s is dφ/dt (the roll model's φ̇, JSBSim's
    velocities/phidot-rad_sec), not the body roll rate p = φ̇ − ψ̇·sin θ: in a steady
    hard turn (the autopilot holding it, nose a little up) φ̇ ≈ 0 while p is not."""
    env = jsb.make_env(scenario__roll__enabled=True)
    fields = env.raw_fields
    _, info = env.reset(options={"start": [20000.0, 0.0, 0.0]})
    right = env.action_names.index("right")
    for k in range(6):
        _, _, term, trunc, info = env.step(right)
        assert not (term or trunc)
    fdm = env.fdm
    bank = float(info["raw_obs"][fields.index("bank_rad")])
    rate = float(info["raw_obs"][fields.index("roll_rate_rad_s")])
    phidot, p = fdm["velocities/phidot-rad_sec"], fdm["velocities/p-rad_sec"]
    theta, psidot = fdm["attitude/theta-rad"], fdm["velocities/psidot-rad_sec"]
    assert bank == pytest.approx(fdm["attitude/phi-rad"], abs=1e-6) and bank > 1.0, "banked hard right"
    assert theta > 0.02 and psidot > 0.1, "a level turn with the nose up"
    assert p == pytest.approx(phidot - psidot * math.sin(theta), abs=1e-4), "JSBSim's kinematics"
    assert abs(phidot) < 1e-3 and abs(p) > 3e-3, (phidot, p)
    assert rate == pytest.approx(phidot, abs=1e-6), (rate, phidot, p)
    assert abs(rate - p) > 3e-3, (rate, p)
    # FlightState carries both: the bank rate (observed) and p (the autopilot's loop).
    s = env.state
    assert (s.bank_rate, s.roll_rate) == (phidot, p)


MISSION = {"scenario__route__enabled": True, "scenario__zones__enabled": True, "observation__encoding": "area"}


def mission_row(zone):
    """A route North then East to the target, one zone (North, East, radius) and two far
    outside the area (start_fields order)."""
    far = [1e5, 1e5, 1.0]
    return [-15000.0, 0.0, 0.0, -5000.0, 0.0, -2000.0, 5000.0, *zone, *far, *far]


def test_a_route_with_zones_flies_in_jsbsim_with_the_zone_test_on_the_flown_track(jsb):
    """Missions in JSBSim: the waypoints and zones of the start row in the aircraft's
    frame. Pursuit of the waypoints captures them in order (``info["leg"]``) and
    completes the route as in the point mass; a 30 m zone that the track crosses between
    two decisions ends the episode as entered_zone at that decision, though both its
    poses lie outside the zone, and the same zone 100 m aside lets the flight pass."""
    env, pm = jsb.make_env(**MISSION), uavroute.make_env(**MISSION)
    assert env.start_fields == pm.start_fields and len(mission_row((0, 0, 1))) == len(env.start_fields)
    policy = uavroute.BaselinePolicy("waypoint_pursuit", pm)

    left = env.raw_fields.index("waypoints_left")

    def fly(e, row):
        _, info = e.reset(options={"start": row})
        legs, k = [0], 0
        while True:
            _, _, term, trunc, info = e.step(policy.act(info["raw_obs"], k))
            k += 1
            legs.append(3 - int(info["raw_obs"][left]))
            assert info.get("leg", legs[-1]) == legs[-1]  # the JSBSim env's own count
            if term or trunc:
                return info["outcome"], k, legs

    row = mission_row((-12900.0, 3000.0, 30.0))  # beside the first leg, never reached
    (o, k, legs), (o_pm, k_pm, legs_pm) = fly(env, row), fly(pm, row)
    assert o == o_pm == "success" and abs(k - k_pm) <= 0.05 * k_pm, (o, k, o_pm, k_pm)  # the F-16 rolls in
    assert legs == sorted(legs) and set(legs) == {0, 1, 2} == set(legs_pm)
    level = env.action_names.index("level")
    for east, want in ((0.0, "entered_zone"), (100.0, None)):
        _, info = env.reset(options={"start": mission_row((-12900.0, east, 30.0))})
        outcome = None
        for k in range(1, 16):
            _, _, term, trunc, info = env.step(level)
            s = env.state
            if term or trunc:
                outcome = info["outcome"]
                break
        assert outcome == want, (east, k, outcome)
        if want:
            assert k == 11 and math.hypot(s.north_m + 12900.0, s.east_m - east) > 30.0, (k, s.north_m, s.east_m)
    # In a hard turn the track bows ~3.5 m off the chord between two decisions' poses: a
    # 1.5 m zone on the track's middle frame, clear of the chord, is entered all the same.
    right = env.action_names.index("right")
    start = mission_row((1e5, 1e5, 1.0))
    env.reset(options={"start": start})
    poses = [(-15000.0, 0.0)]
    for _ in range(5):
        env.step(right)
        poses.append((env.state.north_m, env.state.east_m))
    mid = env.track[len(env.track) // 2]
    (a, b), r = poses[-2:], 1.5
    chord = abs((b[0] - a[0]) * (a[1] - mid[1]) - (a[0] - mid[0]) * (b[1] - a[1])) / math.dist(a, b)
    assert chord > r + 1.0, chord
    env.reset(options={"start": mission_row((mid[0], mid[1], r))})
    outcomes = [env.step(right)[4].get("outcome") for _ in range(5)]
    assert outcomes == [None] * 4 + ["entered_zone"], outcomes
    # The evaluation flies missions; with roll dynamics there is no reference, and it says so.
    assert core_of(MISSION).has_reference and not core_of({**MISSION, "scenario__roll__enabled": True}).has_reference
    from uavroute.jsbsim import eval as jeval
    doc = jeval.evaluate("zone_gap_route", episodes=2, jobs=1, overrides=[
        "scenario.route.enabled=true", "scenario.zones.enabled=true", "observation.encoding=area",
        "scenario.roll.enabled=true"])
    assert doc["reports"][0]["episodes"] == 2 and doc["reports"][0]["reference"] is None
    assert any("no reference" in n for n in doc["notes"]), doc["notes"]


def test_three_evaluation_episodes_of_pursuit_in_jsbsim(jsb, tmp_path):
    from uavroute.jsbsim import eval as jeval

    doc = jeval.evaluate("pursuit", episodes=3, jobs=1, reference_cache=tmp_path / "refs")
    jsb_rep, pm_rep = doc["reports"]
    assert (jsb_rep["simulator"], pm_rep["simulator"]) == ("jsbsim", "point_mass")
    assert jsb_rep["episodes"] == 3 and jsb_rep["successes"] == 3
    assert jsb_rep["reference"]["winnable"] == 3
    ratio = jsb_rep["reference"]["time_ratio"]
    assert 1.0 <= ratio["mean"] < 1.05
    # The point-mass column is uavroute.evaluate's, episode by episode.
    want = uavroute.evaluate("pursuit", episodes=3)
    got = doc["detail"]["runs"]["pursuit (point mass)"]
    assert got["outcomes"] == list(want["outcomes"]) and got["steps"] == want["steps"].tolist()
    assert doc["config_hash"] == want["config_hash"], "uavroute eval's hash of the same config"
    assert pm_rep["successes"] == want["successes"]
    assert pm_rep["paired"]["against"] == "pursuit"
    # Flying the decisions takes a little longer than the point mass (the roll-in).
    jsb_steps = doc["detail"]["runs"]["pursuit"]["steps"]
    assert all(0 <= a - b <= 3 for a, b in zip(jsb_steps, got["steps"])), (jsb_steps, got["steps"])
    # The lag-aware reference (the F-16 fit) is in the report, and `report` recomputes
    # the same document from its episodes, also for one that did not keep its config.
    assert doc["rolling_reference"] == "fit" and len(doc["detail"]["rolling_verdicts"]) == 3
    assert jsb_rep["reference"]["rolling"]["winnable"] == 3
    again = jeval.rereport(doc, reference_cache=tmp_path / "fresh")  # recomputed, not cached
    assert again["reports"] == doc["reports"] and again["table"] == doc["table"]
    assert not any("hash" in n for n in again["notes"]), again["notes"]
    with pytest.raises(ValueError, match="holds its config"):
        jeval.rereport(doc, config_yaml=doc["config_yaml"])
    old = {k: v for k, v in doc.items() if k != "config_yaml"}
    off = jeval.rereport(old, rolling_reference="off", config_yaml=doc["config_yaml"],
                         reference_cache=tmp_path / "refs")
    assert "rolling" not in off["reports"][0]["reference"] and off["rolling_reference"] == "off"
    with pytest.raises(ValueError, match="does not hold its config"):
        jeval.rereport(old)
    with pytest.raises(ValueError, match="not the document's starts"):
        jeval.rereport(old, config_yaml=_native.TaskCore(None, None, ["env.area_size=30000"]).config_yaml)
    path = tmp_path / "doc.json"
    path.write_text(json.dumps(old))
    cli = [sys.executable, "-m", "uavroute.jsbsim", "report", str(path), "--reference-cache", str(tmp_path / "refs")]
    res = subprocess.run(cli + ["--out", str(tmp_path / "again.json")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "again.json").read_text())["reports"] == doc["reports"]
    res = subprocess.run(cli + ["--set", "env.area_size=30000"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "not the document's starts" in res.stderr
    bad = dict(old, detail={"starts": doc["detail"]["starts"]})  # no runs
    path.write_text(json.dumps(bad))
    res = subprocess.run(cli, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "not a document of python -m uavroute.jsbsim eval" in res.stderr


def test_named_baselines_are_the_only_ones_flown_and_unknown_ones_are_refused(jsb, tmp_path):
    from uavroute.jsbsim import eval as jeval

    with pytest.raises(ValueError, match="dubins_route: not a baseline of this task"):
        jeval.evaluate("pursuit", episodes=1, jobs=1, baselines=["dubins_route"], reference=False)
    doc = jeval.evaluate("random", episodes=1, jobs=1, baselines=["pursuit"], reference=False,
                         point_mass=False)
    assert [r["policy"] for r in doc["reports"]] == ["random", "pursuit"]


def test_eval_cli_flies_an_exported_policy_and_writes_the_report(jsb, tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "eval.json"
    res = subprocess.run(
        [sys.executable, "-m", "uavroute.jsbsim", "eval", "--policy", "models/default/policy.pt",
         "--episodes", "2", "--jobs", "1", "--out", str(out), "--quiet",
         "--reference-cache", str(tmp_path / "refs")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert "success" in res.stdout and "McNemar" in res.stdout and f"report: {out}" in res.stdout
    doc = json.loads(out.read_text())
    assert doc["episodes"] == 2 and doc["seed"] == 20240607 and doc["simulator"] == "jsbsim"
    names = [r["policy"] for r in doc["reports"]]
    assert names == ["policy.pt", "policy.pt (point mass)"]
    assert all(o in uavroute.OUTCOMES for o in doc["detail"]["runs"]["policy.pt"]["outcomes"])
    bad = subprocess.run([sys.executable, "-m", "uavroute.jsbsim", "eval", "--policy", "nonsense",
                          "--episodes", "1", "--jobs", "1", "--out", str(tmp_path / "x.json")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "neither a baseline" in bad.stderr


def test_the_jsbsim_eval_refuses_the_policy_meaning_keys_uavroute_eval_refuses(tmp_path):
    """One list, the Rust config's (uavroute._native.POLICY_MEANING_KEYS): the JSBSim eval
    refuses an override of each for a learned policy, as `uavroute eval` does."""
    from uavroute.jsbsim import eval as jsbsim_eval

    keys = list(_native.POLICY_MEANING_KEYS)
    assert "observation" in keys and "scenario.roll.enabled" in keys
    policy = str(ROOT / "models" / "default" / "policy.pt")
    for key in ("observation.encoding", "env.dt", "scenario.roll.enabled"):
        with pytest.raises(ValueError, match=f"different '{key}'"):
            jsbsim_eval.task_config(policy, None, [f"{key}=1"], 3, 1)
    jsbsim_eval.task_config(policy, None, ["eval.num_envs=4"], 3, 1)


def test_the_jsbsim_eval_says_what_decided_for_a_filtered_policy():
    """models/f16 in JSBSim: a network-alone column beside the composed policy, and the
    filter's counts (the Rust filter's own) cover every decision the policy flew."""
    from uavroute.jsbsim import eval as jsbsim_eval

    doc = jsbsim_eval.evaluate(str(ROOT / "models" / "f16" / "policy.pt"), episodes=2, seed=7,
                               point_mass=False, reference=False, jobs=1)
    names = [r["policy"] for r in doc["reports"]]
    assert names == ["policy.pt", "policy.pt (network alone)"]
    f = doc["reports"][0]["filter"]
    steps = doc["detail"]["runs"]["policy.pt"]["steps"]
    assert f["decisions"] == sum(steps) and f["episodes"] == 2
    assert f["by_prior"] > 0 and f["by_mask"] + f["by_prior"] + f["by_keep"] <= f["decisions"]
    assert "filter changed" in doc["table"]


def test_the_planner_potential_needs_the_heading_before_the_decision():
    """`scenario.zones.potential: planner` counts the heading, so TaskCore refuses a step
    without `prev_psi`, naming it, and takes the same step with it."""
    over = CONFIGS["route_potential_planner"]
    row = list(uavroute.make_env(**over).episode_starts(1)[0])
    core = core_of(over)
    north, east = row[0], row[1]
    with pytest.raises(ValueError, match="prev_psi"):
        core.reward_and_outcome(north, east, north + 200.0, east, 0.0, 1, row)
    reward, _, _ = core.reward_and_outcome(north, east, north + 200.0, east, 0.0, 1, row, prev_psi=0.0)
    assert math.isfinite(reward)
