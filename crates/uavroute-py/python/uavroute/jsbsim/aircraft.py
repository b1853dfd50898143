"""A fixed copy of JSBSim's F-16, generated at run time, and trimmed FDMs on it.

JSBSim's stock ``f16`` (JSBSim 1.3.3, ``aircraft/f16/f16.xml``) has two defects in its
flight-control system that matter to an autopilot flying hard turns:

1. **The roll input also acts as a symmetric flap.** ``fcs/flaperon-summer`` *adds* the
   left and the right flaperon. Each flaperon is ``±tef-control − aileron``, so the sum
   is ``−2 × aileron`` and the trailing-edge flap cancels: every roll input becomes a
   flap deflection (``fcs/flaperon-mix-rad`` ≈ −1.33 rad at full right stick), driving
   ``CLDflaps``/``CDDflaps``. A full-stick roll from 1 g level flight drops the load
   factor to about −1.1 g (right stick) or raises it by as much (left stick).
   *Fix:* the summer takes the difference, ``right − left`` (= 2 × tef-control: the
   aileron cancels), and ``fcs/flaperon-mix-rad``'s gain becomes 0.17453 (was 1.4324),
   so that ``flaperon-mix-rad`` is the symmetric trailing-edge flap angle in radians
   (``tef-control`` 1 ↔ ``fcs/tef-pos-rad`` 0.349). In the cruise this package flies
   (15 000 ft, 200 m/s TAS, ≈ 315 kt CAS) the flap is retracted (it deploys below
   250 kt CAS), so the fixed flaperon is 0 there.

2. **The rudder command is (almost) ignored.** ``fcs/yaw-load-pid`` (the yaw damper)
   writes its output to ``fcs/rudder-pos-norm`` every frame. The rudder's rate-limited
   actuator (``fcs/rudder-position``, a ``<kinematic>`` with the same output) starts
   each frame from the current value of its output property, so it only ever moves
   one frame's worth of travel (5/120 per frame at 120 Hz) away from the damper's
   value: ``fcs/rudder-cmd-norm`` = 1 gives ``rudder-pos-norm`` ≈ 0.10 instead of 1.
   *Fix:* the damper's ``<output>`` element is removed; the damper still adds into
   ``fcs/yaw-scheduler`` as JSBSim's file intends, and the actuator follows the sum.

Nothing else changes. The copy is written under the user's cache directory
(``$XDG_CACHE_HOME`` or ``~/.cache``, ``uavroute/jsbsim-<version>-<hash>/``; a temporary
directory when that is not writable, or ``cache_dir`` when given) as a self-contained
JSBSim root: ``aircraft/f16_uavroute/`` (the patched ``f16.xml`` and the F-16's
``Systems/``) and ``engine/`` (``F100-PW-229.xml``, ``direct.xml``), all read from the
installed package (``jsbsim.get_default_root_dir()``) and never committed to this
repository. JSBSim and its aircraft data are free software under the GNU LGPL 2.1 (the
F-16's file header names the GPL); the licence text ships beside this module as
``LICENSE-JSBSim`` and is copied into the generated root, whose files each carry a
notice of the change.

This module imports neither torch nor the Rust extension; only ``jsbsim`` (pinned
1.3.3 in ``scripts/requirements.txt``: the patches match that version's file exactly,
and any other version raises instead of patching blindly).
"""
from __future__ import annotations

import hashlib
import math
import os
import pathlib
import re
import tempfile

AIRCRAFT = "f16_uavroute"
"""Name of the generated aircraft (directory and file name under ``aircraft/``)."""

JSBSIM_VERSION = "1.3.3"
"""The JSBSim version whose ``f16.xml`` the patches below were written against."""

FT = 0.3048
"""Metres per foot."""

# Start condition (SPEC §12.2): 200 m/s true airspeed at 15 000 ft.
ALTITUDE_FT = 15000.0
SPEED_MPS = 200.0

REF_LAT_PROP = "uavroute/ref-lat-deg"
REF_LON_PROP = "uavroute/ref-lon-deg"
"""Properties holding the reference point of the task frame (set by :func:`trimmed_fdm`)."""

_PATCH_REVISION = "1"  # bump whenever the patches change: it renames the cache dir

_NOTICE = """<!--
  Modified by uavroute (uavroute.jsbsim.aircraft, patch revision {rev}) from JSBSim {ver}'s
  aircraft/f16/f16.xml, generated at run time. Changes: (1) fcs/flaperon-summer takes
  right - left flaperon instead of left + right, and fcs/flaperon-mix-rad's gain is
  0.17453 instead of 1.4324, so that the roll input no longer acts as a symmetric flap;
  (2) fcs/yaw-load-pid no longer writes fcs/rudder-pos-norm, so that the rudder actuator
  follows fcs/yaw-scheduler (rudder command + damper). JSBSim is distributed under the
  GNU LGPL 2.1: see LICENSE-JSBSim in this directory's root.
-->
"""

