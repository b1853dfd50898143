"""uavroute.jsbsim: the fixed F-16 and the autopilot that flies the maneuver library on it
(SPEC §12.2). Each of the five maneuvers held 60 s from trim (turn rate, altitude,
airspeed), a fixed sequence of decisions against the point mass's closed-form arcs,
the task frame's conventions, and the two FCS fixes. Needs jsbsim (skipped without it);
loads the subpackage from the source tree, so no build of the Rust module is needed."""
import math
import pathlib

import numpy as np
import pytest

jsbsim = pytest.importorskip("jsbsim")

ROOT = pathlib.Path(__file__).resolve().parents[2]
SRC = ROOT / "crates" / "uavroute-py" / "python" / "uavroute" / "jsbsim"


import uavroute.jsbsim as J  # noqa: E402  (installed by scripts/setup.sh, rebuilt when its sources change)
G = 9.81
V0 = 200.0
NY_MAX = 3.0
HARD = math.acos(1.0 / NY_MAX)
SLIGHT = math.atan(0.5 * math.sqrt(NY_MAX**2 - 1.0))
# The default library, in action order: level, hard right, hard left, slight right, slight left.
LIBRARY = [0.0, HARD, -HARD, SLIGHT, -SLIGHT]


@pytest.fixture(scope="module")
def f16():
    return J.prepare_f16()


def point_mass_step(x, z, psi, gamma, dt, v=V0):
    """Closed-form arc of dx/dt = v cos ψ, dz/dt = −v sin ψ, dψ/dt = ω = −g tanγ / v."""
    w = -G * math.tan(gamma) / v
    if w == 0.0:
        return x + v * dt * math.cos(psi), z - v * dt * math.sin(psi), psi
    return (x + v / w * (math.sin(psi + w * dt) - math.sin(psi)),
            z + v / w * (math.cos(psi + w * dt) - math.cos(psi)),
            psi + w * dt)


def test_library_values():
    assert math.degrees(HARD) == pytest.approx(70.5288, abs=1e-4)
    assert math.degrees(SLIGHT) == pytest.approx(54.7356, abs=1e-4)
    assert G * math.tan(HARD) / V0 == pytest.approx(0.13873, abs=1e-5)
    assert math.tan(SLIGHT) == pytest.approx(0.5 * math.tan(HARD))


def test_point_mass_arc_matches_integration():
    x, z, psi = 100.0, -50.0, 0.4
    xe, ze, pe = point_mass_step(x, z, psi, HARD, 1.0)
    n = 10000
    dt = 1.0 / n
    w = -G * math.tan(HARD) / V0
    for _ in range(n):  # midpoint rule
        pm = psi + 0.5 * w * dt
        x += V0 * math.cos(pm) * dt
        z -= V0 * math.sin(pm) * dt
        psi += w * dt
    assert (xe, ze, pe) == pytest.approx((x, z, psi), abs=1e-6)
    # A right turn from North curves East (+z), and ψ decreases.
    x1, z1, p1 = point_mass_step(0.0, 0.0, 0.0, HARD, 5.0)
    assert z1 > 0 and p1 < 0


def test_fixed_copy_is_generated_idempotently(tmp_path, f16):
    root, name = J.prepare_f16(tmp_path / "f16")
    xml = pathlib.Path(root, "aircraft", name, f"{name}.xml").read_text()
    assert "Modified by uavroute" in xml
    assert "<input>-fcs/left-flaperon-norm</input>" in xml
    pid = xml[xml.index('<pid name="fcs/yaw-load-pid">'):]
    assert "<output>fcs/rudder-pos-norm</output>" not in pid[:pid.index("</pid>")]
    assert pathlib.Path(root, "LICENSE-JSBSim").read_text().startswith(
        pathlib.Path(SRC, "LICENSE-JSBSim").read_text()[:200])
    assert "LESSER GENERAL PUBLIC LICENSE" in (SRC / "LICENSE-JSBSim").read_text()
    mtimes = {p: p.stat().st_mtime_ns for p in pathlib.Path(root).rglob("*") if p.is_file()}
    assert J.prepare_f16(tmp_path / "f16") == (root, name)
    assert {p: p.stat().st_mtime_ns for p in pathlib.Path(root).rglob("*") if p.is_file()} == mtimes
    assert not list(pathlib.Path(root).rglob("*.tmp"))
    # The default location is reused too.
    assert J.prepare_f16() == f16


def _stick(fdm, prop, value, frames):
    lo, hi = math.inf, -math.inf
    for _ in range(frames):
        fdm[prop] = value
        fdm.run()
        nz = fdm["accelerations/Nz"]
        lo, hi = min(lo, nz), max(hi, nz)
    return lo, hi


