"""Every es_tasks task as a step-by-step Gymnasium env, on the batch evaluation's own code.

``make_env("pybullet/Hopper", reward="rl")`` (or, once this module is imported,
``gymnasium.make("es_tasks/pybullet-Hopper", reward="rl")``; :func:`gym_id` maps a task name to
its id) returns a :class:`TaskEnv`: ``reset(seed=s)`` starts the episode whose seed is ``s`` in
the batch evaluation (``EvalConditions.episode_seeds``), ``step(action)`` advances it one
control step. Nothing is simulated twice: each family's stepper drives the very objects and
functions the batch evaluation uses (docs/gym_envs.md lists them), so that stepping the env
with a policy gives, step for step, the observations, rewards and episode lengths of the
batched evaluation — bit for bit — when the policy's actions get the same noise
(:meth:`TaskEnv.batch_noise` gives the noise the batch adds to step t of an episode).

Conventions (the batch evaluation's):

- actions are used as given (no clipping here: PyBullet clips them to ±1 for the torques,
  MuJoCo clamps the controls to the actuators' range, the costs see them unclipped);
- ``terminated`` is the task's own end of an episode (a fall, a pole down, a team out of
  energy), ``truncated`` the episode length limit ``max_steps`` (the task's Table 4 value,
  1000, unless given);
- ``info`` holds the step's reward terms and the task's behaviour measures so far (the
  distance travelled ``distance_m`` on PyBullet, the displacement on MuJoCo, ...);
- a ``reset()`` without a seed takes the next episode seed from the env's ``np_random``.

The swarm env steps the whole team: observations [robots, 19], actions [robots, 4].
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

import es_tasks
from es_tasks.action_noise import batch_streams
from es_tasks.normaliser import stats_episodes

NAMESPACE = "es_tasks"
_SEED_LIMIT = 2**63 - 1  # episode seeds are int64 (the seeds of es_optimizer.run.seeds)


def gym_id(task: str) -> str:
    """The Gymnasium id of es_tasks task ``task``: ``pybullet/Hopper`` →
    ``es_tasks/pybullet-Hopper`` (Gymnasium ids allow one ``/``, after the namespace)."""
    return f"{NAMESPACE}/{task.replace('/', '-')}"


Noise = Callable[[int], np.ndarray]


class _Stepper:
    """One task family's step-by-step driver of a task object (see the subclasses)."""

    observation_space: spaces.Box
    action_space: spaces.Box

    def __init__(self, task: Any) -> None:
        self.task = task

    def reset(self, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        raise NotImplementedError

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict[str, Any]]:
        raise NotImplementedError

    def noise(self, noise_key: int, episode_seed: int, std: float, max_steps: int) -> Noise:
        """The action noise the batch evaluation adds at step t of this (candidate, episode)
        pair; locomotion: :class:`es_tasks.action_noise.ActionNoise` in chunks."""
        _, noise = batch_streams(np.array([noise_key]), np.array([[episode_seed]]), 0.0, std,
                                 self.task.act_dim)
        row = np.zeros(1, dtype=np.int64)
        return lambda t: noise(row, t)[0]

    def close(self) -> None:
        """Release what the stepper holds (the PyBullet client)."""


