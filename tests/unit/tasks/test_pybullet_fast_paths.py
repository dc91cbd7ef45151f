"""The compiled PyBullet episode loop gives the numbers of the Python loop, bit for bit.

``PybulletTask._episode`` runs a feed-forward policy through
:mod:`es_tasks.pybullet.episode` (one numba call per step); with ``task._fast`` set
to None the same task runs its Python loop (``BulletWalker.step`` and the policy's
``act_row``), the readable reference. For every robot and every reward and termination
variant, both loops evaluate the same genomes, seeds, normaliser and noise, and every output
(returns, step counts, distances, observation sums) must be equal float for float.
"""

from __future__ import annotations

import numpy as np
import pybullet
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.normaliser import RunningStats
from es_tasks.policies import initial_genome, make_policy
from es_tasks.pybullet import kernels
from es_tasks.pybullet.episode import fused_policy
from es_tasks.pybullet.robots import ROBOTS
from es_tasks.pybullet.world import BulletWalker

CASES = [
    ("Hopper", {}), ("Walker2d", {}), ("HalfCheetah", {}), ("Ant", {}), ("Humanoid", {}),
    ("Hopper", {"reward": "rl"}), ("Walker2d", {"reward": "rl"}),
    ("HalfCheetah", {"reward": "rl"}), ("Ant", {"reward": "rl"}),
    ("Humanoid", {"reward": "rl"}), ("HalfCheetah", {"es_termination": True}),
    ("Humanoid", {"es_variant": "table3"}), ("Humanoid", {"es_variant": "feet_cost"}),
]  # fmt: skip


def test_numpy_sum_array_is_numpys_reduction() -> None:
    rng = np.random.default_rng(0)
    for n in [*range(0, 40), 127, 128, 129, 136, 200, 256, 300, 1000]:
        values = rng.normal(size=n + 3) * 10.0 ** rng.uniform(-4, 4, size=n + 3)
        assert kernels.numpy_sum_array(values, 2, 2 + n) == np.add.reduce(values[2 : 2 + n]), n
    zeros = np.array([-0.0] * 9)
    assert np.signbit(kernels.numpy_sum_array(zeros, 0, 9)) == np.signbit(np.add.reduce(zeros))


def test_blas_mode_found_here() -> None:
    """The fast path needs the small BLAS products reproduced; this machine's must match."""
    assert kernels.blas_modes() is not None


def _evaluate(task, genomes, spec, conditions):
    r = task.evaluate(genomes, spec, conditions)
    return [r.episode_returns, r.episode_steps, r.behaviour, r.obs_sum, r.obs_sumsq,
            np.asarray(r.obs_count)]  # fmt: skip


@pytest.mark.parametrize(("robot", "options"), CASES, ids=[f"{r}{o}" for r, o in CASES])
def test_fast_episodes_equal_the_python_loop(robot: str, options: dict) -> None:
    task = es_tasks.make(f"pybullet/{robot}", **options)
    try:
        assert task._fast is not None  # else the comparison below compares the Python loop
        spec = task.settings["policy"]
        rng = np.random.default_rng(3)
        base = initial_genome(spec, task.obs_dim, task.act_dim, rng)
        scale = np.array([[0.02], [0.3]], dtype=np.float32)  # near the start; far from it
        genomes = base + scale * rng.standard_normal((2, base.size)).astype(np.float32)
        policy = make_policy(spec, task.obs_dim, task.act_dim, genomes[:1], task.action_low,
                             task.action_high)  # fmt: skip
        assert fused_policy(policy)
        stats = RunningStats(task.obs_dim)
        stats.merge(rng.normal(size=task.obs_dim), 1.0 + rng.random(task.obs_dim), 1.0)
        for seeds, normaliser, noise, probability, steps in [
            (np.array([3, 8]), stats.normaliser(), 0.01, 1.0, 130),
            (np.array([5]), None, 0.0, 0.5, 70),  # 64-step noise chunks crossed above
        ]:
            conditions = EvalConditions(
                episode_seeds=seeds, noise_keys=np.array([11, 12]), max_steps=steps,
                action_noise=noise, normaliser=normaliser, obs_sample_probability=probability,
            )  # fmt: skip
            fast = _evaluate(task, genomes, spec, conditions)
            saved, task._fast = task._fast, None
            try:
                slow = _evaluate(task, genomes, spec, conditions)
            finally:
                task._fast = saved
            for got, expected in zip(fast, slow, strict=True):
                assert got.dtype == expected.dtype
                np.testing.assert_array_equal(got, expected)
            assert fast[3].any() or probability < 1.0  # the statistics were exercised
    finally:
        task.close()


