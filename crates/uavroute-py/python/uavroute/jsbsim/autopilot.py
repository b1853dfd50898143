"""Inner-loop autopilot flying the project's level maneuvers on JSBSim's F-16.

The decision layer (the policy, every Ts = 1 s) picks a maneuver of the point-mass
library: level or a coordinated turn at bank γ. The point mass turns at
ψ̇ = −g·tanγ / v0 (task convention: ψ from North, positive towards West; γ > 0 is a
right turn, ψ̇ < 0). This module makes the F-16 (:mod:`uavroute.jsbsim.aircraft`) fly
that: it holds the turn rate, the altitude and the true airspeed, and keeps the turn
coordinated, at the FDM's rate (120 Hz by default).

The F-16's fly-by-wire is the plant. Its stick inputs are already closed loops:
``fcs/aileron-cmd-norm`` commands a roll rate (≈ 2.69 rad/s per unit at Mach 0.62,
saturating near 100 °/s, with a lag of ≈ 0.14 s), ``fcs/elevator-cmd-norm`` a blend of
load factor and pitch rate (positive: nose down; ≈ 6 g per unit, lagging ≈ 0.6 s),
``fcs/throttle-cmd-norm`` is doubled into the engine's throttle (military power at
0.5), and ``fcs/rudder-cmd-norm`` adds to a yaw damper (gain 0.1055 on 100·r) that
opposes any yaw rate, a turn's included. The cascade (gains in :class:`Gains`):

* **Bank** — roll-rate command ``p_c = clamp(k_phi·(e − roll_lead·p) + k_phi_i·∫e, ±p_max)``,
  e = φ_c − φ, sent as ``aileron = p_c / roll_rate_per_unit``. The lead on p cancels the
  FCS's roll lag (no overshoot at k_phi = 8/s); the integral (within ``phi_i_band``)
  removes the small steady error of a turn (its body roll rate is −ψ̇·sinθ, not 0).
* **Turn rate** — :meth:`Autopilot.command_turn_rate` (what :meth:`~Autopilot.command_maneuver`
  uses) sets φ_c every frame from the wanted ground-track rate ω at the actual TAS V: the
  velocity bank μ with tanμ = |ω|·V/g_eff, converted to the Euler bank the roll loop holds
  (sin φ = sin μ / cos θ, exact at zero sideslip in level flight, where the nose rides α
  above the velocity). g_eff is the vertical specific force of level flight (gravity less
  the Earth's centrifugal terms, ≈ 0.995 g at 15 000 ft) with the Eötvös term for the
  East velocity. A slow integral of the measured rate's relative error (``k_w_i``, only
  while bank and load factor have settled) trims the rest (≈ 0.1 %).
* **Altitude** — wanted vertical acceleration ``a = k_h·(h_c − h) − k_hd·ḣ + k_hi·∫(h_c − h)``,
  load factor ``n_c = (g_eff + a)/g0 / cos φ · (1 + n_lead·tanφ·p)`` (the 1/cos φ
  feed-forward keeps the lift's vertical part at 1 g in a bank; the lead is its rate of
  change, against the FCS's lag), and ``elevator = −(k_n_ff·(n_c − 1) + k_n·(n_c − n_z)
  + k_n_i·∫(n_c − n_z))`` on top of the trim's elevator trim.
* **Speed** — ``throttle = thr_trim + k_thr_n2·(n_z² − 1) + k_v·(V_c − V) + k_v_i·∫(V_c − V)``:
  the n² term feeds forward the induced drag of the turn (trim ≈ 0.365 at 1 g, ≈ 0.48
  at 3 g).
* **Coordination** — the rudder cancels the damper's response (``damper_kp`` on
  ``damper_rate_gain``·r, divided by 1 + damper_kp because the damper also sees the
  rudder command) to the yaw rate a coordinated maneuver needs, r = (g/V)·sinφ·cosθ for
  the turn at the current bank plus p·tanα for rolling about the velocity vector rather
  than the body axis (which turns α into sideslip); the damper still damps everything
  else, and a PI loop drives the sideslip to zero.

Measured (fixed F-16, 15 000 ft, 200 m/s, 120 Hz): every maneuver of the default library
holds the point mass's turn rate to < 0.05 %, the altitude to < 1 m and the speed to
< 0.1 m/s over 60 s, sideslip < 0.5° in the roll-in; level → hard turn is within 1° of
the bank in ≈ 1.2 s, hard left → hard right in ≈ 1.8 s (scripts/fit_roll.py).

:class:`FlightState` reads the aircraft's state in the task frame, and
:func:`fly_maneuver` flies a point-mass maneuver for a while.

Only ``math`` and the FDM object are used here: no torch, no Rust extension.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .aircraft import FT, REF_LAT_PROP, REF_LON_PROP, SPEED_MPS, latlon_to_offset

G = 9.81
"""The point mass's gravity (m/s²), as the Rust simulator uses."""

