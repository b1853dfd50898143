"""Gymnasium envs over the Rust batch: one env (``UavRouteEnv``) and a vector env
(``UavRouteVectorEnv``) whose ``step`` is one call into Rust for the whole batch.

Seeding follows Gymnasium: ``reset(seed=s)`` gives env ``i`` of a vector env the seed
``s + i``, and an env seeded ``s`` flies the episode starts of the trainer's
environment 0 under ``seed: s`` with ``env.num_envs: 1`` (stream 0 of the training
domain). Later ``reset()`` calls draw the stream's next starts.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from ._config import native_batch, observation_spaces

OUTCOMES: tuple[str, ...] = tuple(_native.OUTCOMES)
_OUTCOME_NAMES = np.array(OUTCOMES, dtype=object)


def _one_start(start: Any, fields: list[str]) -> np.ndarray:
    s = np.asarray(start, dtype=np.float64)
    if s.shape != (len(fields),):
        raise ValueError(
            f"options['start'] must be ({', '.join(fields)}), got shape {s.shape}"
        )
    return s.reshape(1, len(fields))


class UavRouteEnv(gym.Env):
    """One fixed-wing UAV flying to the target at the origin (the trainer's task).

    Observation: the encoded observation the critic reads (``observation.encoding``);
    ``info["raw_obs"]`` holds the raw fields (``raw_fields``) for classical controllers
    (:class:`uavroute.BaselinePolicy`) and exported TorchScript policies; ``obs_fields``
    names the entries of the encoded observation. Action: a maneuver index (``action_names``).
    ``info["outcome"]`` and ``info["is_success"]`` appear on the step that ends an
    episode; ``terminated`` is success or failure, ``truncated`` the time limit.
    ``reset(options={"start": (north_m, east_m, heading_rad)})`` starts at a given point.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, config: Any = None, **overrides: Any) -> None:
        self._core = native_batch(1, config, overrides, "next_step")
        self.observation_space, self.raw_observation_space = observation_spaces(self._core)
        self.action_space = spaces.Discrete(len(self._core.action_names))
        self.action_names: list[str] = self._core.action_names
        self.raw_fields: list[str] = self._core.raw_fields
        self.obs_fields: list[str] = self._core.obs_fields
        self.start_fields: list[str] = self._core.start_fields
        self.config_yaml: str = self._core.config_yaml

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        start = None
        if options and "start" in options:
            start = _one_start(options["start"], self._core.start_fields)
        obs, raw = self._core.reset([seed], start)
        return obs[0], {"raw_obs": raw[0]}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        try:
            obs, raw, reward, terminated, truncated, outcome = self._core.step_one(action)
        except TypeError:
            n = self.action_space.n
            raise TypeError(
                f"action must be one integer in 0..{n - 1} (a Discrete({n}) sample), got {action!r}"
            ) from None
        info: dict[str, Any] = {"raw_obs": raw}
        if outcome is not None:
            info["outcome"] = outcome
            info["is_success"] = outcome == "success"
        return obs, reward, terminated, truncated, info

    def flight_state(self) -> np.ndarray:
        """``[north_m, east_m, altitude_m, speed_mps, theta_rad, psi_rad]`` now."""
        return self._core.flight_states()[0]

    def episode_steps(self) -> int:
        """Decisions taken in the current episode (0 right after a reset): the ``steps``
        of :meth:`uavroute.BaselinePolicy.act`."""
        return int(self._core.episode_steps()[0])

    def episode_starts(self, n: int, seed: int | None = None, domain: str = "eval") -> np.ndarray:
        """Starts ``(n, len(start_fields))`` of ``domain`` ("eval", "heldout", "train"):
        north_m, east_m, heading_rad, then the scenarios' psi_f_rad, wind_mps,
        wind_dir_rad. With "eval" and the default ``seed`` (``eval.seed``), exactly the
        episodes ``uavroute eval`` runs."""
        return self._core.episode_starts(n, _default_seed(self, seed, domain), domain)


def _default_seed(env: Any, seed: int | None, domain: str) -> int:
    """The config's seed of ``domain`` unless one is given."""
    return env._core.default_seed(domain) if seed is None else int(seed)


_MODES = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}


def _autoreset_mode(mode: Any) -> AutoresetMode:
    """An ``AutoresetMode`` (or its name, any case) that the batch runs."""
    for m, name in _MODES.items():
        if mode == m or str(mode).lower() in (name, m.value.lower(), m.name.lower()):
            return m
    raise ValueError(f"autoreset_mode {mode!r} is not NEXT_STEP or SAME_STEP")