def test_the_humanoid_text_reward_finishes_its_headings_in_arrays_here() -> None:
    """On this machine NumPy's trig gives the scalar numbers on arrays, so the Humanoid{}
    case above compares the per-episode heading costs with the Python reward."""
    task = es_tasks.make("pybullet/Humanoid")
    try:
        assert task._fast.codes[kernels.C_REWARD] == kernels.HEADING_REWARD
    finally:
        task.close()


def test_world_after_a_fast_episode_steps_on_like_the_python_loop() -> None:
    """A step-by-step user (the Gymnasium env) resets first; still, the world's state after a
    fast episode is the one the Python loop leaves (distance, contacts, potential)."""
    outcomes = []
    for fast in (True, False):
        task = es_tasks.make("pybullet/HalfCheetah")
        if not fast:
            task._fast = None
        spec = task.settings["policy"]
        genome = initial_genome(spec, task.obs_dim, task.act_dim, np.random.default_rng(1))
        conditions = EvalConditions(episode_seeds=np.array([4]), noise_keys=np.array([2]),
                                    max_steps=40, action_noise=0.01)  # fmt: skip
        task.evaluate(genome[None], spec, conditions)
        w = task.world
        outcomes.append((w.torso_xy, w.potential, w.feet_contact.tolist(), w.steps,
                         w.distance_travelled(), w.joints_at_limit))  # fmt: skip
        task.close()
    assert outcomes[0] == outcomes[1]


def _reset_one_joint_at_a_time(world: BulletWalker, seed: int, init_range: float) -> None:
    """The reset as the original env does it: numpy's draws, one resetJointState per joint."""
    cid = world.client
    pybullet.restoreState(world._state_id, physicsClientId=cid)
    angles = np.random.default_rng(seed).uniform(-init_range, init_range, len(world.joints))
    for joint, angle in zip(world.joints, angles.tolist(), strict=True):
        pybullet.resetJointState(world.robot, joint, angle, 0, physicsClientId=cid)
    world._disable_motors(world.joints)


def _trajectory(world: BulletWalker, actions: np.ndarray) -> list:
    cid, robot = world.client, world.robot
    states = []
    for action in actions:
        states.append((pybullet.getJointStates(robot, world.joints, physicsClientId=cid),
                       pybullet.getLinkStates(robot, world._links, computeLinkVelocity=1,
                                              physicsClientId=cid),
                       pybullet.getBasePositionAndOrientation(robot, physicsClientId=cid),
                       pybullet.getBaseVelocity(robot, physicsClientId=cid)))  # fmt: skip
        world.apply(action)
        pybullet.stepSimulation(physicsClientId=cid)
    return states


@pytest.mark.parametrize("robot", ["Hopper", "Walker2d", "HalfCheetah", "Ant", "Humanoid"])
def test_restart_is_the_one_joint_at_a_time_reset(robot: str) -> None:
    """BulletWalker.restart draws the angles without a Generator and resets all joints in one
    call: the same state, and the same physics after it, as the original's per-joint reset
    (seeds beyond int64 included, which take numpy's path)."""
    world = BulletWalker(ROBOTS[robot])
    try:
        actions = np.random.default_rng(5).uniform(-1, 1, (12, len(world.joints)))
        for seed, init_range in [(3, 0.1), (2**63 - 1, 0.03), (2**64 + 7, 0.1), (0, 0.0)]:
            world.restart(seed, init_range)
            fast = _trajectory(world, actions)
            _reset_one_joint_at_a_time(world, seed, init_range)
            assert fast == _trajectory(world, actions), (seed, init_range)
    finally:
        world.close()
