"""The PyBullet locomotion tasks: candidates and episodes one after another on one client.

A task owns one DIRECT physics client with its robot loaded once
(:class:`~es_tasks.pybullet.world.BulletWalker`); every episode restores the saved state
instead of reloading. Episodes run sequentially because pybullet steps one world at a time:
putting several robots in one world would couple their solver and break the bit-identity with
the original env (and with a candidate evaluated alone).

Per step: the raw observation feeds the statistics (if the episode was sampled), is normalised
and goes through the policy; the action gets ``action_noise`` × N(0, 1) from the candidate's
stream (after the sampling draw). The env clips actions to ±1 for the torques, while the costs
see the unclipped action, as in the original. The behaviour measure ``distance_m`` is the
torso's displacement toward the target over the episode (the paper's "performance").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from es_tasks.action_noise import ActionNoise, batch_streams
from es_tasks.base import BatchResult, EvalConditions, Normaliser, Task
from es_tasks.inputs import batch_inputs
from es_tasks.locomotion_settings import settings_for
from es_tasks.normaliser import ObsSums, normalise
from es_tasks.policies import make_policy
from es_tasks.pybullet.episode import fast_episodes, fused_policy
from es_tasks.pybullet.rewards import HUMANOID_INIT_RANGE, reward_function
from es_tasks.pybullet.robots import ROBOTS, cheetah_es_fallen
from es_tasks.pybullet.world import INIT_RANGE, BulletWalker, StepTerms


class PybulletTask(Task):
    """``pybullet/<robot>`` with reward ``"es"`` (paper §5, default) or ``"rl"`` (original).

    Options (see :mod:`es_tasks.pybullet.rewards` for the authors' code behind each):

    - ``init_range``: half-width (rad, ≥ 0) of the joints' initial angles; by default 0.1
      (the original) except for the Humanoid's ``table3`` and ``feet_cost`` ES variants,
      whose code draws U(±0.03).
    - ``es_variant`` (Humanoid, ``reward="es"`` only): ``"text"`` (default), ``"table3"`` or
      ``"feet_cost"``.
    - ``es_termination`` (HalfCheetah, ``reward="es"`` only): ``True`` ends the episode as
      the authors' ES code does (torso below 0.3, pitch beyond ±1, a shin or thigh on the
      floor); ``False`` (default) never ends it early, like the original.
    """

    family = "pybullet"
    behaviour_names = ("distance_m",)

    def __init__(
        self,
        robot: str,
        reward: str = "es",
        init_range: float | None = None,
        es_variant: str | None = None,
        es_termination: bool | None = None,
    ) -> None:
        spec = ROBOTS[robot]
        self.name = f"pybullet/{robot}"
        self.reward = reward
        self._reward = reward_function(robot, reward, es_variant)
        self.es_variant = es_variant if es_variant is not None else (
            "text" if robot == "Humanoid" and reward == "es" else None
        )  # fmt: skip
        self.es_termination = self._termination_option(robot, reward, es_termination)
        default_range = HUMANOID_INIT_RANGE.get(self.es_variant or "", INIT_RANGE)
        self.init_range = _init_range(init_range, default_range)
        self.obs_dim, self.act_dim = spec.obs_dim, spec.act_dim
        # the torques clip actions to ±1: a ``bins`` output spans that (and a deployed
        # controller must know it, es_evaluators.deploy)
        self.action_low, self.action_high = -np.ones(self.act_dim), np.ones(self.act_dim)
        self.settings = settings_for(self.name)
        self.world = BulletWalker(spec, cheetah_es_fallen if self.es_termination else None)
        self._fast = fast_episodes(self.world, self._reward)  # None: the Python loop only

    def _termination_option(self, robot: str, reward: str, value: bool | None) -> bool:
        if value is None:
            return False
        if robot != "HalfCheetah":
            raise ValueError(
                f"es_termination is an option of pybullet/HalfCheetah only, not of {self.name} "
                f"(got es_termination={value!r})"
            )
        if not isinstance(value, bool | np.bool_):
            raise ValueError(f"es_termination must be true or false, got {value!r}")
        if reward == "rl":
            raise ValueError(
                f"es_termination={value!r} configures the ES reward; it cannot go with "
                "reward='rl' (the original env never ends a HalfCheetah episode early)"
            )
        return bool(value)

    def close(self) -> None:
        """Release the physics client."""
        self.world.close()

    def evaluate(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], conditions: EvalConditions
    ) -> BatchResult:
        inputs = batch_inputs(self, genomes, policy_spec, conditions)
        c = inputs.conditions
        genomes, seeds = inputs.genomes, inputs.row_seeds
        k, e, d = len(genomes), seeds.shape[1], self.obs_dim
        sampled, noise = batch_streams(
            c.noise_keys, seeds, c.obs_sample_probability, c.action_noise, self.act_dim
        )
        sampled = inputs.sampled(sampled)
        returns = np.zeros((k, e))
        steps = np.zeros((k, e), dtype=np.int64)
        distance = np.zeros((k, e, 1))
        obs_sum, obs_sumsq = np.zeros((k, e, d)), np.zeros((k, e, d))
        obs_count = np.zeros((k, e))
        for i in range(k):
            policy = make_policy(policy_spec, d, self.act_dim, genomes[i : i + 1],
                                 self.action_low, self.action_high)
            for j in range(e):
                policy.reset((1,))
                row = np.array([i * e + j])
                episode = self._episode(
                    policy, seeds[i, j], row, noise, c.max_steps, c.normaliser,
                    bool(sampled[i, j]),
                )
                returns[i, j], steps[i, j], distance[i, j, 0] = episode[:3]
                obs_sum[i, j], obs_sumsq[i, j], obs_count[i, j] = episode[3:]
        sums = ObsSums(sampled, d)
        sums.add_episode_sums(obs_sum, obs_sumsq, obs_count)
        return BatchResult.observed(returns, steps, self.behaviour_names, distance, sums,
                                    {"reward": self.reward})

    def _episode(
        self,
        policy: Any,
        seed: int,
        row: np.ndarray,
        noise: ActionNoise,
        max_steps: int,
        normaliser: Normaliser | None,
        sampled: bool,
    ) -> tuple[float, int, float, np.ndarray, np.ndarray, float]:
        """One episode: (return, steps, distance, obs sum, obs sum of squares, obs count).

        A feed-forward policy runs the compiled loop of :mod:`es_tasks.pybullet.episode`
        (the same numbers); any other policy, or a world without it, the Python loop below.
        """
        if self._fast is not None and fused_policy(policy):
            return self._fast.run(policy, seed, self.init_range, int(row[0]), noise, max_steps,
                                  normaliser, sampled)  # fmt: skip
        obs = self.reset_episode(seed)
        total, n_steps = 0.0, 0
        obs_sum, obs_sumsq = np.zeros(self.obs_dim), np.zeros(self.obs_dim)
        # a feed-forward policy's act_row is act() on one observation without the reshapes;
        # ActionNoise.row is noise(row, t)[0] without the fancy indexing (same numbers)
        act_row = getattr(policy, "act_row", None)
        if act_row is None:
            act_row = lambda x: policy.act(x[None, None])[0, 0]  # noqa: E731
        noise_row, r = noise.row, int(row[0])
        for t in range(max_steps):
            raw = obs.astype(np.float64)
            if sampled:
                obs_sum += raw
                obs_sumsq += raw * raw
            action = act_row(normalise(raw, normaliser)) + noise_row(r, t)
            obs, reward, done, _ = self.step(action)
            total += reward
            n_steps += 1
            if done:
                break
        count = float(n_steps) if sampled else 0.0
        return total, n_steps, self.world.distance_travelled(), obs_sum, obs_sumsq, count

    def reset_episode(self, seed: int) -> np.ndarray:
        """Start the episode of ``seed`` on the task's world; its first observation (float32).

        The one reset of an episode, shared by :meth:`evaluate` and the step-by-step
        Gymnasium env (:mod:`es_tasks.gym_env`), so both start from the same state.
        """
        return self.world.reset(seed, self.init_range)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, StepTerms]:
        """One control step of the current episode: (observation, reward, done, terms).

        ``action`` is used as given (float64; clipped to ±1 for the torques only); the reward
        is this task's (``rl`` or ``es``) of the step's terms. The batch evaluation and the
        Gymnasium env both step through here, so they cannot drift apart.
        """
        obs, done, terms = self.world.step(action)
        return obs, self._reward(terms), done, terms


def _init_range(value: float | None, default: float) -> float:
    """The joints' initial half-range: ``value`` checked, or ``default`` when None."""
    if value is None:
        return float(default)
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"init_range must be a number of radians, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"init_range must be finite and >= 0, got {value!r}")
    return float(value)


def make_hopper(reward: str = "es", **options: Any) -> PybulletTask:
    """``pybullet/Hopper`` (HopperBulletEnv)."""
    return PybulletTask("Hopper", reward, **options)


def make_half_cheetah(reward: str = "es", **options: Any) -> PybulletTask:
    """``pybullet/HalfCheetah`` (HalfCheetahBulletEnv); option ``es_termination``."""
    return PybulletTask("HalfCheetah", reward, **options)


def make_ant(reward: str = "es", **options: Any) -> PybulletTask:
    """``pybullet/Ant`` (AntBulletEnv)."""
    return PybulletTask("Ant", reward, **options)


def make_walker2d(reward: str = "es", **options: Any) -> PybulletTask:
    """``pybullet/Walker2d`` (Walker2DBulletEnv)."""
    return PybulletTask("Walker2d", reward, **options)


def make_humanoid(reward: str = "es", **options: Any) -> PybulletTask:
    """``pybullet/Humanoid`` (HumanoidBulletEnv); option ``es_variant``."""
    return PybulletTask("Humanoid", reward, **options)