# (description, pattern, replacement): each pattern must match exactly once.
_PATCHES = (
    (
        "flaperon-summer: right - left instead of left + right",
        re.compile(
            r'(<summer name="fcs/flaperon-summer">\s*)<input>fcs/left-flaperon-norm</input>'
            r'(\s*)<input>fcs/right-flaperon-norm</input>'
        ),
        r"\1<input>fcs/right-flaperon-norm</input>\2<input>-fcs/left-flaperon-norm</input>",
    ),
    (
        "flaperon-mix-rad: gain 0.17453 (half of tef-pos-rad's 0.349 per unit)",
        re.compile(
            r'(<pure_gain name="fcs/flaperon-mix-rad">\s*<input>fcs/flaperon-summer</input>\s*)'
            r"<gain>1\.4324</gain>"
        ),
        r"\1<gain>0.17453</gain>",
    ),
    (
        "yaw-load-pid: no <output>fcs/rudder-pos-norm</output>",
        re.compile(
            r'(<pid name="fcs/yaw-load-pid">(?:(?!</pid>).)*?</clipto>)\s*'
            r"<output>fcs/rudder-pos-norm</output>",
            re.S,
        ),
        r"\1",
    ),
)


def patch_f16_xml(text: str) -> str:
    """Applies the two FCS fixes to the text of JSBSim 1.3.3's ``f16.xml``."""
    for what, pattern, replacement in _PATCHES:
        text, n = pattern.subn(replacement, text)
        if n != 1:
            raise RuntimeError(
                f"uavroute.jsbsim: patch '{what}' matched {n} times in f16.xml; "
                f"the patches are written for JSBSim {JSBSIM_VERSION}'s F-16"
            )
    decl, sep, rest = text.partition("?>")
    if not sep or not decl.lstrip().startswith("<?xml"):
        raise RuntimeError("uavroute.jsbsim: f16.xml does not start with an XML declaration")
    return decl + sep + "\n" + _NOTICE.format(rev=_PATCH_REVISION, ver=JSBSIM_VERSION) + rest.lstrip("\n")


def _licence_text() -> bytes:
    return (pathlib.Path(__file__).with_name("LICENSE-JSBSim")).read_bytes()


