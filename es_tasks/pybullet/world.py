"""One pybullet locomotion robot in its own DIRECT physics client, stepped with batched calls.

``pybullet_envs_gymnasium`` reads every body part and joint with its own pybullet call per
step and wraps the client in a Python proxy; here each step is six calls to the pybullet
module (``setJointMotorControlArray``, ``stepSimulation``, ``getJointStates``,
``getLinkStates``, ``getContactPoints``, ``getEulerFromQuaternion``; two more for robots whose
torso is the base). The arithmetic of ``WalkerBase.calc_state`` and
``WalkerBaseBulletEnv.step`` is reproduced operation by operation (same dtypes, same order of
summation), so observations and rewards are bit-identical to the original env's.

The robot is loaded once per client. Each episode restores the state saved right after
loading and draws the joints' initial angles, U(±init_range) in joint order (0.1 rad in the
original), from ``numpy.random.default_rng(seed)``: the start of ``env.reset(seed=seed)``.

An episode ends when the robot falls (the original env's rule: its alive bonus turns negative,
never for the HalfCheetah) unless a ``fall_rule`` replaces that test (the authors' ES
HalfCheetah, :func:`~es_tasks.pybullet.robots.cheetah_es_fallen`), or when the state is not
finite.

As in the original env (from its second episode on, once the ground has been added to the
robot's part list) the "body position" whose progress is rewarded is the mean over the body
parts *and the floor* (x, y) with the torso's height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data

from es_tasks.pybullet.pairwise import numpy_sum_array
from es_tasks.pybullet.robots import FallRule, RobotSpec
from es_tasks.streams import _uniforms_of_seeds  # the kernel of seeded_uniforms

TIMESTEP = 0.0165 / 4  # the stadium scene: 4 substeps of 4.125 ms per control step
FRAME_SKIP = 4
DT = TIMESTEP * FRAME_SKIP
TARGET_X, TARGET_Y = 1e3, 0  # the walk target, a kilometre ahead
INIT_RANGE = 0.1  # joints start at U(±0.1) rad

_LOAD_FLAGS = (
    pybullet.URDF_USE_SELF_COLLISION
    | pybullet.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS
    | pybullet.URDF_GOOGLEY_UNDEFINED_COLORS
)


_LIMIT_F32 = float(np.float32(0.99))  # "at a limit": |scaled position| > 0.99 in float32


def numpy_sum(values: list[float]) -> float:
    """``np.add.reduce`` of a float64 array of ``values``, bit for bit, as a Python float.

    NumPy sums a 1-D reduction pairwise (:func:`~es_tasks.pybullet.pairwise.numpy_sum_array`,
    the one implementation the compiled step uses too; checked against NumPy in
    test_locomotion_speedups.py); called here where the step runs in Python.
    """
    array = np.asarray(values, dtype=np.float64)
    return float(numpy_sum_array(array, 0, array.size))


def _all_finite_clipped(values: list[float]) -> bool:
    """Whether ``values`` clipped to ±5 are all finite, i.e. none is NaN."""
    return math.isfinite(sum(values)) or all(v == v for v in values)


@dataclass(slots=True)
class StepTerms:
    """Everything one step's reward can be made of (the original env's names)."""

    alive: float  # +1 (Humanoid +2) while upright, −1 when fallen
    progress: float  # change of −(distance to target)/dt
    electricity: float  # electricity_cost·mean|a·v| + stall_torque_cost·mean(a²)
    joints_at_limit_cost: float  # −0.1 × number of joints within 1 % of a limit
    feet_collision: float  # always 0.0 in the original: roboschool never counts feet collisions
    joints_at_limit: int
    mean_sq_action: float  # mean(a²)
    angle_to_target: float  # bearing of the target minus the torso's yaw (rad)
    joint_excess: float  # Σ max(0, |scaled joint position| − 1): pushing past the limits
    step: int = 0  # index of this step in the episode (0: the first step after reset)
    feet_contact: tuple[float, ...] = ()  # 1.0 per foot on the floor, after this step


def _part_links(client: int, robot: int, torso: str) -> list[int]:
    """Link (−1: base) of each body part, in the order the original env lists them.

    The order matters: the mean body position is a floating-point sum over this list. The
    original registers one part per joint's child link and, when link 0 is not the torso,
    the torso right after it (the base, until a link named like the torso replaces it).
    """
    parts: dict[str, int] = {}
    for joint in range(pybullet.getNumJoints(robot, physicsClientId=client)):
        link_name = pybullet.getJointInfo(robot, joint, physicsClientId=client)[12].decode()
        parts[link_name] = joint
        if joint == 0 and link_name != torso:
            parts[torso] = -1
    return list(parts.values())


class BulletWalker:
    """A pybullet locomotion robot (``spec``) on the stadium floor, one episode at a time.

    ``fall_rule(z, pitch, feet_contact)``, if given, decides when the episode ends instead of
    the original env's test (the alive bonus below zero, for robots that terminate); it sees
    the same arguments as the alive bonus (the feet contacts of the previous step).
    """

    def __init__(self, spec: RobotSpec, fall_rule: FallRule | None = None) -> None:
        self.spec = spec
        self.fall_rule = fall_rule
        cid = pybullet.connect(pybullet.DIRECT)
        self.client = cid
        pybullet.resetSimulation(physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        pybullet.setGravity(0, 0, -9.8, physicsClientId=cid)
        pybullet.setDefaultContactERP(0.9, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=DT, numSolverIterations=5, numSubSteps=FRAME_SKIP, physicsClientId=cid
        )
        data = Path(pybullet_data.getDataPath())
        ground = pybullet.loadSDF(str(data / "plane_stadium.sdf"), physicsClientId=cid)
        for body in ground:
            pybullet.changeDynamics(
                body, -1, lateralFriction=0.8, restitution=0.5, physicsClientId=cid
            )
        self.floor = ground[-1]  # the part named "floor" (the SDF has one body)
        robot = pybullet.loadMJCF(str(data / "mjcf" / spec.mjcf), flags=_LOAD_FLAGS,
                                  physicsClientId=cid)[0]  # fmt: skip
        self.robot = robot
        self._index_joints()
        parts = _part_links(cid, robot, spec.torso)
        links = {name: idx for idx, name in self._link_names.items()}
        self.torso_link = links.get(spec.torso, -1)
        self.foot_links = [links[foot] for foot in spec.feet]
        # part positions: the links (one getLinkStates call, in part order), the base at its
        # place in the list, then the floor; the base is a part exactly when it is the torso
        self._links = [p for p in parts if p >= 0]
        if (-1 in parts) != (self.torso_link < 0):
            raise ValueError(f"{spec.mjcf}: the base is a body part but not the torso")
        self._base_slot = parts.index(-1) if -1 in parts else -1  # where the base is listed
        self._n_parts = len(parts) + 1  # the floor comes last
        self._floor_pos = pybullet.getBasePositionAndOrientation(self.floor, physicsClientId=cid)[0]
        self._torso_row = self._links.index(self.torso_link) if self.torso_link >= 0 else -1
        self._state_id = pybullet.saveState(physicsClientId=cid)
        self._angle_range: float | None = None  # the arrays of _initial_angles
        self._angle_seed = np.zeros(1, dtype=np.int64)
        self._angles = np.zeros((1, len(self.joints)))
        self.feet_contact = np.zeros(len(spec.feet), dtype=np.float32)
        self._feet = [0.0] * len(spec.feet)  # the same contacts as Python floats
        self._raw: list[float] = []
        self.joints_at_limit = 0
        self.initial_z: float | None = spec.initial_z
        self.potential = 0.0
        self.steps = 0  # steps since the last reset
        self.torso_xy = self.start_xy = (0.0, 0.0)

    def __del__(self) -> None:
        if getattr(self, "client", -1) >= 0 and pybullet is not None:
            self.close()

    def _index_joints(self) -> None:
        """Disable the default velocity motors; find the actuated joints and their limits."""
        cid, robot = self.client, self.robot
        self._link_names: dict[int, str] = {}
        names, indices, lower, upper = [], [], [], []
        for joint in range(pybullet.getNumJoints(robot, physicsClientId=cid)):
            pybullet.setJointMotorControl2(
                robot, joint, pybullet.POSITION_CONTROL, positionGain=0.1, velocityGain=0.1,
                force=0, physicsClientId=cid,
            )  # fmt: skip
            info = pybullet.getJointInfo(robot, joint, physicsClientId=cid)
            name = info[1].decode()
            self._link_names[joint] = info[12].decode()
            if name.startswith("ignore"):
                self._disable_motors([joint])
            elif not name.startswith("jointfix"):
                names.append(name)
                indices.append(joint)
                lower.append(info[8])
                upper.append(info[9])
        self.joint_names = tuple(names)
        self.joints = indices
        self._lower = lower
        self._range = [hi - lo for lo, hi in zip(lower, upper, strict=True)]
        by_name = dict(zip(names, indices, strict=True))
        motors = self.spec.motor_order or names
        self._motors = [by_name[name] for name in motors]
        self._torque_scale = self.spec.torque_scale(names)

    def _disable_motors(self, joints: list[int]) -> None:
        n = len(joints)
        pybullet.setJointMotorControlArray(
            self.robot, joints, pybullet.POSITION_CONTROL, targetPositions=[0.0] * n,
            targetVelocities=[0.0] * n, positionGains=[0.1] * n, velocityGains=[0.1] * n,
            forces=[0.0] * n, physicsClientId=self.client,
        )  # fmt: skip

    def close(self) -> None:
        """Disconnect the physics client."""
        if self.client >= 0:
            pybullet.disconnect(physicsClientId=self.client)
            self.client = -1

    def reset(self, seed: int, init_range: float = INIT_RANGE) -> np.ndarray:
        """Start an episode; return its first observation (float32)."""
        self.restart(seed, init_range)
        state = self._calc_state()
        self.potential = -self._target_dist / DT
        self.start_xy = self.torso_xy
        return state

    def restart(self, seed: int, init_range: float = INIT_RANGE) -> None:
        """The physics of :meth:`reset` (saved state, initial joint angles, motors off) and
        the episode's counters; the observation is left to the caller (reset, or the
        compiled episode loop, which computes it with its step's kernel)."""
        cid, robot = self.client, self.robot
        pybullet.restoreState(self._state_id, physicsClientId=cid)
        # one draw of n values gives the n scalar draws of the original, in joint order:
        # default_rng(seed).uniform(-init_range, init_range, n), without building the Generator
        n, seed = len(self.joints), int(seed)
        if 0 <= seed < 1 << 63:
            angles = self._initial_angles(seed, init_range)
        else:  # beyond streams' int64 seeds (numpy raises for a negative seed)
            angles = np.random.default_rng(seed).uniform(-init_range, init_range, n).tolist()
        # one call for all joints: the same state as n resetJointState calls (a joint's
        # reset does not depend on the others'; test_pybullet_fast_paths.py compares)
        pybullet.resetJointStatesMultiDof(
            robot, self.joints, targetValues=[[a] for a in angles],
            targetVelocities=[[0.0]] * n, physicsClientId=cid,
        )  # fmt: skip
        self._disable_motors(self.joints)
        self.feet_contact = np.zeros(len(self.spec.feet), dtype=np.float32)
        self._feet = [0.0] * len(self.spec.feet)
        self.initial_z = self.spec.initial_z
        self.steps = 0

    def _initial_angles(self, seed: int, init_range: float) -> list[float]:
        """``default_rng(seed).uniform(-init_range, init_range, n)`` (seed < 2⁶³) by the
        compiled stream of :mod:`es_tasks.streams`, on arrays kept between episodes: its
        argument checks and conversions cost more than the draw, once per episode."""
        if self._angle_range != init_range:
            n = len(self.joints)
            self._angle_low = np.full(n, -init_range)
            # seeded_uniforms' span: high − low, computed as it computes it
            self._angle_span = np.subtract(np.full(n, float(init_range)), self._angle_low)
            self._angle_range = init_range
        self._angle_seed[0] = seed
        _uniforms_of_seeds(self._angle_seed, self._angle_low, self._angle_span, self._angles)
        return self._angles[0].tolist()

    def distance_travelled(self) -> float:
        """Metres the torso has come closer to the target since reset."""
        start = np.hypot(TARGET_X - self.start_xy[0], TARGET_Y - self.start_xy[1])
        now = np.hypot(TARGET_X - self.torso_xy[0], TARGET_Y - self.torso_xy[1])
        return float(start - now)

    def _calc_state(self) -> np.ndarray:
        """The observation, as ``WalkerBase.calc_state`` computes it (same bits).

        Scalars use :mod:`math` where it is bit-identical to NumPy's scalar ufuncs (sin, cos,
        atan2, sqrt) and NumPy where it is not (the 2-vector norm is a dot product, the
        heading rotation a matrix product: BLAS may fuse their multiply-adds); means are sums
        in ``ndarray.sum``'s order (:func:`numpy_sum`). Everything else is Python float
        arithmetic, which rounds as NumPy's float64 ufuncs do, on the doubles pybullet returns:
        a step costs two NumPy array constructions instead of dozens of small-array calls.
        Leaves the unclipped float32 values, as doubles, in :attr:`_raw` for :meth:`step`.
        """
        cid, robot = self.client, self.robot
        joint_states = pybullet.getJointStates(robot, self.joints, physicsClientId=cid)
        joints = [v for (pos, vel, *_), lo, span in zip(joint_states, self._lower, self._range,
                                                        strict=True)
                  for v in (2 * (pos - lo) / span - 1.0, 0.1 * vel)]  # fmt: skip
        links = pybullet.getLinkStates(
            robot, self._links, computeLinkVelocity=int(self._torso_row >= 0),
            physicsClientId=cid,
        )  # fmt: skip
        if self._torso_row >= 0:
            torso = links[self._torso_row]
            torso_pos, torso_orn, speed = torso[0], torso[1], torso[6]
        else:
            torso_pos, torso_orn = pybullet.getBasePositionAndOrientation(
                robot, physicsClientId=cid
            )
            speed = pybullet.getBaseVelocity(robot, physicsClientId=cid)[0]
        rows = [state[0] for state in links]
        if self._base_slot >= 0:
            rows.insert(self._base_slot, torso_pos)
        rows.append(self._floor_pos)
        x = numpy_sum([row[0] for row in rows]) / self._n_parts
        y = numpy_sum([row[1] for row in rows]) / self._n_parts
        z = np.float64(torso_pos[2])  # np.float64: initial_z keeps NumPy's promotion rules
        self.torso_xy = (torso_pos[0], torso_pos[1])
        self.rpy = pybullet.getEulerFromQuaternion(torso_orn)
        if self.initial_z is None:
            self.initial_z = z
        roll, pitch, yaw = self.rpy
        to_target = np.array([TARGET_Y - y, TARGET_X - x])
        self._target_dist = math.sqrt(to_target.dot(to_target))
        self.angle_to_target = math.atan2(TARGET_Y - y, TARGET_X - x) - yaw
        cos, sin = math.cos(-yaw), math.sin(-yaw)
        rot_speed = np.array([[cos, -sin, 0], [sin, cos, 0], [0, 0, 1]])
        vx, vy, vz = np.dot(rot_speed, speed).tolist()  # speed in the torso's heading frame
        raw = np.array(
            [z - self.initial_z, math.sin(self.angle_to_target), math.cos(self.angle_to_target),
             0.3 * vx, 0.3 * vy, 0.3 * vz, roll, pitch, *joints, *self._feet],
            dtype=np.float32,
        )  # fmt: skip
        self._raw = values = raw.tolist()  # float32 values as doubles, unclipped
        # |position| > 0.99 compared in float32, as NumPy compares a float32 array
        self.joints_at_limit = sum(abs(p) > _LIMIT_F32 for p in values[8 : 8 + len(joints) : 2])
        return np.minimum(np.maximum(raw, -5), +5)  # np.clip's result, without its overhead

    def apply(self, action: np.ndarray) -> None:
        """Set the motor torques for ``action`` (clipped to ±1) until the next step."""
        torques = self._torque_scale * np.minimum(np.maximum(action, -1), +1)
        pybullet.setJointMotorControlArray(
            self.robot, self._motors, pybullet.TORQUE_CONTROL, forces=torques.tolist(),
            physicsClientId=self.client,
        )  # fmt: skip

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool, StepTerms]:
        """Apply ``action`` (float64, clipped to ±1 for the torques only); (obs, done, terms)."""
        cid, spec = self.client, self.spec
        a = np.asarray(action, dtype=np.float64)
        self.apply(a)
        pybullet.stepSimulation(physicsClientId=cid)
        state = self._calc_state()
        # alive uses the feet contacts of the previous step: they are updated below
        z, pitch = state[0] + self.initial_z, self.rpy[1]
        alive = float(spec.alive_bonus(z, pitch, self.feet_contact))
        if self.fall_rule is None:
            fallen = spec.terminates and alive < 0
        else:
            fallen = self.fall_rule(z, pitch, self.feet_contact)
        raw = self._raw
        done = bool(fallen) or not _all_finite_clipped(raw)
        index = self.steps
        self.steps += 1
        potential_old = self.potential
        self.potential = -self._target_dist / DT
        progress = float(self.potential - potential_old)

        contacts = pybullet.getContactPoints(self.robot, self.floor, physicsClientId=cid)
        touching = {c[3] for c in contacts if c[4] == -1}
        feet = self._feet
        for i, link in enumerate(self.foot_links):
            feet[i] = 1.0 if link in touching else 0.0
        self.feet_contact[:] = feet

        # NumPy's float64 reductions, in Python floats (numpy_sum: the same order); the
        # joint speeds and positions are the observation's float32 values
        n = len(a)
        actions = a.tolist()
        speeds = raw[9 : 9 + 2 * n : 2]
        mean_sq = numpy_sum([v * v for v in actions]) / n
        mean_power = numpy_sum([abs(v * s) for v, s in zip(actions, speeds, strict=True)]) / n
        electricity = spec.electricity_cost * mean_power
        electricity += spec.stall_torque_cost * mean_sq
        # joint positions as observed (clipped to ±5): their excess beyond ±1
        excess = [max(abs(min(max(p, -5.0), 5.0)) - 1.0, 0.0) for p in raw[8 : 8 + 2 * n : 2]]
        terms = StepTerms(
            alive=alive,
            progress=progress,
            electricity=electricity,
            joints_at_limit_cost=float(spec.joints_at_limit_cost * self.joints_at_limit),
            feet_collision=0.0,
            joints_at_limit=self.joints_at_limit,
            mean_sq_action=mean_sq,
            angle_to_target=float(self.angle_to_target),
            joint_excess=numpy_sum(excess),
            step=index,
            feet_contact=tuple(feet),
        )
        return state, done, terms
