"""The rolling wall shield (uavroute.rolling_shield, scripts/ensemble.py --rolling-shield):
the graph's margins are the Rust lookahead's (sim::rolling_walls) and its pursuit
continuation the Rust one (policy::RollingShield), the mask forbids exactly the
maneuvers without a circle unless pursuit wins from them, the pursuit prior keeps
pursuit's choice unless the critic prefers another by more, and behind it the shipped
F-16 members win the wall starts pursuit loses to the roll-in."""
import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

from conftest import ROOT

from uavroute import UavRouteEnv, BaselinePolicy, _native
from uavroute import rolling_shield

F16 = ROOT / "models" / "f16"
MEMBERS = [F16 / "members" / f"seed{k}.pt" for k in range(1, 11)]
SIDE = json.loads((F16 / "policy.json").read_text())
FIELDS = SIDE["raw_fields"]


class Prefers(torch.nn.Module):
    """A critic preferring the maneuvers in library order by 1 each (Q = -action: level
    first)."""

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        return -torch.arange(5, dtype=torch.float32).repeat(raw.shape[0], 1)


def pursuit_policy():
    """Pursuit on models/f16's task (the Python binding of the Rust rule)."""
    return BaselinePolicy("pursuit", type("Cfg", (), {"config_yaml": SIDE["config"]})())


@pytest.fixture(scope="module")
def core():
    return _native.TaskCore(None, SIDE["config"], [])


@pytest.fixture(scope="module")
def shield(core):
    """The shield of models/f16's task around a critic that prefers the maneuvers in
    library order (Q = -action: level first), and the shield module alone."""
    return rolling_shield.build(torch, torch.jit.script(Prefers()), rolling_shield.constants(core), FIELDS)


def states(core, n, seed):
    """Raw rows near the walls, in the middle of rolls the roll model flies."""
    c = rolling_shield.constants(core)
    tau, rate, banks, half = c["tau"], c["max_rate"], c["banks"], core.half
    rng = np.random.default_rng(seed)

    def bank_after(phi, cmd, t):
        e = cmd - phi
        ramp = max((abs(e) - rate * tau) / rate, 0.0)
        if t <= ramp:
            return phi + math.copysign(rate * t, e)
        return cmd - math.copysign(min(abs(e), rate * tau), e) * math.exp(-(t - ramp) / tau)

    rows = []
    for _ in range(n):
        along = rng.uniform(-1, 1) * half * 0.999
        across = (half - rng.uniform(0, 4000)) * rng.choice([-1, 1])
        x, z = (along, across) if rng.random() < 0.5 else (across, along)
        start, cmd = rng.choice(banks), rng.choice(banks)
        phi = bank_after(start, cmd, rng.uniform(0, 1.2))
        p = 0.0 if abs(cmd - phi) < 1e-6 else float(np.clip((cmd - phi) / tau, -rate, rate))
        raw = np.zeros(len(FIELDS), np.float32)
        # The target is the origin; ψ_T the azimuth UAV → target, (cos ψ, −sin ψ).
        for k, v in dict(d_t_m=math.hypot(x, z), psi_t_rad=math.atan2(z, -x) % (2 * math.pi),
                         psi_rad=rng.uniform(0, 2 * math.pi), dx_north_m=x, dz_east_m=z,
                         bank_rad=phi, roll_rate_rad_s=p).items():
            raw[FIELDS.index(k)] = v
        rows.append(raw)
    return np.stack(rows)


def rust_margins(core, row):
    r = row.astype(np.float64)
    f = {k: r[FIELDS.index(k)] for k in rolling_shield.FIELDS}
    return core.rolling_wall_margins(f["dx_north_m"], f["dz_east_m"], f["psi_rad"], f["bank_rad"],
                                     f["roll_rate_rad_s"])


def test_the_graphs_margins_are_the_rust_lookaheads(core, shield):
    rows = states(core, 400, seed=1)
    want = np.array([rust_margins(core, r) for r in rows])
    with torch.no_grad():
        got = shield[1](torch.from_numpy(rows)).numpy()
    assert (want < 0).any() and (want > 0).any(), "the states straddle the walls"
    c = rolling_shield.constants(core)
    rates = np.abs(rows[:, FIELDS.index("roll_rate_rad_s")].astype(np.float64))
    assert (rates >= c["slowest_limit"] * (1 - rolling_shield.READ_TOLERANCE)).any(), \
        "some rows roll at the rate limit (several commands may be in flight)"
    # The graph integrates on a 0.1 s grid (the trapezoid rule), the Rust flight
    # with the roll model's substeps: within 2 m of each other.
    assert np.abs(got - want).max() < 2.0


