"""The MuJoCo locomotion tasks: a batch of candidates × episodes simulated in lock-step.

Every step runs one policy evaluation for all running episodes of the batch
(:class:`~es_tasks.mujoco.actor.RunningPolicies`: finished candidates drop out of it), one
Python loop of ``mj_step`` calls over them (:class:`~es_tasks.mujoco.batch.BatchSim`), and
vectorised observations and rewards. Episodes that terminate drop out of the loop.

Per step of an episode: the raw observation feeds the statistics (if the episode was sampled),
is normalised, goes through the policy; the action gets ``action_noise`` × N(0, 1) from the
candidate's stream (drawn after the sampling draw) and is applied unclipped, as gymnasium
does (MuJoCo clamps the controls to the actuators' range, the control cost sees the raw
action). The behaviour measure is the displacement of the rewarded position over the episode
(x, and y where the robot is not planar).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_tasks.action_noise import batch_streams
from es_tasks.base import BatchResult, EvalConditions, Task
from es_tasks.inputs import batch_inputs
from es_tasks.locomotion_settings import settings_for
from es_tasks.mujoco.actor import RunningPolicies
from es_tasks.mujoco.episodes import MujocoEpisodes
from es_tasks.normaliser import ObsSums, normalise
from es_tasks.policies import make_policy


class MujocoTask(Task):
    """``mujoco/<env_name>``: gymnasium's ``<env_name>-v5`` evaluated in batches.

    ``options`` are the task options of the env (:mod:`es_tasks.mujoco.envs`): ``control_cost``
    on every env, ``observation`` and ``reward`` on the Humanoid, ``model`` on Walker2d; any
    other is rejected.
    """

    family = "mujoco"

    def __init__(self, env_name: str, **options: Any) -> None:
        self.episodes = MujocoEpisodes(env_name, **options)
        self.name = f"mujoco/{env_name}"
        self.obs_dim = self.episodes.obs_dim
        self.act_dim = self.episodes.act_dim
        self.action_low, self.action_high = self.episodes.action_low, self.episodes.action_high
        self.behaviour_names = self.episodes.env.position_names
        self.settings = settings_for(self.name)

    def _policy(self, spec: dict[str, Any], genomes: np.ndarray):
        return make_policy(
            spec, self.obs_dim, self.act_dim, genomes, self.action_low, self.action_high,
        )  # fmt: skip

    def evaluate(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], conditions: EvalConditions
    ) -> BatchResult:
        inputs = batch_inputs(self, genomes, policy_spec, conditions)
        c = inputs.conditions
        genomes, seeds, normaliser = inputs.genomes, inputs.row_seeds, c.normaliser
        k, e, d = len(genomes), seeds.shape[1], self.obs_dim
        sampled, noise = batch_streams(
            c.noise_keys, seeds, c.obs_sample_probability, c.action_noise, self.act_dim
        )
        sampled = inputs.sampled(sampled)
        sums = ObsSums(sampled, d)
        policies = RunningPolicies(
            lambda g: self._policy(policy_spec, g), genomes, e,
            stateless=inputs.spec["type"] == "feedforward",
        )  # fmt: skip

        obs = self.episodes.reset(seeds.reshape(-1))  # row b = candidate b // e, episode b % e
        returns = np.zeros(k * e)
        steps = np.zeros(k * e, dtype=np.int64)
        alive = np.ones(k * e, dtype=bool)
        sampled_rows = sampled.reshape(-1)
        live = np.arange(k * e)
        for t in range(c.max_steps):
            if sampled_rows[live].any():
                sums.add(obs.reshape(k, e, d), alive.reshape(k, e))
            x = obs.reshape(k, e, d)
            members = policies.members
            x = normalise(x if members.size == k else x[members], normaliser)
            a = policies.act(x) + noise(live, t)
            reward, terminated = self.episodes.step(live, a)
            returns[live] += reward
            steps[live] += 1
            if terminated.any():
                alive[live[terminated]] = False
                live = live[~terminated]
                if live.size == 0:
                    break
                policies.update(live)
            obs[live] = self.episodes.observe(live)

        return BatchResult.observed(returns.reshape(k, e), steps.reshape(k, e),
                                    self.behaviour_names,
                                    self.episodes.displacement().reshape(k, e, -1), sums)


def make_swimmer(**options: Any) -> MujocoTask:
    """``mujoco/Swimmer`` (Swimmer-v5; option ``control_cost``)."""
    return MujocoTask("Swimmer", **options)


def make_hopper(**options: Any) -> MujocoTask:
    """``mujoco/Hopper`` (Hopper-v5; option ``control_cost``)."""
    return MujocoTask("Hopper", **options)


def make_half_cheetah(**options: Any) -> MujocoTask:
    """``mujoco/HalfCheetah`` (HalfCheetah-v5; option ``control_cost``)."""
    return MujocoTask("HalfCheetah", **options)


def make_walker2d(**options: Any) -> MujocoTask:
    """``mujoco/Walker2d`` (Walker2d-v5; options ``control_cost`` and ``model``: ``"v2"`` is gym's
    Walker2d-v2 asset, right foot friction 0.9)."""
    return MujocoTask("Walker2d", **options)


def make_ant(**options: Any) -> MujocoTask:
    """``mujoco/Ant`` (Ant-v5; option ``control_cost``)."""
    return MujocoTask("Ant", **options)


def make_humanoid(observation: str = "v5", reward: str = "v5", **options: Any) -> MujocoTask:
    """``mujoco/Humanoid``: Humanoid-v5, or with ``observation="v4"`` Humanoid-v4's
    376-value observation (the paper's 376 inputs) and/or ``reward="v4"`` v4's reward (no
    contact cost, survival bonus on the terminating step too); see
    :class:`~es_tasks.mujoco.envs.Humanoid`. Any other option raises :class:`ValueError`.
    """
    return MujocoTask("Humanoid", observation=observation, reward=reward, **options)
