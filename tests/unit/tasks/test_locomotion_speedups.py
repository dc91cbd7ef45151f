"""The locomotion evaluation's fast paths give the numbers of the straightforward computation.

Each fast path (fewer Python and NumPy calls per step) is checked bit for bit against
the plain NumPy formulas it replaces:

- ``numpy_sum`` (Python floats) is ``np.add.reduce`` for every length and for special values;
- a PyBullet step's observation and reward terms equal the NumPy formulas of
  ``WalkerBase.calc_state`` / ``step`` applied to the same simulator reads, on every robot,
  with actions large enough to push joints past their limits;
- a feed-forward policy with float32 weights (widened as it multiplies) equals the same policy
  with float64 weights, and ``act_row`` equals ``act``;
- ``ActionNoise.row`` equals ``ActionNoise.__call__`` across chunk boundaries;
- ``normalise`` equals ``np.clip((x - mean) / std, -clip, clip)``, NaN and infinities included.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from es_tasks.action_noise import batch_streams
from es_tasks.base import Normaliser
from es_tasks.normaliser import normalise
from es_tasks.policies import make_policy, num_params
from es_tasks.policies.feedforward import FeedForwardPolicy
from es_tasks.policies.spec import resolve_spec
from es_tasks.pybullet.robots import ROBOTS
from es_tasks.pybullet.world import TARGET_X, TARGET_Y, BulletWalker, numpy_sum


def test_numpy_sum_is_numpys_reduction() -> None:
    rng = np.random.default_rng(0)
    for n in [*range(0, 40), 127, 128, 129, 136, 200, 300]:
        for _ in range(20):
            table = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-4, 4, size=(n, 1))
            column = table[:, 1]  # strided, as a column of a parts table
            assert numpy_sum(column.tolist()) == np.add.reduce(column), n
    for special in ([-0.0, -0.0], [-0.0] * 9, [math.inf, 1.0], [math.inf, -math.inf, 2.0] * 4):
        with np.errstate(invalid="ignore"):  # inf - inf
            expected = np.add.reduce(np.array(special))
        got = numpy_sum(special)
        assert (got == expected or (math.isnan(got) and math.isnan(expected)))
        assert math.copysign(1.0, got) == math.copysign(1.0, expected)


def _reference_state(world: BulletWalker) -> np.ndarray:
    """The observation by ``WalkerBase.calc_state``'s NumPy formulas, from fresh reads."""
    cid, robot = world.client, world.robot
    states = pybullet.getJointStates(robot, world.joints, physicsClientId=cid)
    j = np.array([v for (pos, vel, *_), lo, span in zip(states, world._lower, world._range,
                                                        strict=True)
                  for v in (2 * (pos - lo) / span - 1.0, 0.1 * vel)], dtype=np.float32)
    links = pybullet.getLinkStates(robot, world._links, computeLinkVelocity=1,
                                   physicsClientId=cid)
    if world._torso_row >= 0:
        torso_pos, torso_orn, speed = (links[world._torso_row][i] for i in (0, 1, 6))
    else:
        torso_pos, torso_orn = pybullet.getBasePositionAndOrientation(robot,
                                                                      physicsClientId=cid)
        speed = pybullet.getBaseVelocity(robot, physicsClientId=cid)[0]
    rows = [s[0] for s in links]
    if world._base_slot >= 0:
        rows.insert(world._base_slot, torso_pos)
    parts = np.array([*rows, world._floor_pos])
    x, y = parts[:, 0].mean(), parts[:, 1].mean()
    roll, pitch, yaw = pybullet.getEulerFromQuaternion(torso_orn)
    to_target = np.array([TARGET_Y - y, TARGET_X - x])
    angle = np.arctan2(to_target[0], to_target[1]) - yaw
    rot = np.array([[np.cos(-yaw), -np.sin(-yaw), 0], [np.sin(-yaw), np.cos(-yaw), 0],
                    [0, 0, 1]])
    vx, vy, vz = np.dot(rot, np.array(speed))
    more = np.array([np.float64(torso_pos[2]) - world.initial_z, np.sin(angle), np.cos(angle),
                     0.3 * vx, 0.3 * vy, 0.3 * vz, roll, pitch], dtype=np.float32)
    feet = world.feet_contact  # the contacts the observation saw (the previous step's)
    return np.clip(np.concatenate([more, j, feet]), -5, +5), j


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_pybullet_step_equals_the_numpy_formulas(robot: str) -> None:
    world = BulletWalker(ROBOTS[robot])
    try:
        rng = np.random.default_rng(1)
        obs = world.reset(7)
        np.testing.assert_array_equal(obs, _reference_state(world)[0])
        limits = 0
        for _ in range(60):
            action = rng.normal(size=len(world._motors)) * 3.0  # beyond ±1: limits are hit
            feet_seen = world.feet_contact.copy()
            obs, done, terms = world.step(action)
            contacts_after = world.feet_contact.copy()
            world.feet_contact[:] = feet_seen  # the reference reads with the contacts it saw
            state, j = _reference_state(world)
            world.feet_contact[:] = contacts_after
            np.testing.assert_array_equal(obs, state)
            n = len(action)
            assert terms.mean_sq_action == float(np.square(action).mean())
            power = float(np.abs(action * j[1::2]).mean())
            spec = world.spec
            assert terms.electricity == (spec.electricity_cost * power
                                         + spec.stall_torque_cost * terms.mean_sq_action)
            assert terms.joints_at_limit == int(np.count_nonzero(np.abs(j[0::2]) > 0.99))
            positions = np.abs(state[8 : 8 + 2 * n : 2]).astype(np.float64)
            assert terms.joint_excess == float(np.sum(np.maximum(positions - 1.0, 0.0)))
            fallen = terms.alive < 0 and spec.terminates
            assert done == (fallen or not np.isfinite(state).all())
            limits += terms.joints_at_limit
            if done:
                world.reset(int(rng.integers(1000)))
        assert limits > 0  # the at-limit and excess terms were exercised
    finally:
        world.close()


