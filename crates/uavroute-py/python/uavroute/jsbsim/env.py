"""The route-guidance task flown by JSBSim's F-16: a Gymnasium env
(``uavroute/RouteGuidanceJSBSim-v0``) with the point-mass env's spaces, rewards and
outcomes.

Everything about the task is the project's Rust code (:class:`uavroute._native.TaskCore`:
the observer, the success rule, the area test, the time limit, the shaping reward), and
the episode starts are the point-mass env's (:class:`uavroute.UavRouteEnv`). Only the
flight differs: the fixed F-16 (:mod:`.aircraft`), trimmed at the start pose (v0 true
airspeed, 15 000 ft), flies each decision as ``dt`` seconds of the autopilot
(:mod:`.autopilot`) holding the maneuver's point-mass turn rate at constant altitude and
airspeed, coordinated, at the FDM's rate (120 Hz).

>>> from uavroute.jsbsim import make_env
>>> env = make_env()                        # the default task (configs/default.yaml's)
>>> obs, info = env.reset()                 # evaluation episode 0, then 1, 2, …
>>> obs, r, terminated, truncated, info = env.step(1)   # one second of hard right

Heading ψ: ``heading="track"`` (the default) observes the direction of the velocity over
the ground, which is what the point mass's ψ is (the direction of its velocity; the
nose of a real aircraft points α into a turn and differs by a few degrees);
``heading="body"`` observes the nose's Euler heading instead. Both follow the task's
convention: from North, positive towards West.

Missions fly too (``scenario.route``, ``scenario.zones``): the waypoints and zones of
the start row lie in the same North/East frame as the aircraft's flat-earth offsets,
the current waypoint (``info["leg"]``) advances at a capture as in the point mass, and
the zone test runs on the track actually flown: the positions of every FDM frame,
joined by straight segments (1.7 m apart at 200 m/s and 120 Hz, so they bow less than
a millimetre from the flown arc), each tested exactly against every zone.

Not flown here: wind (``scenario.wind``: the trim would need the wind in the initial
condition) and libraries with climbs or speed changes (the autopilot holds altitude and
speed). The approach heading and roll dynamics work: with ``scenario.roll`` the
observation's bank and roll rate are the F-16's own: the Euler bank φ and its rate
dφ/dt (JSBSim's ``velocities/phidot-rad_sec``), the roll model's φ̇ that the policy was
trained on, not the body roll rate p = φ̇ − ψ̇·sin θ (not 0 in a steady turn with the
nose up).
"""
from __future__ import annotations

import math
import operator
from typing import Any

import gymnasium as gym
import numpy as np

from uavroute import _native
from uavroute._config import config_source, native_batch, observation_spaces, override_strings
from uavroute.envs import OUTCOMES

from .aircraft import ALTITUDE_FT, prepare_f16, trimmed_fdm
from .autopilot import Autopilot, FlightState, Gains, position

ENV_ID = "uavroute/RouteGuidanceJSBSim-v0"
"""``gymnasium.make(ENV_ID, config=…, **overrides)``: :class:`JSBSimRouteEnv`."""

HEADINGS = ("track", "body")
"""What the observed ψ is: the ground track (default) or the nose's heading."""

_TERMINAL = ("success", "left_area", "left_envelope")


def task_core(config: Any = None, **overrides: Any) -> _native.TaskCore:
    """The Rust task of a config given as :func:`uavroute.make_env` takes it (None, a
    YAML path, a dict, or an env of this package)."""
    path, text = config_source(config)
    return _native.TaskCore(path, text, override_strings(overrides))


