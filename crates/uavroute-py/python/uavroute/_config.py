"""The one config tree, from Python: a YAML file, a dict, or the defaults, plus overrides.

Everything is validated by the same Rust code as ``uavroute train --config ... --set ...``,
so a bad key or value raises ``ValueError`` with the trainer's message, naming the key.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from . import _native


def _json_value(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"override value {v!r} is not a number, string, bool, list or dict")


def override_strings(overrides: Mapping[str, Any]) -> list[str]:
    """``{"reward__step_cost": 0.5, "env.d_min": 800}`` -> ``["reward.step_cost=0.5", ...]``.

    A keyword argument cannot hold a dot, so ``section__key`` stands for ``section.key``.
    Values go over as JSON, which the config reader parses as YAML.
    """
    return [
        f"{key.replace('__', '.')}={json.dumps(value, default=_json_value)}"
        for key, value in overrides.items()
    ]


def native_batch(
    num_envs: int, config: Any, overrides: Mapping[str, Any], autoreset: str
) -> _native.Batch:
    """The Rust batch for a config given as None (defaults), a path, or a dict."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise TypeError(f"num_envs must be a positive int, got {num_envs!r}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    sets = override_strings(overrides)
    if config is None:
        return _native.Batch(int(num_envs), None, None, sets, autoreset)
    if isinstance(config, (str, os.PathLike)):
        return _native.Batch(int(num_envs), os.fspath(config), None, sets, autoreset)
    if isinstance(config, Mapping):
        text = json.dumps(config, default=_json_value)
        return _native.Batch(int(num_envs), None, text, sets, autoreset)
    raise TypeError(
        f"config must be None (the defaults), a path to a YAML file or a dict of the "
        f"config tree, got {type(config).__name__}"
    )


def observation_spaces(core: _native.Batch) -> tuple[spaces.Box, spaces.Box]:
    """Boxes of one env's encoded and raw observation.

    An episode ends in the decision that leaves the area, so positions stay within one
    decision's flight (v0·dt) of it while every maneuver is level; a library with
    climbs or speed changes gets unbounded distances and positions.
    """
    t = core.task
    two_pi = np.float32(2 * np.pi)
    w_max = t["wind_max_mps"]
    if core.all_level:
        # One decision's flight past the wall, the wind's drift included.
        p = (t["area_half_m"] + (t["v0_mps"] + w_max) * t["dt_s"]) * (1 + 1e-6)
    else:
        p = np.inf
    d = np.hypot(p, p)
    raw_high = [d, two_pi, two_pi, p, p][: 5 if core.encoding == "area" else 3]
    raw_low = [0.0, 0.0, 0.0, -p, -p][: len(raw_high)]
    dn = d / t["d_max_m"]
    pn = p / t["area_half_m"]
    if core.encoding == "paper":
        low, high = [0.0, 0.0, 0.0], [dn, 1.0, 1.0]
    else:
        low, high = [0.0, -1.0, -1.0], [dn, 1.0, 1.0]
    if core.encoding == "area":
        low, high = low + [-pn, -pn], high + [pn, pn]
    if t["approach"]:
        raw_low, raw_high = raw_low + [0.0], raw_high + [two_pi]
        low, high = low + [-1.0] * 4, high + [1.0] * 4
    if t["wind"]:
        raw_low, raw_high = raw_low + [0.0, 0.0], raw_high + [w_max, two_pi]
    if t["wind_observed"]:
        wn = w_max / t["v0_mps"]
        low, high = low + [-wn, -wn], high + [wn, wn]
    box = lambda lo, hi: spaces.Box(  # noqa: E731
        np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32
    )
    return box(low, high), box(raw_low, raw_high)