def pursuit_wins(core, row, first, aircraft="slowest"):
    """Whether Rust's pursuit continuation from ``row`` after ``first`` (by ``aircraft``)
    wins whatever command the roll may be heading for."""
    f = {k: float(row[FIELDS.index(k)]) for k in rolling_shield.FIELDS}
    return all(core.pursuit_capture(f["dx_north_m"], f["dz_east_m"], f["psi_rad"], f["bank_rad"], c, first,
                                    aircraft) is not None
               for c in core.commands_in_flight(f["bank_rad"], f["roll_rate_rad_s"]))


def test_the_mask_forbids_the_maneuvers_without_a_circle_unless_pursuit_wins(core, shield):
    rows = states(core, 400, seed=2)
    with torch.no_grad():
        q = shield[0](torch.from_numpy(rows)).numpy()
        m = shield[1](torch.from_numpy(rows)).numpy()
    some = (m >= 0).any(1)
    assert some.any() and (~some).any(), "rows with and without an allowed maneuver"
    pursuit = pursuit_policy()
    free = -np.arange(5, dtype=np.float32)
    rescued = alone = 0
    for row, qi, mi in zip(rows, q, m):
        # A margin >= 0, and pursuit's choice where pursuit flown on from it wins; every
        # maneuver where neither leaves one.
        allowed = mi >= 0
        own = pursuit.act(row, 0)
        if not allowed[own] and pursuit_wins(core, row, own):
            allowed[own] = True
            rescued += 1
            alone += allowed.sum() == 1
        if not allowed.any():
            allowed[:] = True
        assert np.array_equal(qi == rolling_shield.SHIELDED_Q, ~allowed)
        assert np.array_equal(qi[allowed], free[allowed])
    assert rescued > 0, "some rows where the margins forbid pursuit's winning choice"
    assert alone > 0, "some rows where pursuit's winning choice is the only way out"


@pytest.mark.parametrize("aircraft", ["slowest", "centre"])
def test_the_graphs_pursuit_continuation_is_the_rust_one(core, shield, aircraft):
    """Pursuit flown on after a maneuver, vectorised in the graph on its fine time grid,
    wins exactly where the Rust flight by the same aircraft does."""
    rows = states(core, 300, seed=4)
    rng = np.random.default_rng(4)
    banks = core.maneuver_banks()
    cmds = rng.choice(banks, len(rows))
    firsts = rng.integers(0, len(banks), len(rows))
    r = rows.astype(np.float64)
    col = {k: torch.from_numpy(r[:, FIELDS.index(k)]) for k in rolling_shield.FIELDS}
    got = shield[1].pursuit_wins(col["dx_north_m"], col["dz_east_m"], col["psi_rad"], col["bank_rad"],
                                 torch.from_numpy(cmds), torch.from_numpy(firsts),
                                 aircraft == "centre").numpy()
    want = np.array([core.pursuit_capture(x[FIELDS.index("dx_north_m")], x[FIELDS.index("dz_east_m")],
                                          x[FIELDS.index("psi_rad")], x[FIELDS.index("bank_rad")], c, int(a),
                                          aircraft)
                     is not None for x, c, a in zip(r, cmds, firsts)])
    assert want.any() and (~want).any(), "wins and losses among the continuations"
    assert np.array_equal(got, want)