_G0 = 9.80665  # JSBSim's normalisation of load factors
_OMEGA_EARTH = 7.292115e-5  # rad/s, JSBSim's (WGS-84) Earth rotation rate


@dataclass(frozen=True)
class Gains:
    """Autopilot gains (SI units, radians). Tuned on the fixed F-16 at 15 000 ft,
    200 m/s TAS, 120 Hz (see scripts/fit_roll.py for the resulting roll response)."""

    # Bank → roll-rate command.
    k_phi: float = 8.0
    """Roll-rate command per bank error (1/s)."""
    roll_lead: float = 0.10
    """Lead on the bank (s): the error is φ_c − φ − roll_lead·p (≈ the FCS roll lag)."""
    k_phi_i: float = 2.0
    """Roll-rate command per integrated bank error (1/s²)."""
    phi_i_band: float = math.radians(2.0)
    """The bank integral runs only while |bank error| is below this (rad)."""
    p_max: float = math.radians(110.0)
    """Largest commanded roll rate (rad/s); the FCS saturates near 100 °/s."""
    roll_rate_per_unit: float = 2.69
    """Roll rate per unit ``fcs/aileron-cmd-norm`` of the F-16's roll-rate loop (rad/s)."""

    # Turn rate → bank trim.
    k_w_i: float = 0.1
    """Rate (1/s) at which the relative error of the measured ground-track turn rate trims
    the rate the bank is computed for."""
    w_i_band: float = math.radians(1.0)
    """The turn-rate trim runs only while |bank error| is below this (rad)."""
    w_i_n_band: float = 0.02
    """… and while |load-factor error| is below this (g): not while the lift builds up."""
    rate_trim_max: float = 0.05
    """Largest relative turn-rate trim."""

    # Altitude → vertical acceleration → load factor → elevator.
    k_h: float = 0.25
    """Vertical acceleration per altitude error (1/s²)."""
    k_hd: float = 1.0
    """Vertical acceleration per climb rate (1/s)."""
    k_hi: float = 0.01
    """Vertical acceleration per integrated altitude error (1/s³)."""
    a_max: float = 0.5 * G
    """Limit on the altitude loop's vertical acceleration (m/s²)."""
    n_lead: float = 0.2
    """Lead (s) on the 1/cos φ feed-forward: n_c is scaled by 1 + n_lead·tanφ·p."""
    k_n_ff: float = 0.16
    """Elevator per unit load-factor command above 1 g (feed-forward)."""
    k_n: float = 0.30
    """Elevator per unit load-factor error."""
    k_n_i: float = 0.1
    """Elevator per integrated load-factor error (1/s)."""
    n_max: float = 6.0
    """Largest load-factor command (g)."""

    # Speed → throttle.
    k_thr_n2: float = 0.0144
    """Throttle per (n_z² − 1): the induced drag of a turn, fed forward."""
    k_v: float = 0.05
    """Throttle per m/s of airspeed error."""
    k_v_i: float = 0.01
    """Throttle per m of integrated airspeed error (1/s)."""

    # Coordination → rudder.
    damper_kp: float = 0.1055
    """Proportional gain of the F-16's yaw damper ``fcs/yaw-load-pid``."""
    damper_rate_gain: float = 100.0
    """The damper's yaw-rate gain ``fcs/yaw-rate-norm`` / r (100 above 150 ft/s)."""
    k_r_alpha: float = 1.0
    """Share of the yaw rate p·tanα of a roll about the velocity (not the body axis) that
    the damper cancellation allows (0: roll about the body axis, which turns α into β)."""
    k_beta: float = 8.0
    """Rudder per rad of sideslip."""
    k_beta_i: float = 4.0
    """Rudder per rad·s of integrated sideslip."""


