"""A task's simulator seen as a robot: its control period and its joints.

What a ROS bridge around a simulator (es_evaluators.sim_bridge_node) publishes besides the
observation vector, and what a controller fed with ``sensor_msgs/JointState`` needs to
rebuild the observation:

- :func:`control_period`: seconds of simulated time per control step (the real-time rate);
- :func:`joint_reader`: the robot's named 1-DoF joints and a function reading their
  positions and velocities now (MuJoCo: every hinge and slide joint of the model, in model
  order, names from ``mj_id2name``; PyBullet: the actuated joints, names from
  ``getJointInfo``). The double pole and the swarm have none;
- :func:`observation_joints`: for the tasks whose observation *is* a joint state (MuJoCo
  Swimmer and HalfCheetah: ``qpos[k:]`` then ``qvel``), the joints whose positions, then
  velocities, make the observation exactly. Other tasks observe more than joints (body
  height and orientation, contact forces, ...; Hopper and Walker2d clip the velocities), so
  a robot must publish their whole observation as an array.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Positions skipped at the front of the observation of the MuJoCo tasks whose observation is
#: ``concatenate([qpos[skip:], qvel])`` (gymnasium v5, es_tasks.mujoco.envs) with 1-DoF joints.
_JOINT_STATE_OBSERVATIONS = {"Swimmer": 2, "HalfCheetah": 1}


def control_period(task: Any) -> float:
    """Seconds of simulated time one control step of ``task`` (an es_tasks task) lasts."""
    family = task.family
    if family == "mujoco":
        return float(task.episodes.dt)
    if family == "pybullet":
        from es_tasks.pybullet.world import DT

        return float(DT)
    if family == "cartpole":
        from es_tasks.cartpole.dynamics import DT, SUBSTEPS

        return float(DT * SUBSTEPS)
    if family == "swarm":
        return float(task.params.dt)
    raise ValueError(f"no control period known for the {family!r} family of {task.name}")


@dataclass(frozen=True)
class JointReader:
    """A robot's named joints; ``read()`` returns their (positions, velocities) now, in the
    order of ``names`` (radians or metres, and per second)."""

    names: tuple[str, ...]
    read: Callable[[], tuple[np.ndarray, np.ndarray]]


def _mujoco_reader(task: Any) -> JointReader:
    import mujoco

    episodes = task.episodes
    model = episodes.model
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(model.njnt) if int(model.jnt_type[j]) in one_dof]
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints)
    qpos_at = np.array([model.jnt_qposadr[j] for j in joints], dtype=np.int64)
    qvel_at = np.array([model.jnt_dofadr[j] for j in joints], dtype=np.int64)

    def read() -> tuple[np.ndarray, np.ndarray]:
        sim = episodes.sim  # row 0: the step-by-step env's episode
        return sim.qpos[0, qpos_at].copy(), sim.qvel[0, qvel_at].copy()

    return JointReader(names, read)


def _pybullet_reader(task: Any) -> JointReader:
    import pybullet

    world = task.world

    def read() -> tuple[np.ndarray, np.ndarray]:
        states = pybullet.getJointStates(world.robot, world.joints,
                                         physicsClientId=world.client)
        return (np.array([s[0] for s in states], dtype=np.float64),
                np.array([s[1] for s in states], dtype=np.float64))

    return JointReader(tuple(world.joint_names), read)


def joint_reader(task: Any) -> JointReader | None:
    """The joints of ``task``'s robot (see the module docstring); None for tasks without
    joints (the double pole, the swarm)."""
    if task.family == "mujoco":
        return _mujoco_reader(task)
    if task.family == "pybullet":
        return _pybullet_reader(task)
    return None


def observation_joints(task: Any) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """(position joints, velocity joints): the joints whose JointState positions, then
    velocities, in these orders, are exactly ``task``'s observation; None where the
    observation is more than a joint state."""
    if task.family != "mujoco":
        return None
    skip = _JOINT_STATE_OBSERVATIONS.get(task.episodes.env.name)
    if skip is None:
        return None
    names = joint_reader(task).names
    return names[skip:], names