class _PybulletStepper(_Stepper):
    """:meth:`PybulletTask.reset_episode` / :meth:`PybulletTask.step` on the task's world.

    ``info`` is the step's :class:`StepTerms` as a flat dict, read field by field:
    ``dataclasses.asdict`` recurses and deep-copies every value and cost a quarter of a step
    (the terms are floats, ints and a tuple of floats, so a shallow read gives equal values).
    """

    def __init__(self, task: Any) -> None:
        from es_tasks.pybullet.world import StepTerms  # pybullet only where it is used

        super().__init__(task)
        self._terms = tuple(f.name for f in dataclasses.fields(StepTerms))
        self._read_terms = operator.attrgetter(*self._terms)
        bound = np.full(task.obs_dim, 5.0, dtype=np.float32)  # the original clips to ±5
        self.observation_space = spaces.Box(-bound, bound, dtype=np.float32)
        ones = np.ones(task.act_dim, dtype=np.float32)
        self.action_space = spaces.Box(-ones, ones, dtype=np.float32)

    def reset(self, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        return self.task.reset_episode(seed), {"distance_m": 0.0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict[str, Any]]:
        obs, reward, done, terms = self.task.step(action)
        info = dict(zip(self._terms, self._read_terms(terms), strict=True))
        info["distance_m"] = self.task.world.distance_travelled()
        return obs, float(reward), bool(done), info

    def close(self) -> None:
        self.task.close()


class _MujocoStepper(_Stepper):
    """One row of the task's :class:`~es_tasks.mujoco.episodes.MujocoEpisodes`."""

    _ROW = np.zeros(1, dtype=np.int64)

    def __init__(self, task: Any) -> None:
        super().__init__(task)
        inf = np.full(task.obs_dim, np.inf)
        self.observation_space = spaces.Box(-inf, inf, dtype=np.float64)
        self.action_space = spaces.Box(task.action_low.astype(np.float32),
                                       task.action_high.astype(np.float32), dtype=np.float32)
        self.episodes = task.episodes

    def _behaviour(self) -> dict[str, float]:
        shift = self.episodes.displacement()[0]
        return {name: float(v) for name, v in zip(self.task.behaviour_names, shift, strict=True)}

    def reset(self, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        obs = self.episodes.reset(np.array([seed], dtype=np.int64))[0]
        return obs, self._behaviour()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict[str, Any]]:
        outcome = self.episodes.step_reward(self._ROW, action[None])
        obs = self.episodes.observe(self._ROW)[0]
        info: dict[str, Any] = {key: float(v[0]) for key, v in outcome.terms.items()}
        info.update(self._behaviour())
        return obs, float(outcome.reward[0]), bool(outcome.terminated[0]), info


class _DoublePoleStepper(_Stepper):
    """One system of the fused simulator's shared pieces: ``rollout.observe``,
    ``rollout.force_of``, ``dynamics.control_step`` (one lane), ``rollout.failure_of``.

    The action is the network output (plus noise) that the force is made of. The reward is
    1 / max_steps for each step after which the system is within bounds, so the return is the
    batch's fraction balanced (up to the rounding of the sum).
    """

    def __init__(self, task: Any, max_steps: int) -> None:
        from es_tasks.cartpole import rollout
        from es_tasks.cartpole.double_pole import TRACK_EDGE
        from es_tasks.cartpole.dynamics import control_step

        super().__init__(task)
        self._rollout, self._control_step, self._edge = rollout, control_step, TRACK_EDGE
        self.max_steps = max_steps
        inf = np.full(task.obs_dim, np.inf)
        self.observation_space = spaces.Box(-inf, inf, dtype=np.float64)
        ones = np.ones(task.act_dim, dtype=np.float32)
        self.action_space = spaces.Box(-ones, ones, dtype=np.float32)
        v = task.variant
        self._phys = (*map(float, v.pole_masses), *map(float, v.half_lengths))
        self._scale, self._offset = v.force_affine
        self.state = np.zeros((6, 1))
        self._force = np.zeros(1)
        self._acc, self._vel = np.zeros((3, 4, 1)), np.zeros((3, 3, 1))
        self._obs = np.zeros(3)

    def _observe(self) -> np.ndarray:
        self._rollout.observe(self.state, 0, self._obs)
        return self._obs.copy()

    def _info(self, failure: int) -> dict[str, Any]:
        mean_abs_x = self._abs_x / self._steps if self._steps else 0.0
        return {"balanced_steps": self._balanced, "mean_abs_x": mean_abs_x, "failure": failure}

    def reset(self, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        self.state[:, 0] = self.task.initial_states(np.array([seed]))[0]
        self._steps, self._balanced, self._abs_x = 0, 0, 0.0
        return self._observe(), self._info(self._rollout.SURVIVED)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict[str, Any]]:
        self._force[0] = self._rollout.force_of(float(action[0]), self._scale, self._offset)
        self._control_step(self._force, self.state, self._phys, self._acc, self._vel)
        x, t1, t2 = self.state[0, 0], self.state[2, 0], self.state[4, 0]
        self._steps += 1
        self._abs_x += abs(x)
        failure = int(self._rollout.failure_of(x, t1, t2, self._edge,
                                               self.task.variant.failure_angle))
        balanced = failure == self._rollout.SURVIVED
        self._balanced += int(balanced)
        reward = 1.0 / self.max_steps if balanced else 0.0
        return self._observe(), reward, not balanced, self._info(failure)

    def noise(self, noise_key: int, episode_seed: int, std: float, max_steps: int) -> Noise:
        from es_tasks.cartpole.double_pole import noise_draws

        _, streams = stats_episodes(np.array([noise_key]), np.array([episode_seed]), 0.0,
                                    keep_streams=True)
        draws = noise_draws(streams, max_steps)[0, 0]
        return lambda t: std * draws[t : t + 1]


class _SwarmStepper(_Stepper):
    """The team of one episode, on ``rollout.sense_team`` and ``world.world_step``; the
    reward of a step is the food the team delivered in it."""

    def __init__(self, task: Any) -> None:
        from es_tasks.swarm import rollout, world

        super().__init__(task)
        self._rollout, self._world = rollout, world
        p = task.params
        n = p.robots
        shape = (n, task.obs_dim)
        self.observation_space = spaces.Box(np.full(shape, -np.inf), np.full(shape, np.inf),
                                            dtype=np.float64)
        ones = np.ones((n, task.act_dim), dtype=np.float32)
        self.action_space = spaces.Box(-ones, ones, dtype=np.float32)
        self._p, self._energy_steps, self._grid = p.vector(), p.energy_steps, p.grid
        self.pos, self.heading = np.zeros((n, 2)), np.zeros(n)
        self.ticks, self.carried = np.zeros(n, np.int64), np.zeros(n, np.int64)
        self.blue, self.red = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
        self.food = np.zeros((self._grid, self._grid), np.bool_)
        self.energy, self._cos, self._sin = np.zeros(n), np.zeros(n), np.zeros(n)
        self.obs = np.zeros(shape)
        self.counters = np.zeros(4, np.int64)
        self.nest = np.zeros(2)

    def _sense(self) -> np.ndarray:
        self._rollout.sense_team(self.pos, self.heading, self.ticks, self._energy_steps,
                                 self.blue, self.red, self.nest[0], self.nest[1], self._p,
                                 self.energy, self._cos, self._sin, self.obs)
        return self.obs.copy()

    def _info(self) -> dict[str, Any]:
        w, c = self._world, self.counters
        robot_steps = max(1, self.task.params.robots * self._steps)
        return {"food_collected": int(c[w.COLLECTED]), "food_delivered": int(c[w.DELIVERED]),
                "nest_fraction": c[w.IN_NEST] / robot_steps,
                "blocked_fraction": c[w.BLOCKED] / robot_steps}

    def reset(self, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        pos, heading, nests = self.task.initial_conditions(np.array([seed]))
        self.pos[:], self.heading[:], self.nest[:] = pos[0], heading[0], nests[0]
        self.ticks[:] = self._energy_steps
        self.carried[:] = 0
        self.blue[:] = self.red[:] = False
        self.food[:] = True
        self.counters[:] = 0
        self._steps = 0
        return self._sense(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict[str, Any]]:
        w = self._world
        before = int(self.counters[w.DELIVERED])
        actions = np.ascontiguousarray(np.reshape(action, self.action_space.shape),
                                       dtype=np.float64)
        exhausted = w.world_step(actions, self.pos, self.heading, self.ticks, self.carried,
                                 self.blue, self.red, self.food, self.nest[0], self.nest[1],
                                 self._p, self._energy_steps, self.counters)
        self._steps += 1
        done = bool(self.task.params.end_when_exhausted and exhausted == len(self.pos))
        reward = float(int(self.counters[w.DELIVERED]) - before)
        return self._sense(), reward, done, self._info()

    def noise(self, noise_key: int, episode_seed: int, std: float, max_steps: int) -> Noise:
        from es_tasks.swarm.foraging import noise_draws

        _, streams = stats_episodes(np.array([noise_key]), np.array([episode_seed]), 0.0,
                                    keep_streams=True)
        draws = noise_draws(streams, max_steps, len(self.pos))[0, 0]
        return lambda t: std * draws[t]


class TaskEnv(gymnasium.Env):
    """Task ``task`` (an es_tasks registry name) with ``task_options``, one step at a time.

    ``max_steps`` is the episode length limit (default: the task's Table 4 ``max_steps``).
    Attributes: ``task`` (the es_tasks task object whose code it runs), ``episode_seed`` (the
    seed of the current episode), ``steps`` (steps taken in it).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, task: str, max_steps: int | None = None, **task_options: Any) -> None:
        self.task = es_tasks.make(task, **task_options)
        self.task_name, self.task_options = task, dict(task_options)
        self.max_steps = int(max_steps if max_steps is not None
                             else self.task.settings["max_steps"])
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        family = self.task.family
        if family == "pybullet":
            self._stepper: _Stepper = _PybulletStepper(self.task)
        elif family == "mujoco":
            self._stepper = _MujocoStepper(self.task)
        elif family == "cartpole":
            self._stepper = _DoublePoleStepper(self.task, self.max_steps)
        elif family == "swarm":
            self._stepper = _SwarmStepper(self.task)
        else:
            raise ValueError(f"no step-by-step env for the {family!r} family of {task}")
        self.observation_space = self._stepper.observation_space
        self.action_space = self._stepper.action_space
        self.episode_seed: int | None = None
        self.steps = 0

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start the episode of seed ``seed`` (the batch evaluation's episode seed), or of the
        next seed ``np_random`` draws; ``options={"episode_seed": s}`` starts episode ``s``
        without reseeding the env."""
        super().reset(seed=seed)
        if options and "episode_seed" in options:
            episode_seed = int(options["episode_seed"])
        elif seed is not None:
            episode_seed = int(seed)
        else:
            episode_seed = int(self.np_random.integers(_SEED_LIMIT))
        self.episode_seed, self.steps = episode_seed, 0
        return self._stepper.reset(episode_seed)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.episode_seed is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        obs, reward, terminated, info = self._stepper.step(np.asarray(action, dtype=np.float64))
        self.steps += 1
        truncated = not terminated and self.steps >= self.max_steps
        return obs, reward, terminated, truncated, info

    @property
    def stepper(self) -> _Stepper:
        """The family's driver and the simulator state it steps (the MuJoCo episodes, the
        PyBullet task's world, the double pole's ``state``, the swarm's arena arrays), for
        code that reads the episode without stepping it (``es_tasks.render``)."""
        return self._stepper

    def batch_noise(self, noise_key: int, std: float, episode_seed: int | None = None) -> Noise:
        """``noise(t)``: the action noise (std ``std``) the batch evaluation adds at step t of
        the episode ``episode_seed`` (default: the current one) of the candidate whose noise
        key is ``noise_key``: add it to the policy's action to replay a batch episode."""
        seed = self.episode_seed if episode_seed is None else episode_seed
        if seed is None:
            raise ValueError("no episode: reset() first or give episode_seed")
        return self._stepper.noise(int(noise_key), int(seed), float(std), self.max_steps)

    def close(self) -> None:
        self._stepper.close()


def make_env(task: str, max_steps: int | None = None, **task_options: Any) -> TaskEnv:
    """The step-by-step env of es_tasks task ``task`` with ``task_options`` (see
    :class:`TaskEnv`); a plain top-level function, so a vectorised env can pickle it."""
    return TaskEnv(task, max_steps=max_steps, **task_options)


#: The families simulated step by step (the ``load`` family only sleeps: no env).
SIMULATED_FAMILIES = ("pybullet", "mujoco", "cartpole", "swarm")


def simulated_tasks() -> list[str]:
    """The registered tasks that have a step-by-step env."""
    return [name for name in es_tasks.names() if es_tasks.family_of(name) in SIMULATED_FAMILIES]


def register_envs() -> list[str]:
    """Register every simulated task with Gymnasium as :func:`gym_id` (idempotent); the ids."""
    ids = []
    for name in simulated_tasks():
        env_id = gym_id(name)
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="es_tasks.gym_env:make_env",
                               kwargs={"task": name})
        ids.append(env_id)
    return ids


IDS = register_envs()