_READ = {
    "phi": "attitude/phi-rad",
    "theta": "attitude/theta-rad",
    "p": "velocities/p-rad_sec",
    "h": "position/h-sl-ft",
    "hdot": "velocities/h-dot-fps",
    "vt": "velocities/vt-fps",
    "nz": "accelerations/Nz",
    "beta": "aero/beta-rad",
    "alpha": "aero/alpha-rad",
    "v_north": "velocities/v-north-fps",
    "v_east": "velocities/v-east-fps",
    "dt": "simulation/dt",
}
_WRITE = {
    "aileron": "fcs/aileron-cmd-norm",
    "elevator": "fcs/elevator-cmd-norm",
    "rudder": "fcs/rudder-cmd-norm",
    "throttle": "fcs/throttle-cmd-norm",
}


class Autopilot:
    """Bank (or turn-rate), altitude, airspeed and coordination hold for the F-16.

    ``Autopilot(fdm)`` holds the FDM's current altitude, ``speed_mps`` (default
    200 m/s) and wings level, from the throttle the FDM has now (the trim's); call it on a
    freshly trimmed FDM. Then, per frame, :meth:`step` (controls, then ``fdm.run()``).
    """

    def __init__(self, fdm, gains: Gains | None = None, *, speed_mps: float = SPEED_MPS,
                 altitude_m: float | None = None):
        self.gains = gains or Gains()
        self._bind(fdm)
        self.speed_mps = speed_mps
        self.altitude_m = self._r["h"].get_double_value() * FT if altitude_m is None else altitude_m
        self.thr_trim = self._w["throttle"].get_double_value()
        # g_eff: the vertical specific force of level flight, gravity less the centrifugal
        # terms of the Earth's rotation and curvature (≈ 0.9954 g0 at the equator and
        # 15 000 ft, flying North), read from a trimmed wings-level FDM (g otherwise), and
        # corrected every frame for the East velocity's change from the trim's: flying
        # East lightens the aircraft (Eötvös, 2Ω·v_east·cos lat: ±0.3 % of g at 200 m/s).
        nz = self._r["nz"].get_double_value()
        phi = self._r["phi"].get_double_value()
        self.g_eff0 = nz * _G0 if abs(phi) < 0.02 and abs(nz - 1.0) < 0.02 else G
        self._v_east0 = self._r["v_east"].get_double_value() * FT
        self._eotvos = 2.0 * _OMEGA_EARTH * math.cos(fdm["position/lat-geod-rad"])
        self.g_eff = self.g_eff0
        self.turn_rate_ff = 0.0
        self.bank_target_now = 0.0
        self.bank_cmd = 0.0
        self.turn_rate_cmd: float | None = None
        self.reset_integrators()

    # -- commands ------------------------------------------------------------------
    def command(self, bank_rad: float) -> None:
        """Hold the Euler bank ``bank_rad`` (task sign: > 0 right wing down, right turn)."""
        self.turn_rate_cmd = None
        self.bank_cmd = float(bank_rad)

    def command_turn_rate(self, psi_dot: float) -> None:
        """Hold the ground-track turn rate ``psi_dot`` (rad/s, task sign: < 0 right turn);
        the bank is recomputed every frame from the actual airspeed."""
        self.turn_rate_cmd = float(psi_dot)

    def command_maneuver(self, gamma: float, v0: float = SPEED_MPS) -> None:
        """Fly the point-mass maneuver of bank ``gamma`` at speed ``v0``: hold its turn
        rate ψ̇ = −g·tanγ/v0 (``gamma`` 0: wings level)."""
        if gamma == 0.0:
            self.command(0.0)
        else:
            self.command_turn_rate(-G * math.tan(gamma) / v0)

    def hold_altitude(self, altitude_m: float) -> None:
        self.altitude_m = float(altitude_m)

    def hold_speed(self, speed_mps: float) -> None:
        self.speed_mps = float(speed_mps)

    def reset_integrators(self) -> None:
        """Zeroes every integrator and the turn-rate trim."""
        self._track = None
        self.rate_trim = 0.0
        self._n_err = 0.0
        self.i_phi = 0.0
        self.i_h = 0.0
        self.i_n = 0.0
        self.i_v = 0.0
        self.i_beta = 0.0

    # -- the loop ------------------------------------------------------------------
    def _bind(self, fdm) -> None:
        pm = fdm.get_property_manager()
        self._fdm = fdm
        self._r = {k: pm.get_node(p) for k, p in _READ.items()}
        self._w = {k: pm.get_node(p) for k, p in _WRITE.items()}
        missing = [_READ[k] for k, n in self._r.items() if n is None]
        missing += [_WRITE[k] for k, n in self._w.items() if n is None]
        if missing:
            raise RuntimeError(f"FDM lacks properties {missing}: not the F-16?")
        self._rv = tuple(self._r[k].get_double_value for k in _READ)
        self._wv = tuple(self._w[k].set_double_value for k in _WRITE)

    def _feedforward(self, vt_mps: float, theta: float) -> tuple[float, float]:
        """(Euler bank to hold, ground-track turn rate it should give), before the trim."""
        if self.turn_rate_cmd is None:
            return self.bank_cmd, -self.g_eff * math.tan(self.bank_cmd) / max(vt_mps, 1.0)
        w = self.turn_rate_cmd * (1.0 + self.rate_trim)
        tan_mu = -w * vt_mps / self.g_eff
        sin_mu = tan_mu / math.sqrt(1.0 + tan_mu * tan_mu)
        return math.asin(max(-1.0, min(1.0, sin_mu / math.cos(theta)))), w

    def update(self, fdm=None) -> None:
        """Computes and writes the four controls from the FDM's current state."""
        if fdm is not None and fdm is not self._fdm:
            raise ValueError("this Autopilot was made for another FDM (make one per FDM and trim)")
        g = self.gains
        r = self._rv
        phi, theta, p, h_ft, hdot_fps = r[0](), r[1](), r[2](), r[3](), r[4]()
        vt, nz, beta, alpha = r[5]() * FT, r[6](), r[7](), r[8]()
        vn, ve, dt = r[9](), r[10](), r[11]()
        g_eff = self.g_eff = self.g_eff0 - self._eotvos * (ve * FT - self._v_east0)
        track = math.atan2(-ve, vn)
        w_meas = None if self._track is None else (
            ((track - self._track + math.pi) % (2.0 * math.pi) - math.pi) / dt)
        self._track = track

        # Bank (from the turn rate) → roll rate.
        phi_c, w_ff = self._feedforward(vt, theta)
        self.bank_target_now = phi_c
        self.turn_rate_ff = w_ff
        e = phi_c - phi
        if -g.phi_i_band < e < g.phi_i_band:
            self.i_phi += e * dt
            w_c = self.turn_rate_cmd
            if (w_c is not None and w_meas is not None and abs(w_c) > 1e-3
                    and abs(e) < g.w_i_band and abs(self._n_err) < g.w_i_n_band):
                # Turn-rate trim: the relative error of the measured ground-track rate
                # scales the rate the bank is computed for (the model's errors are nearly
                # proportional to the rate, so the trim carries over between turns).
                t = self.rate_trim + g.k_w_i * (w_c - w_meas) / w_c * dt
                self.rate_trim = g.rate_trim_max if t > g.rate_trim_max else (
                    -g.rate_trim_max if t < -g.rate_trim_max else t)
        else:
            self.i_phi = 0.0
        # PD on the bank (the lead cancels the lag of the FCS's roll-rate loop).
        p_c = g.k_phi * (e - g.roll_lead * p) + g.k_phi_i * self.i_phi
        p_c = g.p_max if p_c > g.p_max else (-g.p_max if p_c < -g.p_max else p_c)
        aileron = p_c / g.roll_rate_per_unit

        # Altitude → load factor → elevator.
        eh = self.altitude_m - h_ft * FT
        self.i_h += eh * dt
        a = g.k_h * eh - g.k_hd * hdot_fps * FT + g.k_hi * self.i_h
        a = g.a_max if a > g.a_max else (-g.a_max if a < -g.a_max else a)
        cphi = math.cos(phi)
        cphi = 0.2 if cphi < 0.2 else cphi
        # 1/cos φ feed-forward, with a lead on its rate of change (the FCS lags in n):
        # d(1/cosφ)/dt = tanφ/cosφ·φ̇.
        n_c = (g_eff + a) / _G0 / cphi * (1.0 + g.n_lead * math.tan(phi) * p)
        n_c = g.n_max if n_c > g.n_max else n_c
        en = self._n_err = n_c - nz
        self.i_n += en * dt
        elevator = -(g.k_n_ff * (n_c - 1.0) + g.k_n * en + g.k_n_i * self.i_n)

        # Speed → throttle.
        ev = self.speed_mps - vt
        self.i_v += ev * dt
        thr = self.thr_trim + g.k_thr_n2 * (nz * nz - 1.0) + g.k_v * ev + g.k_v_i * self.i_v

        # Coordination → rudder. The damper sees damper_rate_gain·r. Cancel its response
        # to the body yaw rate that a coordinated turn at the current bank has,
        # r = ψ̇_jsb·cosθ·cosφ = (g/V)·sinφ·cosθ (ψ̇_jsb = −ψ̇ = g·tanφ/V), plus p·tanα
        # of a roll about the velocity vector (a roll about the body axis turns α into
        # β), so that it damps only the deviations; a PI loop nulls the sideslip.
        self.i_beta += beta * dt
        r_turn = g_eff / (vt if vt > 1.0 else 1.0) * math.sin(phi) * math.cos(theta) + g.k_r_alpha * p * math.tan(alpha)
        rudder = (-g.damper_kp / (1.0 + g.damper_kp) * g.damper_rate_gain * r_turn
                  - g.k_beta * beta - g.k_beta_i * self.i_beta)

        wa, we, wr, wt = self._wv
        wa(1.0 if aileron > 1.0 else (-1.0 if aileron < -1.0 else aileron))
        we(1.0 if elevator > 1.0 else (-1.0 if elevator < -1.0 else elevator))
        wr(1.0 if rudder > 1.0 else (-1.0 if rudder < -1.0 else rudder))
        wt(1.0 if thr > 1.0 else (0.0 if thr < 0.0 else thr))

    def step(self, fdm=None) -> bool:
        """One FDM frame: :meth:`update`, then ``fdm.run()``; returns run's result."""
        self.update(fdm)
        return self._fdm.run()