def test_the_pursuit_prior_keeps_pursuits_choice_unless_the_critic_prefers_another_by_more(core):
    """Behind the shield with prior K, a critic preferring the maneuvers in library
    order by 1 each (Q = -action) flies pursuit's choice where it is allowed and its Q
    is within K of the best allowed one's, the best allowed elsewhere."""

    rows = states(core, 300, seed=5)
    pursuit = pursuit_policy()
    own = np.array([pursuit.act(r, 0) for r in rows])
    for k in (0.0, 2.5, 10.0):
        m = rolling_shield.shielded(torch, torch.jit.script(Prefers()), core, FIELDS, pursuit_prior=k)
        with torch.no_grad():
            q = m(torch.from_numpy(rows)).numpy()
        allowed = q != rolling_shield.SHIELDED_Q
        best = np.where(allowed, -np.arange(5), -np.inf).argmax(1)
        own_ok = allowed[np.arange(len(rows)), own]
        # Q(own) + K against the best allowed Q = -best; the first of equals wins.
        want = np.where(own_ok & ((own == best) | (own - best < k)), own, best)
        assert np.array_equal(q.argmax(1), want), k
    gap = own - best
    assert (own_ok & (gap > 2.5)).any() and (own_ok & (gap > 0) & (gap < 2.5)).any(), \
        "the prior changes some choices and not others"


@pytest.mark.parametrize("k", [0.0, 1.0])
def test_keep_winning_pursuit_lets_the_critic_override_pursuit_only_where_pursuit_loses(core, k):
    """With ``keep_winning_pursuit`` (and prior K: 1 is models/f16's), a critic
    preferring the maneuvers in library order flies what it flies without the rule where
    pursuit's choice is forbidden or chosen anyway, or where pursuit flown on from that
    choice by the centre aircraft does not capture (the Rust continuation), and pursuit's
    choice where it does, every other maneuver then reading ``SHIELDED_Q``."""
    rows = states(core, 300, seed=6)
    pursuit = pursuit_policy()
    plain = rolling_shield.shielded(torch, torch.jit.script(Prefers()), core, FIELDS, pursuit_prior=k)
    keep = rolling_shield.shielded(torch, torch.jit.script(Prefers()), core, FIELDS, pursuit_prior=k,
                                   keep_winning_pursuit=True)
    with torch.no_grad():
        q0 = plain(torch.from_numpy(rows)).numpy()
        q = keep(torch.from_numpy(rows)).numpy()
    kept = stood = 0
    for row, a, b in zip(rows, q0, q):
        own = pursuit.act(row, 0)
        best = int(a.argmax())
        override = best != own and a[own] != rolling_shield.SHIELDED_Q
        if override and pursuit_wins(core, row, own, "centre"):
            kept += 1
            assert b.argmax() == own and (b == rolling_shield.SHIELDED_Q).sum() == len(b) - 1
        else:
            stood += override
            assert np.array_equal(a, b)
    assert kept > 0 and stood > 0, "some overrides kept, some standing"


def test_a_policy_without_the_roll_fields_is_refused(core):
    with pytest.raises(ValueError, match="has no bank_rad, roll_rate_rad_s"):
        rolling_shield.build(torch, None, rolling_shield.constants(core), FIELDS[:5])


@pytest.mark.parametrize("args, says", [
    ((0.0, 0.0, 0.0, 0.0, 0.0, -1), "give a maneuver index in 0..5"),
    ((0.0, 0.0, 0.0, 0.0, 0.0, 5), "give a maneuver index in 0..5"),
    ((float("nan"), 0.0, 0.0, 0.0, 0.0, 0), "north = NaN: give a finite value"),
    ((0.0, 0.0, 0.0, 0.0, 0.0, 0, "fastest"), "aircraft = 'fastest': give 'slowest' or 'centre'"),
])
def test_the_continuation_refuses_bad_input(core, args, says):
    with pytest.raises(ValueError, match=says):
        core.pursuit_capture(*args)


def test_the_shield_refuses_a_task_its_continuation_does_not_fly():
    windy = _native.TaskCore(None, SIDE["config"], ["scenario.wind.enabled=true"])
    with pytest.raises(ValueError, match="calm air"):
        rolling_shield.constants(windy)


def test_a_task_without_roll_dynamics_has_no_lookahead():
    with pytest.raises(ValueError, match="scenario.roll.enabled"):
        _native.TaskCore().rolling_lookahead()


def ensemble(out, *flags, members=MEMBERS):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "ensemble.py"), *map(str, members),
                        *flags, "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def f16_ensembles(tmp_path_factory):
    """The ten shipped members' ensemble, plain and behind the shield with the pursuit
    prior (1) and the keep rule models/f16 has."""
    d = tmp_path_factory.mktemp("f16")
    return ensemble(d / "plain.pt"), ensemble(d / "shielded.pt", "--rolling-shield", "--pursuit-prior", "1",
                                              "--keep-winning-pursuit")


