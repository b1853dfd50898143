#!/usr/bin/env python3
"""Fits a roll model to the JSBSim F-16 autopilot's bank step responses.

Records the bank φ(t) of uavroute.jsbsim's autopilot (fixed F-16, 15 000 ft, 200 m/s,
120 Hz) after maneuver changes of the default library (ny_max = 3): level → hard right,
hard left → hard right, level → slight left, and so on. Each record starts from a turn
held 6 s after a trim (steady), switches the maneuver at t = 0 and lasts --seconds.
It then fits, by least squares over all records at once, the first-order model with a
rate limit

    φ̇ = clamp((φ_c − φ) / τ, −p_max, p_max)

(φ_c: the bank the autopilot settles at for the new maneuver, its steady target; the
model is integrated from the record's φ(0) at the FDM's step). Prints the fit (τ, p_max,
RMS and largest error in degrees, overall and per record; the time each record takes to
come within 1° and 0.3° of φ_c), a YAML snippet, and writes everything as JSON to --out.

    .venv/bin/python scripts/fit_roll.py --out /tmp/roll_fit.json
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
SRC = HERE.parent / "crates" / "uavroute-py" / "python" / "uavroute" / "jsbsim"


def _load_jsbsim_package():
    """uavroute.jsbsim from this checkout's source tree (it needs neither the Rust
    extension nor the rest of uavroute, so no build is needed), else as installed."""
    if not (SRC / "__init__.py").exists():
        import uavroute.jsbsim as pkg
        return pkg
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "uavroute_jsbsim", SRC / "__init__.py", submodule_search_locations=[str(SRC)])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = pkg
    spec.loader.exec_module(pkg)
    return pkg


_pkg = _load_jsbsim_package()
aircraft, autopilot = _pkg.aircraft, _pkg.autopilot

NY_MAX = 3.0
HARD = math.acos(1.0 / NY_MAX)
SLIGHT = math.atan(0.5 * math.sqrt(NY_MAX**2 - 1.0))
MANEUVERS = {"level": 0.0, "hard_right": HARD, "hard_left": -HARD, "slight_right": SLIGHT, "slight_left": -SLIGHT}

STEPS = (
    ("level", "hard_right"),
    ("level", "slight_left"),
    ("hard_left", "hard_right"),
    ("hard_right", "level"),
    ("slight_right", "hard_left"),
    ("slight_left", "slight_right"),
    ("hard_right", "slight_right"),
    ("level", "hard_left"),
)


def record(root, name, start: str, end: str, seconds: float, settle: float = 6.0, gains=None):
    """(t, φ, φ_c, dt) of one step response: φ in rad at every frame from the switch."""
    fdm = aircraft.trimmed_fdm(root, name)
    ap = autopilot.Autopilot(fdm, gains)
    if MANEUVERS[start] != 0.0:
        autopilot.fly_maneuver(fdm, ap, MANEUVERS[start], settle)
    ap.command_maneuver(MANEUVERS[end])
    dt = fdm.get_delta_t()
    n = int(round(seconds / dt))
    phi = np.empty(n + 1)
    phi[0] = fdm["attitude/phi-rad"]
    for k in range(1, n + 1):
        ap.step(fdm)
        phi[k] = fdm["attitude/phi-rad"]
    # The target the autopilot holds at the end: the steady bank of the new maneuver.
    return np.arange(n + 1) * dt, phi, ap.bank_target_now, dt


def simulate(phi0: np.ndarray, target: np.ndarray, n: int, dt: float, tau: np.ndarray, pmax: np.ndarray,
             delay_frames: int = 0):
    """The model on every (record, parameter) pair: phi0/target [R], tau/pmax [P] →
    φ [n+1, R, P], forward Euler at dt (the FDM's step). With ``delay_frames`` the new
    target takes effect that many frames after the switch (the old bank is held till then)."""
    phi = np.empty((n + 1, phi0.size, tau.size))
    phi[0] = phi0[:, None]
    inv_tau = 1.0 / tau[None, :]
    lo, hi = -pmax[None, :], pmax[None, :]
    old, new = phi0[:, None], target[:, None]
    for k in range(n):
        tgt = new if k >= delay_frames else old
        phi[k + 1] = phi[k] + np.clip((tgt - phi[k]) * inv_tau, lo, hi) * dt
    return phi


def fit(records, dt, delay_frames: int = 0):
    """Least squares over (τ, p_max) by coarse-to-fine grids; returns (τ, p_max, sse)."""
    meas = np.stack([r[1] for r in records], axis=1)  # [n+1, R]
    phi0 = meas[0]
    target = np.array([r[2] for r in records])
    n = meas.shape[0] - 1

    def sse(tau, pmax):
        sim = simulate(phi0, target, n, dt, tau, pmax, delay_frames)
        return ((sim - meas[:, :, None]) ** 2).sum(axis=(0, 1))

    tau_lo, tau_hi = 0.02, 1.5
    p_lo, p_hi = math.radians(20.0), math.radians(300.0)
    best = None
    for _ in range(5):
        taus = np.linspace(tau_lo, tau_hi, 25)
        ps = np.linspace(p_lo, p_hi, 25)
        tt, pp = (a.ravel() for a in np.meshgrid(taus, ps, indexing="ij"))
        err = sse(tt, pp)
        i = int(np.argmin(err))
        best = (float(tt[i]), float(pp[i]), float(err[i]))
        dtau, dp = (tau_hi - tau_lo) / 24 * 2, (p_hi - p_lo) / 24 * 2
        tau_lo, tau_hi = max(0.005, best[0] - dtau), best[0] + dtau
        p_lo, p_hi = max(1e-3, best[1] - dp), best[1] + dp
    return best


def errors(records, dt, tau, pmax, delay_frames=0):
    """Model − measurement in degrees, [n+1, R]."""
    meas = np.stack([r[1] for r in records], axis=1)
    target = np.array([r[2] for r in records])
    sim = simulate(meas[0], target, meas.shape[0] - 1, dt, np.array([tau]), np.array([pmax]), delay_frames)
    return np.degrees(sim[:, :, 0] - meas)


def settle_time(t, phi, target, tol):
    bad = np.nonzero(np.abs(phi - target) > tol)[0]
    return float(t[bad[-1] + 1]) if bad.size and bad[-1] + 1 < t.size else (0.0 if not bad.size else float("nan"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=pathlib.Path, help="write the fit and the records' metrics as JSON here")
    ap.add_argument("--seconds", type=float, default=4.0, help="length of each record after the switch (s)")
    ap.add_argument("--max-delay", type=float, default=0.3,
                    help="largest delay tried by the fit with a delay (s, in steps of 2 frames)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    root, name = aircraft.prepare_f16()
    records = []
    for start, end in STEPS:
        t, phi, target, dt = record(root, name, start, end, args.seconds)
        records.append((t, phi, target, f"{start}->{end}"))
    t_rec = time.perf_counter() - t0
    tau, pmax, _ = fit(records, dt)
    err = errors(records, dt, tau, pmax)
    # The same model behind a pure delay (not asked for by the rate-limited first-order
    # model, reported to show how much of the misfit is the roll's build-up time).
    best_d = None
    for d in range(0, int(round(args.max_delay / dt)) + 1, 2):  # every 2 frames
        t_d, p_d, sse_d = fit(records, dt, d)
        if best_d is None or sse_d < best_d[3]:
            best_d = (d, t_d, p_d, sse_d)
    d_frames, tau_d, pmax_d, _ = best_d
    err_d = errors(records, dt, tau_d, pmax_d, d_frames)
    per = []
    for j, (t, phi, tgt, label) in enumerate(records):
        per.append({
            "step": label,
            "from_deg": math.degrees(phi[0]),
            "target_deg": math.degrees(tgt),
            "settle_1deg_s": settle_time(t, phi, tgt, math.radians(1.0)),
            "settle_0.3deg_s": settle_time(t, phi, tgt, math.radians(0.3)),
            "overshoot_deg": float(np.max(np.sign(tgt - phi[0]) * np.degrees(phi - tgt))),
            "peak_rate_deg_s": float(np.max(np.abs(np.degrees(np.diff(phi) / dt)))),
            "rms_err_deg": float(np.sqrt(np.mean(err[:, j] ** 2))),
            "max_err_deg": float(np.max(np.abs(err[:, j]))),
        })
    result = {
        "model": "phi_dot = clamp((phi_c - phi) / tau, -p_max, p_max)",
        "tau_s": tau,
        "p_max_rad_s": pmax,
        "p_max_deg_s": math.degrees(pmax),
        "rms_err_deg": float(np.sqrt(np.mean(err**2))),
        "max_err_deg": float(np.max(np.abs(err))),
        "with_delay": {
            "model": "phi_dot = clamp((phi_c(t - delay) - phi) / tau, -p_max, p_max)",
            "delay_s": d_frames * dt,
            "tau_s": tau_d,
            "p_max_rad_s": pmax_d,
            "p_max_deg_s": math.degrees(pmax_d),
            "rms_err_deg": float(np.sqrt(np.mean(err_d**2))),
            "max_err_deg": float(np.max(np.abs(err_d))),
        },
        "dt_s": dt,
        "record_seconds": args.seconds,
        "records": per,
        "wall_s": time.perf_counter() - t0,
        "record_wall_s": t_rec,
    }
    for r in per:
        print(f"{r['step']:>28}: {r['from_deg']:+7.2f}° → {r['target_deg']:+7.2f}°  within 1° after "
              f"{r['settle_1deg_s']:.2f} s, 0.3° after {r['settle_0.3deg_s']:.2f} s, overshoot "
              f"{r['overshoot_deg']:.2f}°, peak {r['peak_rate_deg_s']:.0f} °/s; fit RMS "
              f"{r['rms_err_deg']:.2f}°, max {r['max_err_deg']:.2f}°")
    print(f"fit: tau = {tau:.4f} s, p_max = {math.degrees(pmax):.2f} °/s; RMS error "
          f"{result['rms_err_deg']:.3f}°, max {result['max_err_deg']:.3f}° ({len(per)} records, "
          f"{result['wall_s']:.1f} s)")
    wd = result["with_delay"]
    print(f"with a delay: delay = {wd['delay_s']:.3f} s, tau = {tau_d:.4f} s, p_max = "
          f"{wd['p_max_deg_s']:.2f} °/s; RMS error {wd['rms_err_deg']:.3f}°, max {wd['max_err_deg']:.3f}°")
    print("# YAML (JSBSim F-16 autopilot, 120 Hz, fit by scripts/fit_roll.py)")
    print("roll:")
    print(f"  tau: {tau:.4f}            # s")
    print(f"  p_max_deg: {math.degrees(pmax):.2f}       # deg/s")
    print(f"  # fit RMS {result['rms_err_deg']:.3f} deg, max {result['max_err_deg']:.3f} deg")
    print(f"  # behind a delay of {wd['delay_s']:.3f} s: tau {tau_d:.4f} s, p_max_deg {wd['p_max_deg_s']:.2f}, "
          f"RMS {wd['rms_err_deg']:.3f} deg, max {wd['max_err_deg']:.3f} deg")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
