"""An exported policy as it decides (needs torch): the TorchScript network and, where
its sidecar names one, the safety filter between its Q-values and the maneuver flown.

The graph ``policy.pt`` holds the network alone (an ensemble: the mean of its members'
Q-values). A policy shipped behind the safety filter (``filter.walls: instant`` or
``rolling``, with the pursuit prior and the keep rule) names it in the sidecar's
``filter`` entry and in its config; :func:`load_policy` composes the two with the
Rust filter (``uavroute._native.SafetyFilter``), so its decisions are the ones
``uavroute eval`` reports, exactly. A torch-only user who loads ``policy.pt`` with
``torch.jit.load`` gets the network alone.

>>> import uavroute
>>> policy = uavroute.load_policy("models/f16/policy.pt")
>>> env = uavroute.make_env(policy.config)
>>> _, info = env.reset(seed=1)
>>> policy.begin_episode()
>>> a = policy.act(info["raw_obs"])        # one maneuver index
"""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import _native
from .sidecar import config_of, read_sidecar

CAUSES = ("none", "mask", "prior", "keep")
"""What changed a decision, by the codes of ``SafetyFilter.choose``."""


class Policy:
    """The network of an exported policy behind its safety filter (if any)."""

    def __init__(self, path: str | os.PathLike[str], config_text: str | None = None) -> None:
        """``config_text``: the task to decide in, where the caller changed the policy's
        own (the JSBSim eval's ``--set``); its raw fields must be the policy's."""
        import torch
        import yaml

        self.sidecar = read_sidecar(path, ("raw_fields", "actions"))
        if "shield" in self.sidecar:
            raise ValueError(
                f"'{path}' carries the TorchScript wall shield of sidecar version "
                f"{self.sidecar.get('version')} inside its graph: rebuild it from its members with "
                "scripts/ensemble.py --set filter.walls=rolling --set filter.pursuit_prior="
                f"{self.sidecar['shield'].get('pursuit_prior', 0)} --set filter.keep_winning_pursuit="
                f"{str(self.sidecar['shield'].get('keep_winning_pursuit', False)).lower()} "
                "(docs/checkpoints.md)")
        text = self.sidecar["config"] if config_text is None else config_text
        own = (yaml.safe_load(text) or {}).get("filter") or {}
        if (config_text is None and self.sidecar.get("version", 0) >= 3
                and self.sidecar.get("filter") != own):
            raise ValueError(f"'{path}': the sidecar's `filter` entry and its config's `filter` "
                             "section disagree: export it again")
        self.config = config_of({"config": text})
        self._torch = torch
        self.network = torch.jit.load(str(path), map_location="cpu").eval()
        self.filter = (_native.SafetyFilter(config_text=text)
                       if own.get("walls", "none") != "none" else None)
        self.raw_dim = len(self.sidecar["raw_fields"])

    def q_values(self, raw: Any) -> np.ndarray:
        """The network's Q-values, float64 ``(n, A)``, of raw rows ``(n, raw_dim)``."""
        x = self._rows(raw)
        with self._torch.inference_mode():
            q = self.network(self._torch.from_numpy(x))
        return q.double().numpy()

    def act(self, raw: Any, command: Any = None) -> Any:
        """The maneuver for raw row ``raw`` (``(raw_dim,)``: an int) or each of raw rows
        ``(n, raw_dim)`` (an int64 array; row i is env i). ``command``: each env's bank
        command in flight (rad) where the caller knows it (the JSBSim env's
        ``info["command"]``); else the filter's previous decision's."""
        one = np.ndim(raw) == 1
        actions, *_ = self.decide(raw, command)
        return int(actions[0]) if one else actions

    def decide(self, raw: Any, command: Any = None) -> tuple[np.ndarray, ...]:
        """(actions, the network's own choices, the cause of each change as an index of
        :data:`CAUSES`, no safe action) for raw rows ``raw``."""
        x = self._rows(raw)
        q = self.q_values(x)
        if self.filter is None:
            a = q.argmax(1).astype(np.int64)
            n = len(a)
            return a, a, np.zeros(n, np.uint8), np.zeros(n, bool)
        cmd = None if command is None else np.atleast_1d(np.asarray(command, np.float64))
        return self.filter.choose(x, np.ascontiguousarray(q), cmd)

    def begin_episode(self, env: int = 0) -> None:
        """Env ``env`` starts an episode (the filter's command in flight: wings level)."""
        if self.filter is not None:
            self.filter.begin_episode(env)

    def interventions(self) -> dict[str, int] | None:
        """What the filter changed so far (None without one)."""
        return None if self.filter is None else self.filter.interventions()

    def _rows(self, raw: Any) -> np.ndarray:
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(raw, np.float32)))
        if x.ndim != 2 or x.shape[1] != self.raw_dim:
            raise ValueError(f"raw observations have shape {np.shape(raw)}; give ({self.raw_dim},) "
                             f"or (n, {self.raw_dim}): {', '.join(self.sidecar['raw_fields'])}")
        return x


def load_policy(path: str | os.PathLike[str], config_text: str | None = None) -> Policy:
    """The exported policy at ``path`` (``.pt`` with its ``.json``) as it decides (in the
    task of ``config_text`` where given, else its own)."""
    return Policy(path, config_text)