class UavRouteVectorEnv(VectorEnv):
    """``num_envs`` UAVs stepped in lockstep by one Rust call per ``step``.

    Gymnasium 1.x semantics: ``AutoresetMode.NEXT_STEP`` by default (a finished env
    resets on its next step, with reward 0 and no flags, as ``SyncVectorEnv`` does)
    or ``SAME_STEP`` (reset within the step; ``info["final_obs"]`` and
    ``info["final_info"]``). Infos are batched arrays with ``_key`` masks:
    ``raw_obs`` always, ``outcome`` and ``is_success`` for envs whose episode ended.
    ``reset(options={"starts": array (num_envs, 3)})`` starts env i at ``starts[i]``;
    ``options={"reset_mask": bool array}`` resets only those envs.
    """

    def __init__(
        self,
        num_envs: int,
        config: Any = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **overrides: Any,
    ) -> None:
        mode = _autoreset_mode(autoreset_mode)
        self._core = native_batch(num_envs, config, overrides, _MODES[mode])
        self.num_envs = int(num_envs)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.single_observation_space, self.single_raw_observation_space = observation_spaces(
            self._core
        )
        self.single_action_space = spaces.Discrete(len(self._core.action_names))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.action_names: list[str] = self._core.action_names
        self.raw_fields: list[str] = self._core.raw_fields
        self.obs_fields: list[str] = self._core.obs_fields
        self.start_fields: list[str] = self._core.start_fields
        self.config_yaml: str = self._core.config_yaml
        self._same_step = mode == AutoresetMode.SAME_STEP
        self._n_actions = self.single_action_space.n

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed if isinstance(seed, int) else None)
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"{len(seeds)} seeds for num_envs={n}: give one per env")
        options = options or {}
        mask = options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},)")
        starts = options.get("starts")
        if starts is not None:
            starts = np.asarray(starts, dtype=np.float64)
        obs, raw = self._core.reset(seeds, starts, None if mask is None else mask.tolist())
        shown = np.ones(n, dtype=np.bool_) if mask is None else mask.copy()
        raw[~shown] = 0.0
        return obs, {"raw_obs": raw, "_raw_obs": shown}

    def _actions(self, actions: Any) -> np.ndarray:
        a = np.asarray(actions)
        if a.dtype != np.int64:
            if a.dtype.kind not in "iu":
                raise TypeError(
                    f"actions must be integers (maneuver indices 0..{self._n_actions - 1}), "
                    f"got dtype {a.dtype}"
                )
            a = a.astype(np.int64)
        if a.shape != (self.num_envs,):
            raise ValueError(
                f"actions must have shape ({self.num_envs},), one maneuver per env, got {a.shape}"
            )
        return a

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        obs, raw, reward, terminated, truncated, code = self._core.step(self._actions(actions))
        infos: dict[str, Any] = {"raw_obs": raw, "_raw_obs": np.ones(self.num_envs, np.bool_)}
        ended = code >= 0
        if ended.any():
            ends = _end_infos(code, ended)
            if self._same_step:
                final_obs, final_raw = self._core.final_obs()
                fo = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended):
                    fo[i] = final_obs[i]
                final_raw[~ended] = 0.0
                ends = {"raw_obs": final_raw, "_raw_obs": ended.copy(), **ends}
                infos.update(
                    final_obs=fo, _final_obs=ended, final_info=ends, _final_info=ended.copy()
                )
            else:
                infos.update(ends)
        return obs, reward, terminated, truncated, infos

    def flight_states(self) -> np.ndarray:
        """``(num_envs, 6)``: north_m, east_m, altitude_m, speed_mps, theta_rad, psi_rad."""
        return self._core.flight_states()

    def episode_steps(self) -> np.ndarray:
        """``(num_envs,)`` uint32: decisions taken in each env's current episode (0 on
        an episode's first observation; under NEXT_STEP a finished env keeps its final
        count until the step that resets it). The ``steps`` of
        :meth:`uavroute.BaselinePolicy.act`."""
        return np.asarray(self._core.episode_steps(), dtype=np.uint32)

    def episode_starts(self, n: int, seed: int | None = None, domain: str = "eval") -> np.ndarray:
        """Starts of ``domain``; see :meth:`UavRouteEnv.episode_starts`."""
        return self._core.episode_starts(n, _default_seed(self, seed, domain), domain)


def _end_infos(code: np.ndarray, ended: np.ndarray) -> dict[str, Any]:
    """``outcome`` (object array of names) and ``is_success`` with their masks, laid out
    exactly as Gymnasium batches the single env's infos."""
    outcome = np.full(code.shape[0], None, dtype=object)
    outcome[ended] = _OUTCOME_NAMES[code[ended]]
    return {
        "outcome": outcome,
        "_outcome": ended.copy(),
        "is_success": code == 0,
        "_is_success": ended.copy(),
    }