def fly(env, act, start):
    _, info = env.reset(options={"start": start})
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(act(info["raw_obs"], steps))
        steps += 1
        if terminated or truncated:
            return info["outcome"]


def test_behind_the_shield_the_f16_wins_wall_starts_pursuit_loses(f16_ensembles):
    """Evaluation seed 1's episodes 521 and 927 (docs/jsbsim.md): pursuit and the
    plain ensemble turn into the wall during the roll-in; behind the shield the
    ensemble does not. The shipped models/f16 is that shielded ensemble (the same
    Q-values on 300 wall states)."""
    plain_pt, shielded_pt = f16_ensembles
    side = json.loads(shielded_pt.with_suffix(".json").read_text())
    assert side["shield"]["kind"] == "rolling_walls"
    assert json.loads((F16 / "policy.json").read_text())["shield"] == side["shield"]
    cfg = type("Cfg", (), {"config_yaml": side["config"]})()
    env = UavRouteEnv(cfg)
    starts = env.episode_starts(1000, 1, "eval")
    pursuit = BaselinePolicy("pursuit", cfg)

    def greedy(path):
        m = torch.jit.load(str(path))
        return lambda raw, _: int(m(torch.from_numpy(np.asarray(raw, np.float32)[None]))[0].argmax())

    rows = torch.from_numpy(states(_native.TaskCore(None, SIDE["config"], []), 300, seed=7))
    with torch.no_grad():
        assert torch.equal(torch.jit.load(str(F16 / "policy.pt"))(rows), torch.jit.load(str(shielded_pt))(rows)), \
            "the shipped policy is the rebuilt one"
    plain, shielded, shipped = greedy(plain_pt), greedy(shielded_pt), greedy(F16 / "policy.pt")
    for j in (521, 927):
        assert fly(env, pursuit.act, starts[j]) == "left_area"
        assert fly(env, plain, starts[j]) == "left_area"
        assert fly(env, shielded, starts[j]) == "success"
        assert fly(env, shipped, starts[j]) == "success"


def test_ensemble_refuses_the_shield_without_roll_dynamics(tmp_path):
    default = ROOT / "models" / "default" / "policy.pt"
    twin = tmp_path / "twin.pt"
    shutil.copy(default, twin)
    shutil.copy(default.with_suffix(".json"), twin.with_suffix(".json"))
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "ensemble.py"), str(default), str(twin),
                        "--rolling-shield", "--out", str(tmp_path / "e.pt")], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--rolling-shield" in r.stderr and "scenario.roll" in r.stderr
    assert not (tmp_path / "e.pt").exists()


def test_one_policy_behind_the_shield_keeps_its_q_where_allowed(core, tmp_path):
    one = ensemble(tmp_path / "one.pt", "--rolling-shield", members=MEMBERS[:1])
    rows = torch.from_numpy(states(core, 200, seed=3))
    with torch.no_grad():
        q = torch.jit.load(str(one))(rows)
        plain = torch.jit.load(str(MEMBERS[0]))(rows)
    kept = q != rolling_shield.SHIELDED_Q
    assert (~kept).any() and kept.any()
    assert torch.equal(q[kept], plain[kept])


@pytest.mark.parametrize("flags, says", [
    (["--pursuit-prior", "1"], "--pursuit-prior needs --rolling-shield"),
    (["--rolling-shield", "--pursuit-prior", "-1"], "give a finite value >= 0"),
    (["--rolling-shield", "--pursuit-prior", "nan"], "give a finite value >= 0"),
    (["--keep-winning-pursuit"], "--keep-winning-pursuit needs --rolling-shield"),
])
def test_ensemble_refuses_a_bad_pursuit_prior(tmp_path, flags, says):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "ensemble.py"), *map(str, MEMBERS[:2]),
                        *flags, "--out", str(tmp_path / "e.pt")], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and says in r.stderr, r.stderr
    assert not (tmp_path / "e.pt").exists()


def test_the_shipped_f16_records_its_pursuit_prior_and_keep_rule():
    assert SIDE["shield"]["pursuit_prior"] == 1.0
    assert SIDE["shield"]["keep_winning_pursuit"] is True
    assert SIDE["shield"]["continuation_sample_s"] == rolling_shield.CONTINUATION_SAMPLE_S
