"""Episodes of one MuJoCo locomotion task run side by side: reset, observe, step, reward.

This is the simulator-facing half of a task, free of policies and random streams, so that it
can be driven by a batch policy (the task's ``evaluate``) or by a recorded action sequence (the
equivalence tests against gymnasium) through the same code.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_tasks.mujoco.assets import load_model
from es_tasks.mujoco.batch import BatchSim
from es_tasks.mujoco.envs import ENVS, LocomotionEnv, StepReward


class MujocoEpisodes:
    """A batch of episodes of the gymnasium v5 task ``env_name`` (e.g. ``"HalfCheetah"``).

    ``options`` are the env's task options (:attr:`LocomotionEnv.option_values`, e.g.
    ``observation="v4"`` for the Humanoid); an option the env does not take, or a value it
    does not know, raises :class:`ValueError`.
    """

    def __init__(self, env_name: str, **options: Any) -> None:
        env_class = ENVS[env_name]
        self.model = load_model(env_class.xml_file_for(options))
        self.env: LocomotionEnv = env_class.create(self.model.body_mass,
                                                   self.model.actuator_ctrlrange, **options)
        self.sim = BatchSim(
            self.model, env_class.frame_skip, env_class.extra_fields, env_class.post_constraint
        )
        self.dt = float(self.model.opt.timestep) * env_class.frame_skip
        # gymnasium's init_qpos/init_qvel: the state of a fresh MjData
        self.init_qpos = self.model.qpos0.copy()
        self.init_qvel = np.zeros(self.model.nv)
        self.act_dim = int(self.model.nu)
        self.action_low = self.model.actuator_ctrlrange[:, 0].copy()
        self.action_high = self.model.actuator_ctrlrange[:, 1].copy()
        self.obs_dim = self._probe_obs_dim()
        self._position = np.zeros((0, len(self.env.position_names)))
        self.start_position = self._position.copy()
        # the reward terms of the last step, row i for rows[i] of that step's call
        self.last_terms: dict[str, np.ndarray] = {}

    def _probe_obs_dim(self) -> int:
        self.sim.reset(self.init_qpos[None], self.init_qvel[None])
        return int(self.env.observe(self.sim, np.arange(1)).shape[1])

    def initial_state(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) of gymnasium's ``reset(seed=seed)``."""
        return self.env.initial_state(self.init_qpos, self.init_qvel, int(seed))

    def reset(self, seeds: np.ndarray) -> np.ndarray:
        """Start one episode per entry of ``seeds`` (rows in that order); return [n, obs_dim]."""
        seeds = np.asarray(seeds, dtype=np.int64)
        unique, inverse = np.unique(seeds, return_inverse=True)
        states = [self.initial_state(s) for s in unique]  # once per seed, shared by candidates
        qpos = np.stack([states[i][0] for i in inverse.ravel()])
        qvel = np.stack([states[i][1] for i in inverse.ravel()])
        self.sim.reset(qpos, qvel)
        rows = np.arange(len(seeds))
        self._position = self.env.position(self.sim, rows).copy()
        self.start_position = self._position.copy()
        self.last_terms = {}
        return self.env.observe(self.sim, rows)

    def observe(self, rows: np.ndarray) -> np.ndarray:
        """[len(rows), obs_dim] current observations."""
        return self.env.observe(self.sim, rows)

    def step(self, rows: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply ``actions`` [len(rows), act_dim] to ``rows``; (reward, terminated) per row.

        The named terms of the reward are left in :attr:`last_terms` rather than returned, so
        that the batch evaluation, which only sums rewards, keeps its two-array interface.
        """
        outcome = self.step_reward(rows, actions)
        return outcome.reward, outcome.terminated

    def step_reward(self, rows: np.ndarray, actions: np.ndarray) -> StepReward:
        """Like :meth:`step`, but return the reward with its terms (gymnasium's info keys).

        ``terms[key][i]`` is what gymnasium's ``info[key]`` holds after the same step of the
        episode in row ``rows[i]``: the part of ``info`` a step-by-step env passes on.
        """
        self.sim.step(rows, actions)
        after = self.env.position(self.sim, rows)
        velocity = (after - self._position[rows]) / self.dt
        self._position[rows] = after
        outcome = self.env.reward(self.sim, rows, actions, velocity)
        self.last_terms = outcome.terms
        return outcome

    def displacement(self) -> np.ndarray:
        """[n, d] change of the rewarded position since reset (the behaviour measure)."""
        return self._position - self.start_position