SPECS = [
    {"hidden": [50], "output": "linear"},
    {"hidden": [32, 16], "output": "tanh"},
    {"hidden": [20], "output": "bins"},
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s["output"])
def test_float32_weights_give_float64_weights_numbers(spec: dict) -> None:
    spec = resolve_spec({"type": "feedforward", **spec})
    obs_dim, act_dim, k = 11, 3, 4
    rng = np.random.default_rng(2)
    genomes = (rng.standard_normal((k, num_params(spec, obs_dim, act_dim))) * 0.7)
    genomes = genomes.astype(np.float32)
    low, high = -np.ones(act_dim), np.ones(act_dim)
    fast = make_policy(spec, obs_dim, act_dim, genomes, low, high)
    assert all(w.dtype == np.float32 for w, _ in fast.layers)
    wide = FeedForwardPolicy(spec, obs_dim, act_dim, genomes.astype(np.float64), low, high)
    assert all(w.dtype == np.float64 for w, _ in wide.layers)
    x = rng.standard_normal((k, 5, obs_dim)) * 3
    np.testing.assert_array_equal(fast.act(x), wide.act(x))
    for i in range(k):
        alone = make_policy(spec, obs_dim, act_dim, genomes[i], low, high)
        for r in range(5):
            np.testing.assert_array_equal(alone.act_row(np.ascontiguousarray(x[i, r])),
                                          wide.act(x)[i, r])


def test_humanoid_sized_policy_float32_weights() -> None:
    spec = resolve_spec({"type": "feedforward", "hidden": [256, 256], "output": "linear"})
    rng = np.random.default_rng(3)
    genomes = rng.standard_normal((2, num_params(spec, 348, 17))).astype(np.float32) * 0.1
    x = rng.standard_normal((2, 1, 348))
    fast = make_policy(spec, 348, 17, genomes)
    wide = FeedForwardPolicy(spec, 348, 17, genomes.astype(np.float64), None, None)
    np.testing.assert_array_equal(fast.act(x), wide.act(x))


def test_action_noise_row_equals_the_batch_call() -> None:
    keys, seeds = np.array([5, 6]), np.array([[11, 12], [13, 14]])
    _, batch = batch_streams(keys, seeds, 0.3, 0.05, 4)
    _, single = batch_streams(keys, seeds, 0.3, 0.05, 4)
    for t in range(150):  # past two chunk boundaries
        for row in range(4):
            np.testing.assert_array_equal(single.row(row, t), batch(np.array([row]), t)[0])
    _, silent = batch_streams(keys, seeds, 0.0, 0.0, 4)
    np.testing.assert_array_equal(silent.row(1, 0), np.zeros(4))


def test_normalise_equals_np_clip() -> None:
    rng = np.random.default_rng(4)
    mean, std = rng.normal(size=6), 0.1 + rng.random(6)
    normaliser = Normaliser(mean, std, 5.0)
    x = rng.normal(size=(3, 2, 6)) * 20
    x[0, 0, :4] = [np.nan, np.inf, -np.inf, -0.0]
    expected = np.clip((x - mean) / std, -5.0, 5.0)
    np.testing.assert_array_equal(normalise(x, normaliser), expected)
    assert normalise(x, None) is x
