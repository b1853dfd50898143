"""JSBSim's F-16 flying the project's maneuvers (SPEC §12.2): a fixed copy of the
aircraft (:mod:`.aircraft`) and an inner-loop autopilot (:mod:`.autopilot`).

Needs the optional ``jsbsim`` package (``jsbsim==1.3.3``, scripts/requirements.txt);
needs neither torch nor uavroute's Rust extension, so it can be used on its own::

    from uavroute.jsbsim import prepare_f16, trimmed_fdm, Autopilot, fly_maneuver, FlightState
    root, name = prepare_f16()                      # generates the fixed F-16 once
    fdm = trimmed_fdm(root, name, heading=0.3)      # 200 m/s, 15 000 ft, trimmed
    ap = Autopilot(fdm)
    states = fly_maneuver(fdm, ap, math.acos(1 / 3), 1.0)   # one decision: hard right

The task flown by the F-16 (needs the Rust extension, imported on first use)::

    from uavroute.jsbsim import make_env            # or gymnasium.make(JSBSIM_ENV_ID)
    env = make_env("configs/default.yaml")          # the point-mass env's spaces and rewards
    python -m uavroute.jsbsim eval --policy pursuit --episodes 200   # uavroute eval's report

JSBSim is free software under the GNU LGPL 2.1; its licence is in ``LICENSE-JSBSim``
beside this file (the generated aircraft is a modified copy of JSBSim's).
"""
from . import aircraft, autopilot
from .aircraft import AIRCRAFT, new_fdm, prepare_f16, trimmed_fdm
from .autopilot import G, Autopilot, FlightState, Gains, fly_maneuver

JSBSIM_ENV_ID = "uavroute/RouteGuidanceJSBSim-v0"
"""Gymnasium id of :func:`make_env`'s env (registered by ``import uavroute``)."""


def make_env(config=None, **overrides):
    """The route-guidance task flown by the fixed F-16: a ``gymnasium.Env``
    (:class:`uavroute.jsbsim.env.JSBSimRouteEnv`) with the point-mass env's spaces,
    rewards, outcomes and episode starts. ``config`` and ``overrides`` as in
    :func:`uavroute.make_env`, plus the env's own keywords (``heading="track"`` or
    ``"body"``, ``altitude_ft``, ``fdm_hz``, ``gains``, ``root_dir``)."""
    from .env import JSBSimRouteEnv

    return JSBSimRouteEnv(config, **overrides)


__all__ = [
    "AIRCRAFT",
    "JSBSIM_ENV_ID",
    "Autopilot",
    "FlightState",
    "G",
    "Gains",
    "aircraft",
    "autopilot",
    "fly_maneuver",
    "make_env",
    "new_fdm",
    "prepare_f16",
    "trimmed_fdm",
]
