"""A PyBullet episode of a feed-forward policy with one compiled call per control step.

``PybulletTask._episode`` steps through :meth:`BulletWalker.step` and the policy's ``act_row``:
about 60 Python-level operations per step around ``stepSimulation``. Here each step is the
simulator calls (torques, step, joint, link and contact reads, the Euler angles) and one call
of :func:`~es_tasks.pybullet.kernels.advance`, which computes the observation, the reward
terms, the termination and the next action (statistics, normaliser, policy, action noise,
torques) with the same operations as the Python path, so that the numbers are the same bit
for bit (tests/unit/tasks/test_pybullet_fast_paths.py).

The rest of an episode's Python is cut the same way: the reset's observation is
the kernel's too (iteration 0 of the loop, after :meth:`BulletWalker.restart`'s physics), the
action noise comes 64 steps at a time (:meth:`ActionNoise.chunk`), and after step 0 the
kernel is called through numba's compiled entry point for the argument types step 0 was
dispatched with (:meth:`FastEpisodes._compiled_advance`).

:func:`fast_episodes` says whether a task can use it: a feed-forward policy with a linear or
tanh output, a robot whose rules have a compiled version, and a BLAS whose small products
:func:`~es_tasks.pybullet.kernels.blas_modes` could match. Otherwise the task keeps its Python
loop.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from itertools import chain
from operator import itemgetter
from typing import Any

import numpy as np
import pybullet

from es_tasks.action_noise import CHUNK, ActionNoise
from es_tasks.base import Normaliser
from es_tasks.policies.feedforward import FeedForwardPolicy
from es_tasks.pybullet import kernels as kn
from es_tasks.pybullet import rewards
from es_tasks.pybullet.rewards import Reward
from es_tasks.pybullet.world import BulletWalker, StepTerms


class FastEpisodes:
    """The constant arrays of one world and reward for :func:`..kernels.advance`."""

    def __init__(self, world: BulletWalker, reward: Reward, blas: tuple[bool, bool]) -> None:
        spec = world.spec
        self.world, self.reward = world, reward
        n = len(world.joints)
        self.n = n
        self.codes = np.zeros(kn.C_SIZE, dtype=np.int64)
        c = self.codes
        c[kn.C_ALIVE] = kn.ALIVE_CODES[spec.alive_bonus]
        c[kn.C_FALL] = kn.FALL_CODES[world.fall_rule]
        c[kn.C_REWARD] = kn.REWARD_CODES.get(reward, kn.PYTHON_REWARD)
        if reward is rewards.humanoid_es and heading_by_arrays():
            c[kn.C_REWARD] = kn.HEADING_REWARD
        c[kn.C_TERMINATES] = spec.terminates
        c[kn.C_Z32] = spec.initial_z is not None  # float32 + Python float stays float32
        c[kn.C_JOINTS], c[kn.C_LINKS], c[kn.C_BASE_SLOT] = n, len(world._links), world._base_slot
        c[kn.C_FUSED_DOT], c[kn.C_FUSED_ROT] = blas
        self.consts = np.zeros(kn.K_SIZE)
        k = self.consts
        k[kn.K_FLOOR_X], k[kn.K_FLOOR_Y] = world._floor_pos[0], world._floor_pos[1]
        k[kn.K_ELECTRICITY], k[kn.K_STALL] = spec.electricity_cost, spec.stall_torque_cost
        k[kn.K_LIMIT] = spec.joints_at_limit_cost
        k[kn.K_INITIAL_Z] = spec.initial_z if spec.initial_z is not None else 0.0
        self.geom = np.array([world._lower, world._range, world._torque_scale], dtype=np.float64)
        n_feet = len(world.foot_links)
        self.feet = np.zeros((2, n_feet))
        self.ep = np.zeros(kn.EP_SIZE)
        d = spec.obs_dim
        self.obs = np.zeros(d, dtype=np.float32)
        self.scratch = np.zeros(d + 5 * n + kn.T_SIZE)
        self.torques = self.scratch[d + n : d + 2 * n]
        self.terms = self.scratch[d + 2 * n : d + 2 * n + kn.T_SIZE]
        self.norm = np.ones((2, d))
        self._entries: dict[tuple, Callable[..., bool]] = {}  # see _compiled_advance

    def run(
        self, policy: FeedForwardPolicy, seed: int, init_range: float, row: int,
        noise: ActionNoise, max_steps: int, normaliser: Normaliser | None, sampled: bool,
    ) -> tuple[float, int, float, np.ndarray, np.ndarray, float]:  # fmt: skip
        """``PybulletTask._episode``: (return, steps, distance, obs sum, obs sum of squares,
        obs count).

        Iteration 0 reads the state :meth:`BulletWalker.restart` left (the reset's
        observation), iteration t > 0 the state after the t-th ``stepSimulation``; the noise
        comes a chunk of steps at a time. The loop body is written out (no helper calls):
        each Python call costs about as much as the arithmetic the kernel does for it.
        """
        world, codes, consts, geom, feet, ep = (
            self.world, self.codes, self.consts, self.geom, self.feet, self.ep
        )
        obs, scratch, torques, norm = self.obs, self.scratch, self.torques, self.norm
        world.restart(seed, init_range)
        codes[kn.C_TANH] = policy.output == "tanh"
        codes[kn.C_NORMALISED] = normaliser is not None
        if normaliser is not None:
            norm[0], norm[1] = normaliser.mean, normaliser.std
            consts[kn.K_CLIP] = normaliser.clip
        stats = np.zeros((2, obs.shape[0]))
        ws, bs = policy._ws, policy._bs
        noise_chunk, block = noise.chunk, torques  # torques: a placeholder until step 0
        cid, robot, motors, joints, links = (
            world.client, world.robot, world._motors, world.joints, world._links
        )
        torso_row, floor, foot_links = world._torso_row, world.floor, world.foot_links
        velocity = int(torso_row >= 0)
        no_feet = [0.0] * len(foot_links)
        flat, position_speed, centre = chain.from_iterable, itemgetter(0, 1), itemgetter(0)
        python_reward = codes[kn.C_REWARD] == kn.PYTHON_REWARD
        heading_reward = codes[kn.C_REWARD] == kn.HEADING_REWARD
        partials, angles = [], []  # heading_reward: per step, finished after the loop
        step_terms = self.terms
        set_torques, sim_step = pybullet.setJointMotorControlArray, pybullet.stepSimulation
        joint_states, link_states = pybullet.getJointStates, pybullet.getLinkStates
        contact_points, euler = pybullet.getContactPoints, pybullet.getEulerFromQuaternion
        torque_mode = pybullet.TORQUE_CONTROL
        total, advance = 0.0, kn.advance
        for t in range(max_steps + 1):
            if t:
                set_torques(robot, motors, torque_mode, forces=torques.tolist(),
                            physicsClientId=cid)  # fmt: skip
                sim_step(physicsClientId=cid)
            joint_reads = joint_states(robot, joints, physicsClientId=cid)
            parts = link_states(robot, links, computeLinkVelocity=velocity, physicsClientId=cid)
            if torso_row >= 0:
                torso = parts[torso_row]
                torso_pos, torso_orn, speed = torso[0], torso[1], torso[6]
            else:
                torso_pos, torso_orn = pybullet.getBasePositionAndOrientation(
                    robot, physicsClientId=cid
                )
                speed = pybullet.getBaseVelocity(robot, physicsClientId=cid)[0]
            if t:
                contacts = contact_points(robot, floor, physicsClientId=cid)
                touching = {c[3] for c in contacts if c[4] == -1}
                feet_now = [1.0 if link in touching else 0.0 for link in foot_links]
            else:  # the reset's observation sees no contacts
                feet_now = no_feet
                world.start_xy = (torso_pos[0], torso_pos[1])
            vals = (*flat(map(position_speed, joint_reads)), *flat(map(centre, parts)),
                    *torso_pos, *euler(torso_orn), *speed, *feet_now)  # fmt: skip
            if t % CHUNK == 0 and t < max_steps:
                block = noise_chunk(row, t)
            done = advance(vals, consts, codes, geom, feet, ep, scratch, obs, stats, norm,
                           block, t, max_steps, ws, bs, sampled)  # fmt: skip
            if not t:  # the dispatcher picked (or compiled) the version for these types
                advance = self._compiled_advance(vals, block, ws, bs, sampled)
            if t and python_reward:
                total += self.reward(self._terms(t - 1))
            elif t and heading_reward:
                partials.append(ep[kn.EP_REWARD])
                angles.append(step_terms[kn.T_ANGLE])
            if done:
                break
        n_steps = int(ep[kn.EP_STEPS])
        if heading_reward:
            total = _with_heading_costs(partials, angles)
        elif not python_reward:
            total = float(ep[kn.EP_TOTAL])
        self._sync_world(n_steps)
        count = float(n_steps) if sampled else 0.0
        return total, n_steps, world.distance_travelled(), stats[0], stats[1], count

    def _compiled_advance(
        self, vals: tuple, block: np.ndarray, ws: tuple, bs: tuple, sampled: bool,
    ) -> Callable[..., bool]:  # fmt: skip
        """:func:`..kernels.advance` compiled for the arguments :meth:`run` just passed it
        through the dispatcher, to be called without the dispatcher for the other steps (it
        costs about a microsecond per step to type 16 arguments it already typed); the
        dispatcher itself where numba holds no exact match.

        Only the policy's arrays and the noise block can change type between episodes (the
        other arguments are arrays this object owns, the reads tuple of this robot, ints and
        a bool); they are keyed by everything numba's array type depends on.
        """
        key = tuple((a.dtype.str, a.ndim, a.flags.c_contiguous, a.flags.f_contiguous,
                     a.flags.writeable, a.flags.aligned) for a in (block, *ws, *bs))  # fmt: skip
        entry = self._entries.get(key)
        if entry is None:
            typeof = kn.advance.typeof_pyval
            args = (vals, self.consts, self.codes, self.geom, self.feet, self.ep, self.scratch,
                    self.obs, np.zeros((2, self.obs.shape[0])), self.norm, block, 0, 0, ws, bs,
                    sampled)  # fmt: skip
            overload = kn.advance.overloads.get(tuple(typeof(a) for a in args))
            entry = kn.advance if overload is None else overload.entry_point
            self._entries[key] = entry
        return entry

    def _terms(self, step: int) -> StepTerms:
        terms = self.terms.tolist()
        return StepTerms(
            alive=terms[kn.T_ALIVE],
            progress=terms[kn.T_PROGRESS],
            electricity=terms[kn.T_ELECTRICITY],
            joints_at_limit_cost=terms[kn.T_LIMIT_COST],
            feet_collision=0.0,
            joints_at_limit=int(terms[kn.T_AT_LIMIT]),
            mean_sq_action=terms[kn.T_MEAN_SQ],
            angle_to_target=terms[kn.T_ANGLE],
            joint_excess=terms[kn.T_EXCESS],
            step=step,
            feet_contact=tuple(self.feet[1].tolist()),
        )

    def _sync_world(self, n_steps: int) -> None:
        """Leave the world where :meth:`BulletWalker.step` would have left it."""
        world = self.world
        ep = self.ep.tolist()  # one conversion to Python floats
        world.torso_xy = (ep[kn.EP_TORSO_X], ep[kn.EP_TORSO_Y])
        world.potential = ep[kn.EP_POTENTIAL]
        world.angle_to_target = ep[kn.EP_ANGLE]
        world._target_dist = ep[kn.EP_DIST]
        world.steps = n_steps
        world._feet = self.feet[0].tolist()
        world.feet_contact = np.array(world._feet, dtype=np.float32)
        world._raw = self.scratch[: self.obs.shape[0]].tolist()
        world.joints_at_limit = int(self.terms[kn.T_AT_LIMIT])
        if world.spec.initial_z is None:  # the reset's torso height, as _calc_state keeps it
            world.initial_z = np.float64(ep[kn.EP_INITIAL_Z])


def _heading(angles: np.ndarray) -> np.ndarray:
    """``rewards.humanoid_es``' wrapped heading, elementwise."""
    return np.arctan2(np.sin(angles), np.cos(angles))


