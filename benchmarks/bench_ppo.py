"""PPO env-steps/s: stable-baselines3 on our env against pybullet_envs_gymnasium's, same robot.

The target (ours / original ≥ 1.0) is about the env: how fast PPO gets its experience
from ours compared with the original env of the same robot. A whole PPO update is a rollout
(SB3's ``collect_rollouts``: 2048 env steps through the vectorised envs and the policy) and
then 10 epochs of training on it; the training costs the same on both envs (same network,
same batch) and takes most of an update's time on a small machine, so the whole-update ratio
is diluted toward 1 by a part the env has nothing to do with. This script reports both,
measured on the same updates:

- **rollout** — env-steps/s of ``collect_rollouts`` alone (the envs, the subprocess pipes, the
  monitor and normaliser wrappers, the policy's forward pass): what the target is about;
- **whole update** — env-steps/s of rollout + training (what a PPO run sees);
- **raw env** — one env in this process stepped with fixed random actions, no SB3 at all
  (what the 1.6–1.8× of "our stepping" refers to).

Both learners get the same settings (es_optimizer.ppo's baselines defaults: 2048 steps per
update over ``--envs`` envs in subprocesses, VecMonitor + VecNormalize, 2 × 64 tanh MLP, one
torch thread) and live in this process side by side, interleaved over ``--rounds`` rounds so
that a busy machine slows both alike; the median round is printed. The original env is
``HopperBulletEnv-v0`` etc. with the RL reward, ours ``pybullet/<robot>`` with ``reward: rl``
(the same reward, bit for bit). Prints figures, asserts nothing::

    .venv/bin/python benchmarks/bench_ppo.py --robot Hopper --envs 2 --rounds 3
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import torch

from es_optimizer.ppo.options import resolve_options
from es_optimizer.ppo.trainer import PPOTrainer
from es_tasks.gym_env import make_env

ORIGINAL = {"Hopper": "HopperBulletEnv-v0", "HalfCheetah": "HalfCheetahBulletEnv-v0",
            "Ant": "AntBulletEnv-v0", "Walker2d": "Walker2DBulletEnv-v0",
            "Humanoid": "HumanoidBulletEnv-v0"}


def original_env(env_id: str) -> gymnasium.Env:
    """pybullet_envs_gymnasium's env as ``gymnasium.make`` builds it (1000-step limit)."""
    import pybullet_envs_gymnasium  # noqa: F401  (registers the ids)

    return gymnasium.make(env_id)


def our_env(robot: str) -> gymnasium.Env:
    return make_env(f"pybullet/{robot}", 1000, reward="rl")


class Timed:
    """A PPO learner whose rollout and training seconds are summed separately: the model's
    ``collect_rollouts`` and ``train`` are wrapped on the instance, so
    :meth:`PPOTrainer.update` runs unchanged."""

    def __init__(self, learner: PPOTrainer) -> None:
        self.learner = learner
        self.seconds = {"rollout": 0.0, "train": 0.0}
        model = learner.model
        model.collect_rollouts = self._timed("rollout", model.collect_rollouts)
        model.train = self._timed("train", model.train)

    def _timed(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[part] += time.perf_counter() - t0
        return call

    def round(self, updates: int) -> tuple[float, float]:
        """(rollout, whole-update) env-steps/s over ``updates`` updates."""
        start, before = self.learner.steps_used, dict(self.seconds)
        for _ in range(updates):
            self.learner.update()
        steps = self.learner.steps_used - start
        rollout = self.seconds["rollout"] - before["rollout"]
        train = self.seconds["train"] - before["train"]
        return steps / rollout, steps / (rollout + train)


def trainer(robot: str, envs: int, original: bool) -> PPOTrainer:
    """The PPO learner on our env or, with ``original``, on pybullet_envs_gymnasium's."""
    factory = functools.partial(original_env, ORIGINAL[robot]) if original else None
    return PPOTrainer(f"pybullet/{robot}", {"reward": "rl"}, resolve_options({"n_envs": envs}),
                      seed=1, max_steps=1000, normalise=True, total_steps=10**9,
                      behaviour_names=() if original else ("distance_m",),
                      env_factory=factory)


def raw_rate(env: gymnasium.Env, actions: np.ndarray) -> float:
    """Env-steps/s of ``env`` stepped with ``actions`` (resetting at each episode's end)."""
    env.reset(seed=1)
    t0 = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="Hopper", choices=sorted(ORIGINAL))
    parser.add_argument("--envs", type=int, default=2)
    parser.add_argument("--updates", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--raw-steps", type=int, default=4000)
    args = parser.parse_args()
    torch.set_num_threads(1)

    raw_envs = {"ours": our_env(args.robot), "original": original_env(ORIGINAL[args.robot])}
    space = raw_envs["ours"].action_space
    actions = np.random.default_rng(0).uniform(space.low, space.high,
                                               (args.raw_steps, space.shape[0]))
    raw: dict[str, list[float]] = {name: [] for name in raw_envs}
    for env in raw_envs.values():
        raw_rate(env, actions[:200])  # warm up
    for _ in range(args.rounds):
        for name, env in raw_envs.items():
            raw[name].append(raw_rate(env, actions))
    for env in raw_envs.values():
        env.close()

    learners = {"ours": Timed(trainer(args.robot, args.envs, False)),
                "original": Timed(trainer(args.robot, args.envs, True))}
    rates: dict[str, dict[str, list[float]]] = {n: {"rollout": [], "update": []}
                                                for n in learners}
    try:
        for t in learners.values():  # warm up: first rollout, numba, imports
            t.learner.update()
        for _ in range(args.rounds):
            for name, t in learners.items():
                rollout, update = t.round(args.updates)
                rates[name]["rollout"].append(rollout)
                rates[name]["update"].append(update)
    finally:
        for t in learners.values():
            t.learner.close()

    def median(name: str, part: str) -> float:
        return statistics.median(rates[name][part])

    print(f"PPO on pybullet {args.robot} (reward rl) against {ORIGINAL[args.robot]}: "
          f"{args.envs} envs in subprocesses, 2048 steps per update, median of {args.rounds} "
          f"interleaved rounds of {args.updates} updates (env-steps/s):")
    print(f"  {'':22} {'ours':>8} {'original':>9} {'ours / original':>16}")
    for label, part in (("rollout (collect)", "rollout"), ("whole update", "update")):
        ours, theirs = median("ours", part), median("original", part)
        print(f"  {label:22} {ours:8.0f} {theirs:9.0f} {ours / theirs:16.2f}")
    ours, theirs = statistics.median(raw["ours"]), statistics.median(raw["original"])
    print(f"  {'raw env, 1 process':22} {ours:8.0f} {theirs:9.0f} {ours / theirs:16.2f}")
    print("  target: rollout ratio >= 1.0 (the env's share); the whole update adds the same "
          "training time to both")


if __name__ == "__main__":
    main()