@dataclass
class FlightState:
    """The aircraft's state in the task frame (SI units, radians).

    ``north_m``/``east_m``: flat-earth offsets from the reference point that
    :func:`~uavroute.jsbsim.aircraft.trimmed_fdm` stored with the FDM (x North, z East).
    Two headings, task convention (from North, positive towards West, wrapped to
    [0, 2π)): ``heading`` is the **ground track** (direction of the velocity over the
    ground: what the point mass's ψ is), ``body_heading`` the nose's Euler yaw. They
    differ by several degrees in a hard turn (the nose points α into the turn).
    ``bank`` is the Euler roll, > 0 right wing down (a right turn, as the task's γ);
    ``bank_rate`` its rate dφ/dt (``velocities/phidot-rad_sec``: the roll model's φ̇,
    what the observation's ``roll_rate_rad_s`` is), ``roll_rate`` the body roll rate p
    (the autopilot's inner loop): p = φ̇ − ψ̇·sin θ (JSBSim's Euler rates), so in a steady
    turn with the nose up φ̇ = 0 while p is not.
    ``turn_rate`` is dψ/dt of the ground track, ``body_turn_rate`` that of the nose.
    """

    t: float
    north_m: float
    east_m: float
    altitude_m: float
    heading: float
    body_heading: float
    turn_rate: float
    body_turn_rate: float
    bank: float
    bank_rate: float
    roll_rate: float
    pitch: float
    tas_mps: float
    ground_speed_mps: float
    climb_rate_mps: float
    load_factor: float
    alpha: float
    beta: float
    throttle: float

    @classmethod
    def read(cls, fdm) -> "FlightState":
        lat0, lon0 = fdm[REF_LAT_PROP], fdm[REF_LON_PROP]
        h = fdm["position/h-sl-meters"]
        north, east = latlon_to_offset(fdm["position/lat-geod-rad"], fdm["position/long-gc-rad"], lat0, lon0, h)
        vn, ve, vd = fdm["velocities/v-north-fps"], fdm["velocities/v-east-fps"], fdm["velocities/v-down-fps"]
        vh2 = vn * vn + ve * ve
        # Ground-track rate from the NED acceleration of the velocity: ψ = atan2(−v_e, v_n).
        an, ae = _ned_accel(fdm)
        track_rate = -(vn * ae - ve * an) / vh2 if vh2 > 0 else 0.0
        return cls(
            t=fdm["simulation/sim-time-sec"],
            north_m=north,
            east_m=east,
            altitude_m=h,
            heading=math.atan2(-ve, vn) % (2 * math.pi),
            body_heading=(-fdm["attitude/psi-rad"]) % (2 * math.pi),
            turn_rate=track_rate,
            body_turn_rate=-fdm["velocities/psidot-rad_sec"],
            bank=fdm["attitude/phi-rad"],
            bank_rate=fdm["velocities/phidot-rad_sec"],
            roll_rate=fdm["velocities/p-rad_sec"],
            pitch=fdm["attitude/theta-rad"],
            tas_mps=fdm["velocities/vt-fps"] * FT,
            ground_speed_mps=math.sqrt(vh2) * FT,
            climb_rate_mps=-vd * FT,
            load_factor=fdm["accelerations/Nz"],
            alpha=fdm["aero/alpha-rad"],
            beta=fdm["aero/beta-rad"],
            throttle=fdm["fcs/throttle-cmd-norm"],
        )