def _with_heading_costs(partials: list, angles: list) -> float:
    """The episode's ``humanoid_es`` return: each step's reward is its partial sum (the kernel's,
    all terms but the last) + (−0.1 · |heading|), the steps added in order from 0.0 as the
    Python loop adds them; the headings in one NumPy call instead of three per step."""
    steps = np.array(partials, dtype=np.float64) + (-0.1 * np.abs(_heading(np.array(angles))))
    total = 0.0
    for reward in steps.tolist():
        total += reward
    return total


@functools.lru_cache(maxsize=1)
def heading_by_arrays() -> bool:
    """Whether NumPy's sin, cos and arctan2 give, on arrays, the numbers of the scalar calls in
    ``rewards.humanoid_es`` (one ufunc loop for both here; checked rather than assumed, as
    :func:`..kernels.blas_modes` checks the BLAS)."""
    rng = np.random.default_rng(2026)
    angles = np.concatenate([
        rng.uniform(-4.0, 4.0, 600), rng.normal(0.0, 1e-3, 100), rng.uniform(-50.0, 50.0, 100),
        [0.0, -0.0, np.pi, -np.pi],
    ])  # fmt: skip
    scalar = [float(np.arctan2(np.sin(a), np.cos(a))) for a in angles.tolist()]
    arrays = [_heading(angles[i : i + n]).tolist() for i, n in ((0, 804), (3, 1), (5, 7))]
    return arrays[0] == scalar and arrays[1] == scalar[3:4] and arrays[2] == scalar[5:12]


def fast_episodes(world: BulletWalker, reward: Reward) -> FastEpisodes | None:
    """The compiled episode loop for ``world`` and ``reward``, or None where it does not apply
    (a rule without a compiled version, or a BLAS that matches no known mode)."""
    if world.spec.alive_bonus not in kn.ALIVE_CODES or world.fall_rule not in kn.FALL_CODES:
        return None
    if len(world.joints) != len(world._motors):
        return None
    blas = kn.blas_modes()
    if blas is None:
        return None
    return FastEpisodes(world, reward, blas)


def fused_policy(policy: Any) -> bool:
    """Whether ``policy`` is a feed-forward policy whose output the compiled step computes."""
    return isinstance(policy, FeedForwardPolicy) and policy.output in ("linear", "tanh") \
        and policy.k == 1
