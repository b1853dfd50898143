"""uavroute: fixed-wing UAV route guidance (the PER-DDQN task) as Gymnasium envs, with
the trainer's baselines, evaluation report and minimum-time references.

The environment batch, the baselines and the evaluation are the trainer's own Rust
code (crate ``uavroute-sim``), so an episode here is the episode ``uavroute train`` /
``uavroute eval`` fly, and a report the report ``uavroute eval`` writes, bit for bit.
No torch is needed to import or use this module.

>>> import uavroute
>>> env = uavroute.make_env(reward__step_cost=0.5)            # a gymnasium.Env
>>> venv = uavroute.make_vec_env(1024, "configs/default.yaml")  # a gymnasium VectorEnv
>>> from uavroute.sb3 import make_sb3_vec_env                # Stable-Baselines3 VecEnv
>>> uavroute.evaluate("pursuit", episodes=1000)["success_rate"]   # uavroute eval's report
>>> uavroute.reference_times(episodes=1000)                  # minimum-time references, s
>>> uavroute.BaselinePolicy("pursuit").act(info["raw_obs"])  # the baselines, step by step
"""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium.vector import AutoresetMode

from .baselines import (BASELINES, BaselinePolicy, baselines, evaluate, lost_on_the_way, mcnemar_exact,
                        reference_times, rolling_verdicts, rolling_witness)
from .envs import OUTCOMES, UavRouteEnv, UavRouteVectorEnv
from .policy import Policy, load_policy

__all__ = [
    "BASELINES",
    "ENV_ID",
    "OUTCOMES",
    "Policy",
    "BaselinePolicy",
    "UavRouteEnv",
    "UavRouteVectorEnv",
    "baselines",
    "evaluate",
    "load_policy",
    "lost_on_the_way",
    "make_env",
    "make_vec_env",
    "mcnemar_exact",
    "reference_times",
    "rolling_verdicts",
    "rolling_witness",
]
__version__ = "0.1.0"

ENV_ID = "uavroute/RouteGuidance-v0"
"""``gymnasium.make(ENV_ID, **kwargs)`` / ``gymnasium.make_vec(ENV_ID, n, vectorization_mode="vector_entry_point")``."""

gymnasium.register(
    ENV_ID,
    entry_point="uavroute.envs:UavRouteEnv",
    vector_entry_point="uavroute.envs:UavRouteVectorEnv",
    disable_env_checker=False,
)

gymnasium.register(
    "uavroute/RouteGuidanceJSBSim-v0",
    entry_point="uavroute.jsbsim.env:JSBSimRouteEnv",
    disable_env_checker=False,
)
"""The same task flown by JSBSim's F-16 (``uavroute.jsbsim.make_env``; needs ``jsbsim``)."""


def make_env(config: Any = None, **overrides: Any) -> UavRouteEnv:
    """One env. ``config``: None (built-in defaults), a YAML file path, or a dict of
    the config tree; ``overrides``: ``section__key=value`` (or ``**{"section.key": v}``),
    as ``uavroute train --set section.key=value``. Bad keys or values raise
    ``ValueError`` naming the key; a missing file ``FileNotFoundError``."""
    return UavRouteEnv(config, **overrides)


def make_vec_env(
    num_envs: int,
    config: Any = None,
    autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    **overrides: Any,
) -> UavRouteVectorEnv:
    """``num_envs`` envs stepped by one Rust call: a ``gymnasium.vector.VectorEnv``.
    ``config`` and ``overrides`` as in :func:`make_env`; ``env.num_envs`` of the config
    is not used (the trainer's batch size), ``num_envs`` is."""
    return UavRouteVectorEnv(num_envs, config, autoreset_mode, **overrides)
