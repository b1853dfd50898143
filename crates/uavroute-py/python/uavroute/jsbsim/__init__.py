"""JSBSim's F-16 flying the project's maneuvers (SPEC §12.2): a fixed copy of the
aircraft (:mod:`.aircraft`) and an inner-loop autopilot (:mod:`.autopilot`).

Needs the optional ``jsbsim`` package (``jsbsim==1.3.3``, scripts/requirements.txt);
needs neither torch nor uavroute's Rust extension, so it can be used on its own::

    from uavroute.jsbsim import prepare_f16, trimmed_fdm, Autopilot, fly_maneuver, FlightState
    root, name = prepare_f16()                      # generates the fixed F-16 once
    fdm = trimmed_fdm(root, name, heading=0.3)      # 200 m/s, 15 000 ft, trimmed
    ap = Autopilot(fdm)
    states = fly_maneuver(fdm, ap, math.acos(1 / 3), 1.0)   # one decision: hard right

JSBSim is free software under the GNU LGPL 2.1; its licence is in ``LICENSE-JSBSim``
beside this file (the generated aircraft is a modified copy of JSBSim's).
"""
from . import aircraft, autopilot
from .aircraft import AIRCRAFT, new_fdm, prepare_f16, trimmed_fdm
from .autopilot import G, Autopilot, FlightState, Gains, fly_maneuver

__all__ = [
    "AIRCRAFT",
    "Autopilot",
    "FlightState",
    "G",
    "Gains",
    "aircraft",
    "autopilot",
    "fly_maneuver",
    "new_fdm",
    "prepare_f16",
    "trimmed_fdm",
]
