"""The trainer's classical baselines, evaluation and minimum-time references, from Python.

Nothing here is a Python copy: each call runs the Rust code of ``uavroute eval``
(crate ``uavroute-sim``: ``policy``, ``evaluate::rollout``, ``evaluate::reference``,
``evaluate::report``), so the numbers are the binary's, bit for bit (tested).

>>> import uavroute
>>> uavroute.baselines()                                   # ['pursuit', 'random']
>>> r = uavroute.evaluate("pursuit", episodes=1000)        # eval.json's report + episodes
>>> r["successes"], r["failures"], r["steps"][:5]
>>> t = uavroute.reference_times(episodes=1000)            # s, NaN where unwinnable
>>> p = uavroute.BaselinePolicy("pursuit")                 # step by step on a vector env
>>> actions = p.act(info["raw_obs"], venv.episode_steps())
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import _native
from ._config import config_source, override_strings

BASELINES: tuple[str, ...] = tuple(_native.BASELINES)
"""Every built-in baseline, in report order (not all apply to every task)."""


def _count(name: str, v: int | None) -> int | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
        raise TypeError(f"{name} must be a non-negative int or None, got {v!r}")
    return int(v)


def _dir(d: str | os.PathLike[str] | None) -> str | None:
    return None if d is None else os.fspath(d)


def baselines(config: Any = None, **overrides: Any) -> list[str]:
    """The baselines that apply to the config's task, in report order: ``pursuit`` and
    ``random`` always, ``shielded_pursuit`` with roll dynamics in calm air, ``wind_pursuit``
    with wind, ``dubins`` with the approach heading (what ``uavroute eval --baselines``
    adds). ``config`` and ``overrides`` as in :func:`uavroute.make_env`; an env of this
    module stands for its config."""
    path, text = config_source(config)
    return list(_native.baselines(path, text, override_strings(overrides)))


def evaluate(
    policy: str,
    config: Any = None,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    reference: bool = True,
    cache_dir: str | os.PathLike[str] | None = None,
    **overrides: Any,
) -> dict[str, Any]:
    """Baseline ``policy`` (a name of :func:`baselines`) on the evaluation episodes,
    exactly as ``uavroute eval --policy NAME [--config C] [--set k=v] --episodes N
    --seed S`` flies it (episodes of domain ``eval`` under ``seed``, ``eval.num_envs``
    envs in lockstep; defaults ``eval.episodes`` and ``eval.seed``).

    Returns the fields of that ``eval.json`` report (``policy``, ``episodes``,
    ``successes``, ``success_rate``, ``success_ci95``, ``failures``,
    ``steps_to_success``, ``mean_return``, ``reference``; ``latency`` is None) and
    the episodes, in list order:

    - ``outcomes``: object array of outcome names; ``steps`` (int64) and ``returns``
      (float64) per episode;
    - ``reference_times``: minimum-time reference per episode, s, NaN where no path can
      win (None with ``reference=False``, which skips it, as ``--no-reference``);
    - ``starts`` ``(episodes, len(start_fields))`` and ``start_fields``;
    - ``seed`` and ``config_hash`` (those of ``eval.json``'s document).

    ``cache_dir``: reuse and fill a reference cache folder, e.g. the one ``uavroute
    eval`` keeps (``<logging.runs_dir>/.reference-cache``). The random baseline draws
    from the stream of the evaluation seed in effect (``seed`` or ``eval.seed``).
    """
    if not isinstance(policy, str):
        raise TypeError(f"policy must be a baseline name ({', '.join(BASELINES)}), got {policy!r}")
    path, text = config_source(config)
    out = _native.evaluate(
        policy, path, text, override_strings(overrides), _count("episodes", episodes),
        _count("seed", seed), bool(reference), _dir(cache_dir),
    )
    names = np.array(out.pop("outcome_names"), dtype=object)
    out["outcomes"] = names[out.pop("outcome_codes")]
    return out


def lost_on_the_way(
    config: Any = None,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    horizon: int = 25,
    budget: int = 10_000_000,
    **overrides: Any,
) -> list[str]:
    """For each evaluation episode (the first ``episodes`` under ``seed``), ``"lost"``
    when every sequence of the task's maneuvers from its start enters a no-fly zone or
    leaves the area within ``horizon`` decisions before completing it (no policy of this
    task completes it), ``"not_proven"`` when some sequence survives them, ``"undecided"``
    when the search flew more than ``budget`` decisions. Level maneuvers, calm air and
    instant bank only (``ValueError`` otherwise)."""
    path, text = config_source(config)
    if horizon < 1 or budget < 1:
        raise ValueError(f"horizon and budget must be >= 1, got {horizon} and {budget}")
    return _native.lost_on_the_way(
        path, text, override_strings(overrides), _count("episodes", episodes), _count("seed", seed), horizon, budget,
    )


def reference_times(
    config: Any = None,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    starts: Any = None,
    cache_dir: str | os.PathLike[str] | None = None,
    **overrides: Any,
) -> np.ndarray:
    """Minimum-time reference of each episode, s (float64; NaN where no path can win):
    the reference ``uavroute eval`` compares with (the approach reference with the
    approach scenario), on the first ``episodes`` evaluation episodes under ``seed``
    (defaults ``eval.episodes``, ``eval.seed``) or on the rows of ``starts``
    (``(n, len(start_fields))``, as ``env.episode_starts`` gives). ``cache_dir`` as in
    :func:`evaluate` (evaluation episodes only)."""
    path, text = config_source(config)
    if starts is not None:
        starts = np.ascontiguousarray(starts, dtype=np.float64)
        if starts.ndim != 2:
            raise ValueError(f"starts must be a 2-d array (n, len(start_fields)), got shape {starts.shape}")
    return _native.reference_times(
        path, text, override_strings(overrides), _count("episodes", episodes),
        _count("seed", seed), starts, _dir(cache_dir),
    )


def rolling_verdicts(
    config: Any = None,
    *,
    episodes: int | None = None,
    seed: int | None = None,
    fitted: bool = False,
    cache_dir: str | os.PathLike[str] | None = None,
    **overrides: Any,
) -> list[str | None]:
    """The lag-aware reference of each evaluation episode (what ``uavroute eval``
    reports with roll dynamics): ``"winnable"`` (a witness sequence wins it),
    ``"unwinnable"`` (every decision sequence of a rolling aircraft fails),
    ``"undecided"`` (the search's budget ran out), or ``None`` where the minimum-time
    reference cannot win it. The roll model is the config's ``scenario.roll`` (which
    must be on), or with ``fitted=True`` the fit to the JSBSim F-16 for every episode.
    ``cache_dir`` as in :func:`evaluate`."""
    path, text = config_source(config)
    return _native.rolling_verdicts(
        path, text, override_strings(overrides), _count("episodes", episodes),
        _count("seed", seed), bool(fitted), _dir(cache_dir),
    )


def rolling_witness(episode: int, config: Any = None, *, seed: int | None = None, fitted: bool = False,
                    **overrides: Any) -> tuple[str, list[int] | None]:
    """The lag-aware search on evaluation episode ``episode`` (see :func:`rolling_verdicts`):
    its verdict and, when ``"winnable"``, the witness — one action per decision that wins
    the episode in the searched roll model, to replay elsewhere (the JSBSim env)."""
    path, text = config_source(config)
    return _native.rolling_witness(int(episode), path, text, override_strings(overrides),
                                   _count("seed", seed), bool(fitted))


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for ``b`` and ``c`` discordant episodes (those
    only one of two policies wins on the same starts): the paired test of
    ``uavroute eval``'s report (``evaluate::report::mcnemar_exact``), the binomial test
    ``min(1, 2·P(X ≤ min(b, c)))`` with X ~ Bin(b + c, ½)."""
    b, c = _count("b", b), _count("c", c)
    return _native.TaskCore.mcnemar_exact(b, c)


class BaselinePolicy:
    """Baseline ``name`` (see :func:`baselines`) acting on raw observations from Python:
    the Rust policy ``uavroute eval`` flies, so on the same observations it picks the
    same maneuvers.

    ``config`` and ``overrides`` as in :func:`uavroute.make_env` (an env stands for its
    own config: ``BaselinePolicy("pursuit", env)``); ``seed`` (default ``eval.seed``)
    seeds ``random``.

    >>> venv = uavroute.make_vec_env(64)
    >>> policy = uavroute.BaselinePolicy("pursuit", venv)
    >>> _, info = venv.reset(seed=0)
    >>> _, r, term, trunc, info = venv.step(policy.act(info["raw_obs"], venv.episode_steps()))
    """

    def __init__(self, name: str, config: Any = None, *, seed: int | None = None, **overrides: Any) -> None:
        path, text = config_source(config)
        self._core = _native.Baseline(name, path, text, override_strings(overrides), _count("seed", seed))
        self.name: str = self._core.name
        self.raw_fields: list[str] = self._core.raw_fields
        self.action_names: list[str] = self._core.action_names

    def act(self, raw_obs: Any, steps: Any = None) -> Any:
        """Maneuver indices for raw observations: ``raw_obs`` ``(n, len(raw_fields))``
        (a vector env's ``info["raw_obs"]``) gives an int64 array ``(n,)``; one row
        ``(len(raw_fields),)`` (a single env's) gives an int.

        ``steps``: decisions taken so far in each env's episode (``env.episode_steps()``);
        a 0 begins a new episode, as :meth:`begin_episode` does. The baselines with
        per-episode state read it (``dubins``, the route planners, and
        ``shielded_pursuit``, which keeps its command in flight). Without it the policy
        counts its own calls since each env's :meth:`begin_episode`, so call that when
        an env starts an episode.
        Rows are envs: env i must stay row i (``random`` draws one action per row, in
        row order, from one stream)."""
        raw = np.asarray(raw_obs)
        one = raw.ndim == 1
        raw = np.ascontiguousarray(raw.reshape(1, -1) if one else raw, dtype=np.float32)
        if raw.ndim != 2:
            raise ValueError(f"raw_obs must be (n, {len(self.raw_fields)}) or ({len(self.raw_fields)},), got shape {raw.shape}")
        if steps is not None:
            s = np.asarray(steps)
            if s.dtype.kind not in "iu" or (s < 0).any():
                raise TypeError(f"steps must be non-negative integers, got {steps!r}")
            steps = np.ascontiguousarray(s.reshape(-1), dtype=np.uint32)
        actions = self._core.act(raw, steps)
        return int(actions[0]) if one else actions

    def begin_episode(self, env: int = 0) -> None:
        """Env (row) ``env`` starts a new episode: call before its first :meth:`act`
        when not passing ``steps`` (a planning baseline drops its plan)."""
        self._core.begin_episode(int(env))

    def __call__(self, raw_obs: Any, steps: Any = None) -> Any:
        return self.act(raw_obs, steps)

    def __repr__(self) -> str:
        return f"BaselinePolicy({self.name!r})"