def position(fdm) -> tuple[float, float]:
    """(North, East) m of the aircraft now, in the frame of :class:`FlightState`: what the
    env's zone test reads at every frame (fewer property reads than a whole state)."""
    north, east = latlon_to_offset(fdm["position/lat-geod-rad"], fdm["position/long-gc-rad"],
                                   fdm[REF_LAT_PROP], fdm[REF_LON_PROP], fdm["position/h-sl-meters"])
    return north, east


def _ned_accel(fdm) -> tuple[float, float]:
    """North and East components (ft/s²) of the velocity's rate of change: the body-axis
    derivative (u̇, v̇, ẇ) plus ω × (u, v, w), rotated to North-East-Down by the Euler
    angles. The ground track's curvature, without differencing."""
    u, v, w = fdm["velocities/u-fps"], fdm["velocities/v-fps"], fdm["velocities/w-fps"]
    p, q, r = fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"], fdm["velocities/r-rad_sec"]
    ax = fdm["accelerations/udot-ft_sec2"] + q * w - r * v
    ay = fdm["accelerations/vdot-ft_sec2"] + r * u - p * w
    az = fdm["accelerations/wdot-ft_sec2"] + p * v - q * u
    sf, cf = math.sin(fdm["attitude/phi-rad"]), math.cos(fdm["attitude/phi-rad"])
    st, ct = math.sin(fdm["attitude/theta-rad"]), math.cos(fdm["attitude/theta-rad"])
    sp, cp = math.sin(fdm["attitude/psi-rad"]), math.cos(fdm["attitude/psi-rad"])
    north = ct * cp * ax + (sf * st * cp - cf * sp) * ay + (cf * st * cp + sf * sp) * az
    east = ct * sp * ax + (sf * st * sp + cf * cp) * ay + (cf * st * sp - sf * cp) * az
    return north, east


def fly_maneuver(fdm, ap: Autopilot, bank: float, seconds: float, *, v0: float = SPEED_MPS,
                 record_every: int = 0) -> list[FlightState]:
    """Flies the point-mass maneuver of bank ``bank`` (rad, task sign) for ``seconds``:
    ``ap.command_maneuver(bank, v0)`` then frames of ``ap.step``. Returns the
    :class:`FlightState` every ``record_every`` frames (none when 0) and at the end."""
    ap.command_maneuver(bank, v0)
    dt = fdm.get_delta_t()
    frames = int(round(seconds / dt))
    out = []
    for k in range(1, frames + 1):
        ap.step(fdm)
        if record_every and k % record_every == 0 and k != frames:
            out.append(FlightState.read(fdm))
    out.append(FlightState.read(fdm))
    return out
