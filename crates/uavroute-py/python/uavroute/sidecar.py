"""The ``.json`` sidecar of an exported policy (``uavroute export``): the one reader for
every Python caller (:func:`uavroute.load_policy`, hence ``scripts/fly_policy.py``; the
``uavroute.jsbsim`` eval; ``scripts/ensemble.py``).

>>> import uavroute
>>> from uavroute.sidecar import config_of, read_sidecar
>>> side = read_sidecar("models/default/policy.pt")   # dict: raw_fields, actions, config, ...
>>> env = uavroute.make_env(config_of(side))           # the task the policy was trained on

The sidecar's ``config`` is the YAML text of the task the policy was trained on (every
key); :func:`config_of` wraps it as a config that :func:`uavroute.make_env` and the
other constructors take.
"""
from __future__ import annotations

import json
import os
import pathlib
import types
from typing import Any, Iterable

FORMAT = "uavroute-policy"
"""The sidecar's ``format``."""


def sidecar_path(policy: str | os.PathLike[str]) -> pathlib.Path:
    """Where the sidecar of the exported policy ``policy`` (``.pt``) lies: beside it, ``.json``."""
    return pathlib.Path(policy).with_suffix(".json")


def read_sidecar(policy: str | os.PathLike[str], required: Iterable[str] = ()) -> dict[str, Any]:
    """The sidecar of the exported policy ``policy`` (the ``.pt``), checked to be one: a
    JSON object with ``format: uavroute-policy``, every key of ``required`` (checked in
    that order) and ``config``, the YAML text of its task.

    Raises ``FileNotFoundError`` when the policy or its sidecar is missing, ``ValueError``
    when the sidecar is not a readable uavroute-policy sidecar; each message names the
    file."""
    p = pathlib.Path(policy)
    side = sidecar_path(p)
    if not p.is_file():
        raise FileNotFoundError(f"'{p}' does not exist")
    if not side.is_file():
        raise FileNotFoundError(
            f"'{p}' has no sidecar '{side}' (an exported policy is the .pt and its .json: "
            f"export it with `uavroute export`)"
        )
    try:
        doc = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"'{side}' is not a readable JSON sidecar: {e}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ValueError(f"'{side}' is not a uavroute policy sidecar (no `format: {FORMAT}`)")
    keys = list(dict.fromkeys([*required, "config"]))
    for key in keys:
        if key not in doc:
            raise ValueError(f"'{side}' lacks `{key}`: export the policy again with `uavroute export`")
    if not isinstance(doc["config"], str):
        raise ValueError(f"'{side}': `config` is not the YAML text of a config: export the policy again")
    return doc


def config_of(sidecar: dict[str, Any]) -> types.SimpleNamespace:
    """The sidecar's task as a config for :func:`uavroute.make_env`, :class:`uavroute.UavRouteEnv`,
    :class:`uavroute.BaselinePolicy` or :func:`uavroute.jsbsim.make_env` (an object with its
    ``config_yaml``, as an env of this package is)."""
    return types.SimpleNamespace(config_yaml=sidecar["config"])


__all__ = ["FORMAT", "config_of", "read_sidecar", "sidecar_path"]
