"""A PyBullet episode of a feed-forward policy with one compiled call per control step.

``PybulletTask._episode`` steps through :meth:`BulletWalker.step` and the policy's ``act_row``:
about 60 Python-level operations per step around ``stepSimulation``. Here each step is the
simulator calls (torques, step, joint, link and contact reads, the Euler angles) and one call
of :func:`~es_tasks.pybullet.kernels.advance`, which computes the observation, the reward
terms, the termination and the next action (statistics, normaliser, policy, action noise,
torques) with the same operations as the Python path, so that the numbers are the same bit
for bit (tests/unit/test_pybullet_fast_paths.py).

:func:`fast_episodes` says whether a task can use it: a feed-forward policy with a linear or
tanh output, a robot whose rules have a compiled version, and a BLAS whose small products
:func:`~es_tasks.pybullet.kernels.blas_modes` could match. Otherwise the task keeps its Python
loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet

from es_tasks.action_noise import ActionNoise
from es_tasks.base import Normaliser
from es_tasks.policies.feedforward import FeedForwardPolicy
from es_tasks.pybullet import kernels as kn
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
        c[kn.C_TERMINATES] = spec.terminates
        c[kn.C_Z32] = spec.initial_z is not None  # float32 + Python float stays float32
        c[kn.C_JOINTS], c[kn.C_LINKS], c[kn.C_BASE_SLOT] = n, len(world._links), world._base_slot
        c[kn.C_FUSED_DOT], c[kn.C_FUSED_ROT] = blas
        self.consts = np.zeros(kn.K_SIZE)
        k = self.consts
        k[kn.K_FLOOR_X], k[kn.K_FLOOR_Y] = world._floor_pos[0], world._floor_pos[1]
        k[kn.K_ELECTRICITY], k[kn.K_STALL] = spec.electricity_cost, spec.stall_torque_cost
        k[kn.K_LIMIT] = spec.joints_at_limit_cost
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

    def run(
        self, policy: FeedForwardPolicy, seed: int, init_range: float, row: int,
        noise: ActionNoise, max_steps: int, normaliser: Normaliser | None, sampled: bool,
    ) -> tuple[float, int, float, np.ndarray, np.ndarray, float]:  # fmt: skip
        """``PybulletTask._episode``: (return, steps, distance, obs sum, obs sum of squares,
        obs count)."""
        world, codes, consts, geom, feet, ep = (
            self.world, self.codes, self.consts, self.geom, self.feet, self.ep
        )
        obs, scratch, torques, norm = self.obs, self.scratch, self.torques, self.norm
        obs[:] = world.reset(seed, init_range)
        feet[:] = 0.0
        ep[:] = 0.0
        ep[kn.EP_INITIAL_Z], ep[kn.EP_POTENTIAL] = world.initial_z, world.potential
        codes[kn.C_TANH] = policy.output == "tanh"
        codes[kn.C_NORMALISED] = normaliser is not None
        if normaliser is not None:
            norm[0], norm[1] = normaliser.mean, normaliser.std
            consts[kn.K_CLIP] = normaliser.clip
        stats = np.zeros((2, obs.shape[0]))
        ws, bs = policy._ws, policy._bs
        noise_row = noise.row
        kn.first_action(obs, consts, codes, geom, scratch, stats, norm, noise_row(row, 0), ws, bs,
                       sampled)  # fmt: skip
        cid, robot, motors, joints, links = (
            world.client, world.robot, world._motors, world.joints, world._links
        )
        torso_row, floor, foot_links = world._torso_row, world.floor, world.foot_links
        velocity = int(torso_row >= 0)
        python_reward = codes[kn.C_REWARD] == kn.PYTHON_REWARD
        set_torques, sim_step = pybullet.setJointMotorControlArray, pybullet.stepSimulation
        joint_states, link_states = pybullet.getJointStates, pybullet.getLinkStates
        contact_points, euler = pybullet.getContactPoints, pybullet.getEulerFromQuaternion
        torque_mode = pybullet.TORQUE_CONTROL
        feet_now = feet[1]
        total, n_steps = 0.0, 0
        for t in range(max_steps):
            set_torques(robot, motors, torque_mode, forces=torques.tolist(),
                        physicsClientId=cid)  # fmt: skip
            sim_step(physicsClientId=cid)
            positions, speeds, _, _ = zip(
                *joint_states(robot, joints, physicsClientId=cid), strict=True
            )
            parts = link_states(robot, links, computeLinkVelocity=velocity, physicsClientId=cid)
            if torso_row >= 0:
                torso = parts[torso_row]
                torso_pos, torso_orn, speed = torso[0], torso[1], torso[6]
            else:
                torso_pos, torso_orn = pybullet.getBasePositionAndOrientation(
                    robot, physicsClientId=cid
                )
                speed = pybullet.getBaseVelocity(robot, physicsClientId=cid)[0]
            xs, ys, _ = zip(*[part[0] for part in parts], strict=True)
            contacts = contact_points(robot, floor, physicsClientId=cid)
            touching = {c[3] for c in contacts if c[4] == -1}
            feet_now[:] = [1.0 if link in touching else 0.0 for link in foot_links]
            vals = positions + speeds + xs + ys + torso_pos + euler(torso_orn) + speed
            more = t + 1 < max_steps
            step_noise = noise_row(row, t + 1) if more else torques
            n_steps += 1
            done = kn.advance(vals, consts, codes, geom, feet, ep, scratch, obs, stats, norm,
                             step_noise, ws, bs, sampled, more)  # fmt: skip
            if python_reward:
                total += self.reward(self._terms(t))
            if done:
                break
        if not python_reward:
            total = float(ep[kn.EP_TOTAL])
        self._sync_world(n_steps)
        count = float(n_steps) if sampled else 0.0
        return total, n_steps, world.distance_travelled(), stats[0], stats[1], count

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
        world, ep = self.world, self.ep
        world.torso_xy = (float(ep[kn.EP_TORSO_X]), float(ep[kn.EP_TORSO_Y]))
        world.potential = float(ep[kn.EP_POTENTIAL])
        world.angle_to_target = float(ep[kn.EP_ANGLE])
        world._target_dist = float(ep[kn.EP_DIST])
        world.steps = n_steps
        world._feet = self.feet[0].tolist()
        world.feet_contact = self.feet[0].astype(np.float32)
        world._raw = self.scratch[: self.obs.shape[0]].tolist()
        world.joints_at_limit = int(self.terms[kn.T_AT_LIMIT])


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
