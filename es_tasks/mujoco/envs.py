"""Gymnasium v5's MuJoCo locomotion definitions, vectorised over a batch of simulations.

Each class mirrors one ``gymnasium.envs.mujoco.*_v5`` environment with its default keyword
arguments: the same XML asset and frame skip, the same initial-state noise drawn in the same
order from ``numpy.random.default_rng(seed)`` (so ``reset(seed=s)`` of the gymnasium env and
our episode seed ``s`` start from the same state), and the same observation, reward and
termination. The functions take the gathered arrays of the stepped rows of a
:class:`~es_tasks.mujoco.batch.BatchSim`, so the whole batch is handled by a few NumPy calls.
"""

from __future__ import annotations

import numpy as np

from es_tasks.mujoco.batch import BatchSim


class LocomotionEnv:
    """One gymnasium v5 locomotion task (the subclasses hold its constants)."""

    name: str
    xml_file: str
    frame_skip: int
    reset_noise_scale: float
    normal_qvel_noise: bool = False  # HalfCheetah, Ant: qvel + scale · N(0, 1); else uniform
    extra_fields: tuple[str, ...] = ()
    post_constraint: bool = False  # contact forces (cfrc_ext) are observed or rewarded
    position_names: tuple[str, ...] = ("x_displacement",)

    def initial_state(
        self, init_qpos: np.ndarray, init_qvel: np.ndarray, seed: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """The state gymnasium's ``reset(seed=seed)`` starts from (``reset_model``)."""
        rng = np.random.default_rng(seed)
        scale = self.reset_noise_scale
        qpos = init_qpos + rng.uniform(low=-scale, high=scale, size=init_qpos.size)
        if self.normal_qvel_noise:
            qvel = init_qvel + scale * rng.standard_normal(init_qvel.size)
        else:
            qvel = init_qvel + rng.uniform(low=-scale, high=scale, size=init_qvel.size)
        return qpos, qvel

    def position(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """[n, len(position_names)] position whose velocity the reward pays for."""
        return sim.qpos[rows, : len(self.position_names)]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """[n, obs_dim] observations of ``rows``."""
        raise NotImplementedError

    def reward(
        self, sim: BatchSim, rows: np.ndarray, actions: np.ndarray, velocity: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(reward [n], terminated [n]) of the step that just moved ``rows``.

        ``velocity`` is the [n, d] change of :meth:`position` over the step divided by dt.
        """
        raise NotImplementedError


def _control_cost(weight: float, actions: np.ndarray) -> np.ndarray:
    return weight * np.sum(np.square(actions), axis=1)


class Swimmer(LocomotionEnv):
    """``Swimmer-v5``: forward x velocity − 1e-4 · |a|²; never terminates."""

    name = "Swimmer"
    xml_file = "swimmer.xml"
    frame_skip = 4
    reset_noise_scale = 0.1
    position_names = ("x_displacement", "y_displacement")

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return np.concatenate([sim.qpos[rows, 2:], sim.qvel[rows]], axis=1)

    def reward(self, sim, rows, actions, velocity):
        reward = 1.0 * velocity[:, 0] - _control_cost(1e-4, actions)
        return reward, np.zeros(len(rows), dtype=bool)


class HalfCheetah(LocomotionEnv):
    """``HalfCheetah-v5``: forward velocity − 0.1 · |a|²; never terminates."""

    name = "HalfCheetah"
    xml_file = "half_cheetah.xml"
    frame_skip = 5
    reset_noise_scale = 0.1
    normal_qvel_noise = True

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return np.concatenate([sim.qpos[rows, 1:], sim.qvel[rows]], axis=1)

    def reward(self, sim, rows, actions, velocity):
        reward = 1.0 * velocity[:, 0] - _control_cost(0.1, actions)
        return reward, np.zeros(len(rows), dtype=bool)


class _PlanarWalker(LocomotionEnv):
    """Hopper and Walker2d: velocity + 1 while healthy − 1e-3 · |a|²; stop when unhealthy."""

    reset_noise_scale = 5e-3
    healthy_z: tuple[float, float]
    healthy_angle: tuple[float, float]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return np.concatenate([sim.qpos[rows, 1:], np.clip(sim.qvel[rows], -10, 10)], axis=1)

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        z, angle = sim.qpos[rows, 1], sim.qpos[rows, 2]
        (z_lo, z_hi), (a_lo, a_hi) = self.healthy_z, self.healthy_angle
        return (z_lo < z) & (z < z_hi) & (a_lo < angle) & (angle < a_hi)

    def reward(self, sim, rows, actions, velocity):
        healthy = self.healthy(sim, rows)
        reward = 1.0 * velocity[:, 0] + 1.0 * healthy - _control_cost(1e-3, actions)
        return reward, ~healthy


class Hopper(_PlanarWalker):
    """``Hopper-v5`` (also unhealthy when any of qpos[2:], qvel leaves ±100)."""

    name = "Hopper"
    xml_file = "hopper.xml"
    frame_skip = 4
    healthy_z = (0.7, float("inf"))
    healthy_angle = (-0.2, 0.2)

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        state = sim.qstate[rows, 2:]  # gymnasium's state_vector()[2:]
        bounded = np.all((state > -100.0) & (state < 100.0), axis=1)
        return bounded & super().healthy(sim, rows)


class Walker2d(_PlanarWalker):
    """``Walker2d-v5`` (its ``walker2d_v5.xml`` asset, with equal feet frictions)."""

    name = "Walker2d"
    xml_file = "walker2d_v5.xml"
    frame_skip = 4
    healthy_z = (0.8, 2.0)
    healthy_angle = (-1.0, 1.0)


class Ant(LocomotionEnv):
    """``Ant-v5``: torso velocity + 1 − 0.5 · |a|² − 5e-4 · |clip(cfrc_ext, ±1)|²."""

    name = "Ant"
    xml_file = "ant.xml"
    frame_skip = 5
    reset_noise_scale = 0.1
    normal_qvel_noise = True
    extra_fields = ("xpos", "cfrc_ext")
    post_constraint = True
    position_names = ("x_displacement", "y_displacement")
    main_body = 1

    def position(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return sim.extras["xpos"][rows, self.main_body, :2]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        forces = np.clip(sim.extras["cfrc_ext"][rows, 1:], -1.0, 1.0).reshape(len(rows), -1)
        return np.concatenate([sim.qpos[rows, 2:], sim.qvel[rows], forces], axis=1)

    def reward(self, sim, rows, actions, velocity):
        state = sim.qstate[rows]
        z = state[:, 2]
        healthy = np.all(np.isfinite(state), axis=1) & (z >= 0.2) & (z <= 1.0)
        forces = np.clip(sim.extras["cfrc_ext"][rows], -1.0, 1.0).reshape(len(rows), -1)
        contact_cost = 5e-4 * np.sum(np.square(forces), axis=1)
        reward = velocity[:, 0] * 1 + 1.0 * healthy - (_control_cost(0.5, actions) + contact_cost)
        return reward, ~healthy


class Humanoid(LocomotionEnv):
    """``Humanoid-v5``: 1.25 · centre-of-mass velocity + 5 − 0.1 · |ctrl|² − contact cost."""

    name = "Humanoid"
    xml_file = "humanoid.xml"
    frame_skip = 5
    reset_noise_scale = 1e-2
    extra_fields = ("xipos", "cinert", "cvel", "qfrc_actuator", "cfrc_ext")
    post_constraint = True
    position_names = ("x_displacement", "y_displacement")

    def __init__(self, body_mass: np.ndarray) -> None:
        self._mass = np.asarray(body_mass, dtype=np.float64)

    def position(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        # gymnasium's mass_center(): mass-weighted mean of the bodies' centres of mass
        xipos = sim.extras["xipos"][rows]
        return (np.einsum("b,nbk->nk", self._mass, xipos) / np.sum(self._mass))[:, :2]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        n, extras = len(rows), sim.extras
        return np.concatenate(
            [
                sim.qpos[rows, 2:],
                sim.qvel[rows],
                extras["cinert"][rows, 1:].reshape(n, -1),
                extras["cvel"][rows, 1:].reshape(n, -1),
                extras["qfrc_actuator"][rows, 6:],
                extras["cfrc_ext"][rows, 1:].reshape(n, -1),
            ],
            axis=1,
        )

    def reward(self, sim, rows, actions, velocity):
        z = sim.qpos[rows, 2]
        healthy = (z > 1.0) & (z < 2.0)
        forces = sim.extras["cfrc_ext"][rows].reshape(len(rows), -1)
        contact_cost = np.minimum(5e-7 * np.sum(np.square(forces), axis=1), 10.0)
        # gymnasium charges the controls as stored in data.ctrl, i.e. the unclipped actions
        costs = _control_cost(0.1, actions) + contact_cost
        reward = 1.25 * velocity[:, 0] + 5.0 * healthy - costs
        return reward, ~healthy


ENVS: dict[str, type[LocomotionEnv]] = {
    cls.name: cls for cls in (Swimmer, Hopper, HalfCheetah, Walker2d, Ant, Humanoid)
}