def test_fcs_fixes(f16):
    stock = (jsbsim.get_default_root_dir(), "f16")
    # Full right stick for 0.5 s: the stock F-16's flaperons act as a flap (≈ −1.1 g).
    lo_stock, _ = _stick(J.trimmed_fdm(*stock), "fcs/aileron-cmd-norm", 1.0, 60)
    _, hi_stock = _stick(J.trimmed_fdm(*stock), "fcs/aileron-cmd-norm", -1.0, 60)
    lo_fixed, hi_fixed = _stick(J.trimmed_fdm(*f16), "fcs/aileron-cmd-norm", 1.0, 60)
    assert lo_stock < 0.0 and hi_stock > 2.5
    assert 0.7 < lo_fixed and hi_fixed < 1.05
    # Full rudder for 1 s: the stock damper pins the rudder near 0.1.
    fdm = J.trimmed_fdm(*stock)
    _stick(fdm, "fcs/rudder-cmd-norm", 1.0, 120)
    assert fdm["fcs/rudder-pos-norm"] < 0.15
    fdm = J.trimmed_fdm(*f16)
    _stick(fdm, "fcs/rudder-cmd-norm", 1.0, 120)
    assert fdm["fcs/rudder-pos-norm"] > 0.5


def test_trim_and_task_frame(f16):
    psi0 = math.radians(100.0)  # task heading: 100° from North towards West (bearing 260°)
    fdm = J.trimmed_fdm(*f16, heading=psi0, north_m=1500.0, east_m=-2500.0)
    assert fdm["attitude/psi-deg"] == pytest.approx(260.0, abs=1e-6)
    s = J.FlightState.read(fdm)
    assert (s.north_m, s.east_m) == pytest.approx((1500.0, -2500.0), abs=0.01)
    assert s.tas_mps == pytest.approx(200.0, abs=0.01)
    assert s.altitude_m == pytest.approx(15000 * 0.3048, abs=0.01)
    assert s.heading == pytest.approx(psi0, abs=1e-6) and s.body_heading == pytest.approx(psi0, abs=1e-6)
    assert 0.36 < s.throttle < 0.37 and math.degrees(s.alpha) == pytest.approx(1.7, abs=0.1)
    ap = J.Autopilot(fdm)
    s1 = J.fly_maneuver(fdm, ap, 0.0, 1.0)[-1]
    x, z, _ = point_mass_step(1500.0, -2500.0, psi0, 0.0, 1.0)
    assert (s1.north_m, s1.east_m) == pytest.approx((x, z), abs=0.5)
    # JSBSim's own displacement from the start agrees (North-East-Up, feet).
    assert s1.north_m - 1500.0 == pytest.approx(fdm["position/from-start-neu-n-ft"] * 0.3048, abs=0.5)
    assert s1.east_m + 2500.0 == pytest.approx(fdm["position/from-start-neu-e-ft"] * 0.3048, abs=0.5)
    # A right turn: bank > 0, ψ decreasing.
    s2 = J.fly_maneuver(fdm, ap, HARD, 3.0)[-1]
    assert s2.bank > math.radians(60) and s2.turn_rate < -0.1 and s2.body_turn_rate < -0.1
    assert (s2.heading - psi0 + math.pi) % (2 * math.pi) - math.pi < -0.2


@pytest.mark.parametrize("action", range(5), ids=["level", "hard_right", "hard_left", "slight_right", "slight_left"])
def test_maneuver_held_for_60_s(f16, action):
    gamma = LIBRARY[action]
    fdm = J.trimmed_fdm(*f16, heading=0.7)
    h0 = J.FlightState.read(fdm).altitude_m
    ap = J.Autopilot(fdm)
    states = J.fly_maneuver(fdm, ap, gamma, 60.0, record_every=12)
    t = np.array([s.t for s in states])
    psi = np.unwrap([s.heading for s in states])
    h = np.array([s.altitude_m for s in states]) - h0
    v = np.array([s.tas_mps for s in states])
    late = t >= 5.0
    rate = np.polyfit(t[late], psi[late], 1)[0]
    want = -G * math.tan(gamma) / V0
    if gamma == 0.0:
        assert abs(rate) < 1e-4
        assert np.ptp(psi) < math.radians(0.1)
    else:
        assert rate == pytest.approx(want, rel=0.005), (rate, want)
        assert np.all(np.abs(np.array([s.bank for s in states])[late] - gamma) < math.radians(1.0))
        assert np.all(np.abs([s.beta for s in states if s.t >= 5.0]) < math.radians(0.5))
    assert np.all(np.abs(h) <= 10.0), (h.min(), h.max())
    assert np.all(np.abs(v - V0) <= 3.0), (v.min(), v.max())


def test_decisions_follow_the_point_mass(f16):
    actions = [1, 1, 0, 2, 2, 2, 0, 3, 4, 0]
    x, z, psi = 3000.0, -2000.0, 2.0
    fdm = J.trimmed_fdm(*f16, heading=psi, north_m=x, east_m=z)
    ap = J.Autopilot(fdm)
    worst = 0.0
    for k, a in enumerate(actions):
        s = J.fly_maneuver(fdm, ap, LIBRARY[a], 1.0)[-1]
        x, z, psi = point_mass_step(x, z, psi, LIBRARY[a], 1.0)
        d = math.hypot(s.north_m - x, s.east_m - z)
        worst = max(worst, d)
        assert d < 200.0, f"decision {k + 1}: {d:.1f} m from the point mass"
        assert s.t == pytest.approx(k + 1.0, abs=1e-9)
    assert worst > 0.0
