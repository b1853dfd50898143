#!/usr/bin/env python3
"""Stable-Baselines3 DQN on the Rust batch (uavroute.sb3), then a greedy evaluation on
the episodes `uavroute eval` runs. An example, not a test; docs/python.md records what
it measured.

    .venv/bin/python scripts/examples/sb3_dqn.py [--timesteps 200000] [--envs 16]
"""
import argparse
import time

import numpy as np
from stable_baselines3 import DQN

import uavroute
from uavroute.sb3 import make_sb3_vec_env


def evaluate(model, config, episodes):
    """Greedy success rate and mean decisions to success on the first `episodes`
    evaluation episodes (eval.seed), one env per episode."""
    vec = uavroute.make_vec_env(episodes, config)
    obs, _ = vec.reset(options={"starts": vec.episode_starts(episodes)})
    live = np.ones(episodes, bool)
    outcome = np.full(episodes, None, dtype=object)
    steps = np.zeros(episodes, np.int64)
    while live.any():
        actions, _ = model.predict(obs, deterministic=True)
        obs, _, term, trunc, info = vec.step(actions)
        steps[live] += 1
        done = live & (term | trunc)
        if done.any():
            outcome[done] = info["outcome"][done]
        live &= ~done
    wins = outcome == "success"
    causes = {c: int((outcome == c).sum()) for c in uavroute.OUTCOMES if c != "success"}
    return wins.mean(), steps[wins].mean() if wins.any() else float("nan"), causes


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timesteps", type=int, default=200_000)
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--eval-episodes", type=int, default=1000)
    ap.add_argument("--config", default=None, help="uavroute YAML config (default: built-in defaults)")
    a = ap.parse_args()
    env = make_sb3_vec_env(a.envs, a.config)
    env.seed(a.seed)
    # The uavroute trainer's learner settings where SB3 has them (configs/default.yaml).
    model = DQN(
        "MlpPolicy", env, learning_rate=1e-3, buffer_size=10_000, learning_starts=2000,
        batch_size=64, gamma=0.99, train_freq=4, gradient_steps=1, target_update_interval=2000,
        exploration_fraction=0.25, exploration_final_eps=0.02, max_grad_norm=10,
        policy_kwargs={"net_arch": [64, 64]}, seed=a.seed, verbose=0, device="cpu",
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.timesteps)
    took = time.perf_counter() - t0
    success, steps, causes = evaluate(model, a.config, a.eval_episodes)
    print(f"SB3 DQN, {a.timesteps} env steps on {a.envs} envs, seed {a.seed}: {took:.0f} s "
          f"({a.timesteps / took:,.0f} env steps/s with learning)")
    print(f"greedy on {a.eval_episodes} evaluation episodes: success {success:.2%}, "
          f"mean decisions to success {steps:.1f}, failures {causes}")


if __name__ == "__main__":
    main()