class JSBSimRouteEnv(gym.Env):
    """One F-16 flying to the target at the origin: the point-mass task with JSBSim as
    the flight model.

    Spaces, ``action_names``, ``raw_fields``, ``obs_fields`` and ``start_fields`` are
    :class:`uavroute.UavRouteEnv`'s for the same config; so are ``info["raw_obs"]``,
    ``info["outcome"]``/``info["is_success"]`` (on the step that ends an episode);
    ``info["command"]`` is the bank of the maneuver in flight (rad; 0 at a start), which
    :meth:`uavroute.Policy.act` takes as the filter's command in flight,
    ``terminated`` (success, left_area, left_envelope: the FDM failed or went
    non-finite) and ``truncated`` (``env.max_steps`` decisions).

    Starts: ``reset()`` without a seed flies the evaluation episodes in order
    (``uavroute eval``'s list: domain "eval", ``eval.seed``), ``reset(seed=s)`` the
    point-mass env's stream under seed ``s`` (later ``reset()`` calls continue it, as
    :class:`uavroute.UavRouteEnv` does), ``reset(options={"start": row})`` a given
    start (``start_fields`` columns) and ``reset(options={"episode": j})`` evaluation
    episode ``j``.

    Keywords beside the config's ``section__key`` overrides: ``heading`` ("track" or
    "body", see the module), ``altitude_ft`` (15 000), ``fdm_hz`` (120; ``env.dt`` must
    be a whole number of frames), ``gains`` (:class:`~uavroute.jsbsim.autopilot.Gains`),
    ``root_dir`` (a JSBSim root with the fixed F-16; default
    :func:`~uavroute.jsbsim.aircraft.prepare_f16`).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        config: Any = None,
        *,
        heading: str = "track",
        altitude_ft: float = ALTITUDE_FT,
        fdm_hz: float = 120.0,
        gains: Gains | None = None,
        root_dir: str | None = None,
        **overrides: Any,
    ) -> None:
        if heading not in HEADINGS:
            raise ValueError(f"heading={heading!r} is not one of {', '.join(HEADINGS)}")
        self.core = task_core(config, **overrides)
        if "wind" in self.core.scenarios:
            raise ValueError(
                "uavroute.jsbsim flies in calm air: scenario.wind is not supported "
                "(turn it off, or evaluate wind policies in the point mass)"
            )
        level = self.core.maneuver_level()
        if not all(level):
            bad = [n for n, ok in zip(self.core.action_names, level) if not ok]
            raise ValueError(
                f"uavroute.jsbsim flies level coordinated turns only (nx = 0, ny·cos γ = 1); "
                f"not level: {', '.join(bad)}"
            )
        frames = self.core.dt * fdm_hz
        if not (fdm_hz > 0 and abs(frames - round(frames)) < 1e-9 and round(frames) >= 1):
            raise ValueError(f"env.dt = {self.core.dt} s is not a whole number of frames at {fdm_hz} Hz")
        self._frames = int(round(frames))
        self._fdm_dt = 1.0 / fdm_hz
        self._pm = native_batch(1, config, overrides, "next_step")  # starts and spaces
        self.observation_space, self.raw_observation_space = observation_spaces(self._pm)
        self.action_space = gym.spaces.Discrete(len(self.core.action_names))
        self.action_names: list[str] = self.core.action_names
        self.raw_fields: list[str] = self.core.raw_fields
        self.obs_fields: list[str] = self.core.obs_fields
        self.start_fields: list[str] = self.core.start_fields
        self.config_yaml: str = self.core.config_yaml
        self.heading = heading
        self.altitude_ft = float(altitude_ft)
        self.gains = gains
        self.turn_rates: list[float] = self.core.maneuver_turn_rates()
        """Point-mass turn rate of each action at v0 (rad/s): what the autopilot holds."""
        self.banks: list[float] = self.core.maneuver_banks()
        if root_dir is None:
            self._root, self._aircraft = prepare_f16()
        else:
            self._root, self._aircraft = str(root_dir), "f16_uavroute"
        self._fdm = None
        self._ap: Autopilot | None = None
        self._seeded = False
        self._next_eval = 0
        self._eval_starts = np.empty((0, len(self.start_fields)))
        self.start: np.ndarray | None = None
        """The current episode's start row (``start_fields``)."""
        self.episode: int | None = None
        """Index of the current episode in the evaluation list (None for other starts)."""
        self.state: FlightState | None = None
        self._pose = (0.0, 0.0, 0.0)
        self._steps = 0
        self._done = True
        self.leg = 0
        """The current waypoint of a route (0 on a single target)."""
        self._zones = "zones" in self.core.scenarios
        self.track: list[tuple[float, float]] | None = None
        """With zones: (North, East) m of every FDM frame of the last decision (the
        frames between its two poses), the polyline the zone test ran on."""

    # -- starts ----------------------------------------------------------------------
    def episode_starts(self, n: int, seed: int | None = None, domain: str = "eval") -> np.ndarray:
        """Starts ``(n, len(start_fields))`` of ``domain``: exactly
        :meth:`uavroute.UavRouteEnv.episode_starts` (default seed: the config's)."""
        s = self._pm.default_seed(domain) if seed is None else int(seed)
        return self._pm.episode_starts(int(n), s, domain)

    def _eval_start(self, j: int) -> np.ndarray:
        if j < 0:
            raise ValueError(f"options['episode'] = {j} must be >= 0")
        if j >= len(self._eval_starts):
            n = max(j + 1, 2 * len(self._eval_starts), 64)
            self._eval_starts = self.episode_starts(n)
        return self._eval_starts[j].copy()

    def _stream_start(self, seed: int | None) -> np.ndarray:
        """The next start of the point-mass env's stream (reseeded when ``seed`` is given)."""
        _, raw = self._pm.reset([seed])
        north, east, _, _, _, psi = self._pm.flight_states()[0]
        row = [north, east, psi]
        fields = self.raw_fields
        if "psi_f_rad" in self.start_fields:
            row.append(float(raw[0][fields.index("psi_f_rad")]))
        return np.array(row, dtype=np.float64)

    def _start_of(self, start: Any) -> np.ndarray:
        s = np.asarray(start, dtype=np.float64)
        if s.shape != (len(self.start_fields),) or not np.all(np.isfinite(s)):
            raise ValueError(
                f"options['start'] must be ({', '.join(self.start_fields)}), finite, got {start!r}"
            )
        return s

    # -- the Gymnasium API -----------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        self.episode = None
        if "start" in options:
            if seed is not None:
                self._pm.reset([seed])
                self._seeded = True
            start = self._start_of(options["start"])
        elif "episode" in options:
            self.episode = int(options["episode"])
            start = self._eval_start(self.episode)
        elif seed is not None or self._seeded:
            start = self._stream_start(seed)
            self._seeded = True
        else:
            self.episode = self._next_eval
            start = self._eval_start(self._next_eval)
            self._next_eval += 1
        self.start = start
        north, east, psi = (float(v) for v in start[:3])
        self._fdm = trimmed_fdm(
            self._root, self._aircraft, heading=psi, north_m=north, east_m=east,
            altitude_ft=self.altitude_ft, speed_mps=self.core.v0, dt=self._fdm_dt, fdm=self._fdm,
        )
        self._ap = Autopilot(self._fdm, self.gains, speed_mps=self.core.v0)
        self.state = FlightState.read(self._fdm)
        # The FDM is trimmed at the start pose: observe the start itself, as the point mass.
        self._pose = (north, east, psi)
        self._steps = 0
        self._done = False
        self.leg = 0
        self.track = [] if self._zones else None
        raw, obs = self.core.observe(north, east, psi, 0.0, 0.0, self.start)
        return obs, {"raw_obs": raw, "command": 0.0, "leg": 0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done or self._ap is None:
            raise RuntimeError("the episode is over (or never began): call reset() first")
        n = self.action_space.n
        try:
            a = operator.index(action)
        except TypeError:
            raise TypeError(
                f"action must be one integer in 0..{n - 1} (a Discrete({n}) sample), got {action!r}"
            ) from None
        if not 0 <= a < n:
            raise ValueError(f"action {a} is out of range: the maneuver library has {n} maneuvers, actions 0..{n - 1}")
        w = self.turn_rates[a]
        if w == 0.0:
            self._ap.command(0.0)
        else:
            self._ap.command_turn_rate(w)
        ok = True
        track = [] if self._zones else None
        for _ in range(self._frames):
            if not self._ap.step(self._fdm):
                ok = False
                break
            if track is not None:
                track.append(position(self._fdm))
        s = self.state = FlightState.read(self._fdm)
        north, east = s.north_m, s.east_m
        psi = s.heading if self.heading == "track" else s.body_heading
        ok = ok and all(math.isfinite(v) for v in (north, east, psi, s.bank, s.bank_rate, s.altitude_m))
        self._steps += 1
        (pn, pe, ppsi) = self._pose
        if not ok:
            north, east, psi = pn, pe, ppsi  # report the last finite pose
        if track is not None:
            # The last frame is the new pose itself; a failed flight's frames stop short.
            track = self.track = [p for p in track[:-1] if all(math.isfinite(v) for v in p)]
        reward, outcome, self.leg = self.core.reward_and_outcome(
            pn, pe, north, east, psi, self._steps, self.start, prev_psi=ppsi, in_envelope=ok,
            leg=self.leg, track=track,
        )
        self._pose = (north, east, psi)
        bank, rate = (s.bank, s.bank_rate) if ok else (0.0, 0.0)
        raw, obs = self.core.observe(north, east, psi, bank, rate, self.start, self.leg)
        # The maneuver's bank, now in flight: what the safety filter's roll model flies
        # for the next decision's command delay (uavroute.load_policy's ``command``).
        info: dict[str, Any] = {"raw_obs": raw, "command": self.banks[a], "leg": self.leg}
        terminated = truncated = False
        if outcome is not None:
            info["outcome"] = outcome
            info["is_success"] = outcome == "success"
            terminated = outcome in _TERMINAL
            truncated = not terminated
            self._done = True
        return obs, float(reward), terminated, truncated, info

    # -- what the point-mass env offers too -------------------------------------------
    def episode_steps(self) -> int:
        """Decisions taken in the current episode: the ``steps`` of
        :meth:`uavroute.BaselinePolicy.act`."""
        return self._steps

    def flight_state(self) -> np.ndarray:
        """``[north_m, east_m, altitude_m, speed_mps, theta_rad, psi_rad]`` now, as
        :meth:`uavroute.UavRouteEnv.flight_state` (speed: true airspeed; θ: the climb
        angle; ψ: the observed heading)."""
        s = self.state
        if s is None:
            raise RuntimeError("call reset() first")
        theta = math.atan2(s.climb_rate_mps, s.ground_speed_mps)
        return np.array([s.north_m, s.east_m, s.altitude_m, s.tas_mps, theta, self._pose[2]])

    @property
    def fdm(self):
        """The JSBSim ``FGFDMExec`` (None before the first reset)."""
        return self._fdm

    @property
    def autopilot(self) -> Autopilot | None:
        return self._ap


__all__ = ["ENV_ID", "HEADINGS", "JSBSimRouteEnv", "OUTCOMES", "task_core"]
