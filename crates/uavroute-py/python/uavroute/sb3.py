"""The Rust batch as a Stable-Baselines3 ``VecEnv`` (SB3 does not take Gymnasium
vector envs). SB3's semantics are Gymnasium's ``SAME_STEP``: a finished env is reset
inside ``step_wait``, its last observation in ``infos[i]["terminal_observation"]``
and a time-out flagged by ``infos[i]["TimeLimit.truncated"]`` (so SB3 bootstraps it).
``infos[i]["is_success"]`` feeds SB3's success-rate logging.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from ._config import native_batch, observation_spaces
from .envs import OUTCOMES


class UavRouteVecEnv(VecEnv):
    """``num_envs`` UAVs in one Rust batch, for SB3 algorithms (DQN, PPO, A2C, ...)."""

    def __init__(self, num_envs: int, config: Any = None, **overrides: Any) -> None:
        self._core = native_batch(num_envs, config, overrides, "same_step")
        obs_space, self.raw_observation_space = observation_spaces(self._core)
        self.render_mode = None
        super().__init__(num_envs, obs_space, spaces.Discrete(len(self._core.action_names)))
        self.action_names: list[str] = self._core.action_names
        self.raw_fields: list[str] = self._core.raw_fields
        self.obs_fields: list[str] = self._core.obs_fields
        self.config_yaml: str = self._core.config_yaml
        self._actions = np.zeros(num_envs, dtype=np.int64)

    def reset(self) -> np.ndarray:
        starts = None
        if any("start" in o for o in self._options):
            if not all("start" in o for o in self._options):
                raise ValueError("set_options: give a 'start' for every env or for none")
            starts = np.array([o["start"] for o in self._options], dtype=np.float64)
        obs, raw = self._core.reset(list(self._seeds), starts)
        self.reset_infos = [{"raw_obs": raw[i]} for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions)
        if a.dtype.kind not in "iu":
            raise TypeError(f"actions must be integers (maneuver indices), got dtype {a.dtype}")
        a = a.reshape(-1) if a.size == self.num_envs else a
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {np.shape(actions)}")
        self._actions = a.astype(np.int64)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, _raw, reward, terminated, truncated, code = self._core.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(dones)
        if ended.size:
            final_obs, final_raw = self._core.final_obs()
            for i in ended:
                infos[i] = {
                    "terminal_observation": final_obs[i],
                    "TimeLimit.truncated": bool(truncated[i]),
                    "raw_obs": final_raw[i],
                    "outcome": OUTCOMES[code[i]],
                    "is_success": bool(code[i] == 0),
                }
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"the uavroute batch has no per-env attribute '{attr_name}' to set")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        raise AttributeError(f"the uavroute batch has no per-env method '{method_name}'")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


def make_sb3_vec_env(num_envs: int = 16, config: Any = None, **overrides: Any) -> UavRouteVecEnv:
    """An SB3 ``VecEnv`` over ``num_envs`` Rust envs; config as :func:`uavroute.make_env`."""
    return UavRouteVecEnv(num_envs, config, **overrides)
