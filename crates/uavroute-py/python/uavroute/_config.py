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


def config_source(config: Any) -> tuple[str | None, str | None]:
    """``(path, yaml_text)`` for the native side, from a config given as None (the
    defaults), a path to a YAML file, a dict of the config tree, or an env of this
    module (its effective config, ``config_yaml``)."""
    if config is None:
        return None, None
    if isinstance(config, (str, os.PathLike)):
        return os.fspath(config), None
    if isinstance(config, Mapping):
        return None, json.dumps(config, default=_json_value)
    text = getattr(getattr(config, "unwrapped", config), "config_yaml", None)
    if isinstance(text, str):
        return None, text
    raise TypeError(
        f"config must be None (the defaults), a path to a YAML file, a dict of the "
        f"config tree or a uavroute env, got {type(config).__name__}"
    )


def native_batch(
    num_envs: int, config: Any, overrides: Mapping[str, Any], autoreset: str
) -> _native.Batch:
    """The Rust batch for a config given as None (defaults), a path, a dict or an env."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise TypeError(f"num_envs must be a positive int, got {num_envs!r}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    path, text = config_source(config)
    return _native.Batch(int(num_envs), path, text, override_strings(overrides), autoreset)


def observation_spaces(core: _native.Batch) -> tuple[spaces.Box, spaces.Box]:
    """Boxes of one env's encoded and raw observation, with the bounds the Rust
    observer states (``Batch.observation_bounds``: one decision's flight beyond the
    area while every maneuver is level, unbounded distances and positions otherwise)."""
    low, high, raw_low, raw_high = core.observation_bounds()

    def box(lo: np.ndarray, hi: np.ndarray) -> spaces.Box:
        return spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)

    return box(low, high), box(raw_low, raw_high)