def _write_atomic(path: pathlib.Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` unless it already holds exactly that (temp + rename)."""
    try:
        if path.read_bytes() == data:
            return
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _default_cache_base() -> pathlib.Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "uavroute"


def _writable(d: pathlib.Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".probe.")
        os.close(fd)
        os.unlink(tmp)
        return True
    except OSError:
        return False


def prepare_f16(cache_dir: str | os.PathLike | None = None) -> tuple[str, str]:
    """Generates the fixed F-16 (idempotent) and returns ``(root_dir, aircraft_name)``.

    ``root_dir`` is a complete JSBSim root for :func:`new_fdm` / ``FGFDMExec(root_dir)``.
    ``cache_dir``: where to put it (it is created); by default a versioned directory
    under the user's cache, or under the system's temporary directory when that is not
    writable. Every file is written atomically and only when its content differs, so
    concurrent callers and repeated calls are safe and cheap.
    """
    import jsbsim

    if jsbsim.__version__ != JSBSIM_VERSION:
        raise RuntimeError(
            f"uavroute.jsbsim needs jsbsim=={JSBSIM_VERSION} (installed: {jsbsim.__version__})"
        )
    src = pathlib.Path(jsbsim.get_default_root_dir())
    f16 = src / "aircraft" / "f16"
    xml = patch_f16_xml((f16 / "f16.xml").read_text(encoding="utf-8")).encode("utf-8")
    files = {
        pathlib.Path("aircraft", AIRCRAFT, f"{AIRCRAFT}.xml"): xml,
        pathlib.Path("engine", "F100-PW-229.xml"): (src / "engine" / "F100-PW-229.xml").read_bytes(),
        pathlib.Path("engine", "direct.xml"): (src / "engine" / "direct.xml").read_bytes(),
        pathlib.Path("LICENSE-JSBSim"): _licence_text(),
    }
    for p in sorted((f16 / "Systems").glob("*.xml")):
        files[pathlib.Path("aircraft", AIRCRAFT, "Systems", p.name)] = p.read_bytes()

    if cache_dir is None:
        digest = hashlib.sha256()
        for rel in sorted(files):
            digest.update(str(rel).encode() + b"\0" + files[rel] + b"\0")
        name = f"jsbsim-{JSBSIM_VERSION}-r{_PATCH_REVISION}-{digest.hexdigest()[:12]}"
        base = _default_cache_base()
        if not _writable(base):
            base = pathlib.Path(tempfile.gettempdir()) / f"uavroute-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
        root = base / name
    else:
        root = pathlib.Path(cache_dir)
    for rel, data in files.items():
        _write_atomic(root / rel, data)
    return str(root), AIRCRAFT


def task_heading_to_psi_deg(psi_task_rad: float) -> float:
    """Task heading ψ (from North, positive towards West) → JSBSim true heading in
    degrees (from North, clockwise), in [0, 360)."""
    return math.degrees(-psi_task_rad) % 360.0


def new_fdm(root_dir: str, aircraft: str = AIRCRAFT, dt: float = 1.0 / 120.0):
    """A silent ``jsbsim.FGFDMExec`` on ``root_dir`` with ``aircraft`` loaded, at ``dt``."""
    import jsbsim

    jsbsim.FGJSBBase().debug_lvl = 0  # no banner, no load chatter
    fdm = jsbsim.FGFDMExec(root_dir)
    fdm.set_debug_level(0)
    fdm.disable_output()
    if not fdm.load_model(aircraft):
        raise RuntimeError(f"JSBSim could not load {aircraft!r} from {root_dir}")
    fdm.set_dt(dt)
    return fdm


def trimmed_fdm(
    root_dir: str | None = None,
    aircraft: str = AIRCRAFT,
    *,
    heading: float = 0.0,
    north_m: float = 0.0,
    east_m: float = 0.0,
    lat0_deg: float = 0.0,
    lon0_deg: float = 0.0,
    altitude_ft: float = ALTITUDE_FT,
    speed_mps: float = SPEED_MPS,
    dt: float = 1.0 / 120.0,
    fdm=None,
):
    """An FDM trimmed in straight and level flight: ``speed_mps`` true airspeed at
    ``altitude_ft``, task heading ``heading`` (rad, from North, positive towards West),
    at ``(north_m, east_m)`` from the reference point ``(lat0_deg, lon0_deg)``
    (flat-earth offsets on the WGS-84 ellipsoid at the reference; :class:`FlightState`
    reads positions back against the same reference). The engine is started and
    ``do_trim(1)`` (full longitudinal trim) run. ``root_dir`` None: :func:`prepare_f16`.
    ``fdm``: an FDM (from :func:`new_fdm` or an earlier call) to re-initialise instead of
    loading a new one (about half the cost); its models and clock are reset. Make a new
    :class:`~uavroute.jsbsim.autopilot.Autopilot` for it afterwards.

    Returns the FDM; ``fdm['ic/...']`` keeps the initial condition. Raises
    ``jsbsim.TrimFailureError`` when the trim fails.
    """
    reuse = fdm is not None
    if not reuse:
        if root_dir is None:
            root_dir, aircraft = prepare_f16()
        fdm = new_fdm(root_dir, aircraft, dt)
    else:
        fdm.set_dt(dt)
    lat, lon = offset_to_latlon(north_m, east_m, lat0_deg, lon0_deg, altitude_ft * FT)
    fdm["ic/lat-geod-deg"] = lat
    fdm["ic/long-gc-deg"] = lon
    fdm["ic/h-sl-ft"] = altitude_ft
    fdm["ic/psi-true-deg"] = task_heading_to_psi_deg(heading)
    fdm["ic/phi-deg"] = 0.0
    fdm["ic/theta-deg"] = 0.0
    fdm["ic/vt-fps"] = speed_mps / FT
    fdm["ic/gamma-deg"] = 0.0
    for cmd in ("aileron", "elevator", "rudder"):
        fdm[f"fcs/{cmd}-cmd-norm"] = 0.0
    if reuse:
        # Resets every model (the FCS's integrators and actuators included) and the
        # clock, then runs the initial condition: a reused FDM flies like a fresh one.
        fdm.reset_to_initial_conditions(0)
    elif not fdm.run_ic():
        raise RuntimeError("JSBSim run_ic failed")
    fdm["propulsion/set-running"] = -1
    fdm.do_trim(1)
    # The reference point travels with the FDM, in its property tree (FlightState reads it).
    fdm[REF_LAT_PROP] = lat0_deg
    fdm[REF_LON_PROP] = lon0_deg
    return fdm


# WGS-84
_A = 6378137.0
_E2 = 6.69437999014e-3


def _radii(lat_rad: float) -> tuple[float, float]:
    """Meridional and prime-vertical radii of curvature at a geodetic latitude."""
    s2 = math.sin(lat_rad) ** 2
    w = math.sqrt(1.0 - _E2 * s2)
    return _A * (1.0 - _E2) / w**3, _A / w


def offset_to_latlon(north_m: float, east_m: float, lat0_deg: float, lon0_deg: float, h_m: float = 0.0):
    """Flat-earth (north, east) offset at altitude ``h_m`` from a reference → (lat, lon) deg."""
    lat0 = math.radians(lat0_deg)
    m, n = _radii(lat0)
    lat = lat0 + north_m / (m + h_m)
    lon = math.radians(lon0_deg) + east_m / ((n + h_m) * math.cos(lat0))
    return math.degrees(lat), math.degrees(lon)


def latlon_to_offset(lat_rad: float, lon_rad: float, lat0_deg: float, lon0_deg: float, h_m: float = 0.0):
    """Inverse of :func:`offset_to_latlon` (radians in, metres out)."""
    lat0 = math.radians(lat0_deg)
    m, n = _radii(lat0)
    return (lat_rad - lat0) * (m + h_m), (lon_rad - math.radians(lon0_deg)) * (n + h_m) * math.cos(lat0)
