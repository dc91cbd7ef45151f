"""The authors' ES variants of the PyBullet tasks (options ``es_variant``, ``es_termination``).

- Humanoid: each ``es_variant``'s per-step reward, recomputed here from the observation, the
  world's heading and pybullet's own contact query, matches the task's; an evaluated episode
  returns the sum of those rewards; the joints start within each variant's range.
- HalfCheetah: with ``es_termination`` a policy that falls (large constant torques) ends its
  episode exactly where the authors' rule says (torso below 0.3, |pitch| > 1 or a shin/thigh
  on the floor at the previous step) and runs the full episode without it.
- The options are validated with errors naming the bad value; the defaults are unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.policies import num_params
from es_tasks.pybullet.rewards import (
    humanoid_es,
    humanoid_es_feet_cost,
    humanoid_es_table3,
    reward_function,
)
from es_tasks.pybullet.world import StepTerms

VARIANTS = ("text", "table3", "feet_cost")
N_JOINTS = 17


def _contacts(world) -> tuple[float, ...]:
    """1.0 per foot link touching the floor, straight from pybullet."""
    points = pybullet.getContactPoints(world.robot, world.floor, physicsClientId=world.client)
    touching = {p[3] for p in points if p[4] == -1}
    return tuple(1.0 if link in touching else 0.0 for link in world.foot_links)


def _pitch(world) -> float:
    """The torso's pitch, from pybullet."""
    cid = world.client
    if world.torso_link >= 0:
        orn = pybullet.getLinkState(world.robot, world.torso_link, physicsClientId=cid)[1]
    else:
        orn = pybullet.getBasePositionAndOrientation(world.robot, physicsClientId=cid)[1]
    return pybullet.getEulerFromQuaternion(orn)[1]


def _expected_humanoid(variant: str, obs: np.ndarray, progress: float, angle: float,
                       feet: tuple[float, ...], step: int) -> float:  # fmt: skip
    """The variant's reward written out from the authors' formulas (module docstring)."""
    q = np.abs(obs[8 : 8 + 2 * N_JOINTS : 2].astype(np.float64))
    at_limit = int(np.sum(q > 0.99))
    excess = float(np.sum(np.maximum(q - 1.0, 0.0)))
    if variant == "text":
        wrapped = (angle + math.pi) % (2 * math.pi) - math.pi
        return progress + 0.75 - 10 * excess - 0.1 * at_limit - 0.1 * abs(wrapped)
    if variant == "table3":
        return progress + 0.75 - 10 * excess - 0.1 * at_limit - 0.1 * angle**2
    both_off, both_on = feet == (0.0, 0.0), feet == (1.0, 1.0)
    feet_cost = -1.0 if both_off else (-0.33 if both_on else 0.0)
    p = float(np.clip(progress, -1, 1)) if step < 200 else progress
    return p + 1.0 + feet_cost - 0.1 * at_limit - 0.1 * angle**2


@pytest.fixture(scope="module")
def humanoids():
    tasks = {v: es_tasks.make("pybullet/Humanoid", es_variant=v) for v in VARIANTS}
    yield tasks
    for task in tasks.values():
        task.close()


@pytest.mark.parametrize("variant", VARIANTS)
def test_humanoid_variant_reward_recomputed_on_real_steps(variant: str, humanoids) -> None:
    task = humanoids[variant]
    world = task.world
    seen_feet, steps = set(), 0
    for seed, scale in ((3, 0.0), (4, 0.5), (5, 1.0), (6, 2.0)):
        world.reset(seed, task.init_range)
        rng = np.random.default_rng(seed)
        for t in range(1000):
            obs, done, terms = world.step(rng.normal(0.0, scale, N_JOINTS))
            feet = _contacts(world)
            seen_feet.add(feet)
            assert terms.step == t
            assert terms.feet_contact == feet
            expected = _expected_humanoid(
                variant, obs, terms.progress, world.angle_to_target, feet, t
            )
            assert task._reward(terms) == pytest.approx(expected, abs=1e-9)
            steps += 1
            if done:
                # every variant ends at z <= 0.78 (z = observed z - 0.8, plus 0.8)
                assert obs[0] + 0.8 <= 0.78
                break
            assert obs[0] + 0.8 > 0.78
    assert steps > 40
    assert {(0.0, 0.0), (1.0, 1.0)} <= seen_feet  # both feet-cost cases occurred


def test_humanoid_variants_differ_as_the_authors_code() -> None:
    """On one set of terms: the gaps between the variants are exactly their differences."""
    t = StepTerms(
        alive=2.0, progress=0.4, electricity=-0.3, joints_at_limit_cost=-0.2, feet_collision=0.0,
        joints_at_limit=2, mean_sq_action=0.1, angle_to_target=2 * math.pi - 0.5,
        joint_excess=0.05, step=10, feet_contact=(1.0, 1.0),
    )  # fmt: skip
    a = t.angle_to_target
    assert humanoid_es(t) == pytest.approx(0.4 + 0.75 - 0.5 - 0.2 - 0.1 * 0.5, abs=1e-12)
    assert humanoid_es_table3(t) == pytest.approx(0.4 + 0.75 - 0.5 - 0.2 - 0.1 * a * a, abs=1e-12)
    feet_cost = 0.4 + 1.0 - 0.33 - 0.2 - 0.1 * a * a  # both feet on the floor: -0.33
    assert humanoid_es_feet_cost(t) == pytest.approx(feet_cost, abs=1e-12)
    # progress is clipped to +-1 in the first 200 steps only (steps 0..199)
    fast = {**{f: getattr(t, f) for f in t.__slots__}, "progress": 3.0, "feet_contact": (0.0, 1.0)}
    early, late = StepTerms(**{**fast, "step": 199}), StepTerms(**{**fast, "step": 200})
    assert humanoid_es_feet_cost(early) == pytest.approx(1.0 + 1.0 - 0.2 - 0.1 * a * a)
    assert humanoid_es_feet_cost(late) == pytest.approx(3.0 + 1.0 - 0.2 - 0.1 * a * a)
    airborne = StepTerms(**{**fast, "step": 300, "feet_contact": (0.0, 0.0)})
    assert humanoid_es_feet_cost(airborne) == pytest.approx(3.0 + 1.0 - 1.0 - 0.2 - 0.1 * a * a)
    assert humanoid_es_table3(late) == pytest.approx(3.0 + 0.75 - 0.5 - 0.2 - 0.1 * a * a)


@pytest.mark.parametrize("variant", VARIANTS)
def test_humanoid_evaluate_sums_the_variant_reward(variant: str, humanoids) -> None:
    """End to end: the task's episode return is the sum of the recomputed rewards."""
    task = humanoids[variant]
    spec = task.settings["policy"]
    genome = np.zeros(num_params(spec, task.obs_dim, task.act_dim), dtype=np.float32)
    genome[-N_JOINTS:] = np.linspace(-0.6, 0.6, N_JOINTS)  # output biases: constant torques
    result = task.evaluate(
        genome[None], spec,
        EvalConditions(episode_seeds=np.array([11]), noise_keys=np.array([0]), max_steps=200,
                       action_noise=0.0),
    )  # fmt: skip
    world = task.world
    world.reset(11, task.init_range)
    total, steps = 0.0, 0
    for t in range(200):
        obs, done, terms = world.step(genome[-N_JOINTS:].astype(np.float64))
        total += _expected_humanoid(
            variant, obs, terms.progress, world.angle_to_target, _contacts(world), t
        )
        steps += 1
        if done:
            break
    assert result.episode_steps[0, 0] == steps
    assert result.episode_returns[0, 0] == pytest.approx(total, abs=1e-8)


def _joint_angles(world) -> np.ndarray:
    states = pybullet.getJointStates(world.robot, world.joints, physicsClientId=world.client)
    return np.array([s[0] for s in states])


@pytest.mark.parametrize(
    ("options", "half_range"),
    [
        ({}, 0.1),
        ({"es_variant": "text"}, 0.1),
        ({"es_variant": "table3"}, 0.03),
        ({"es_variant": "feet_cost"}, 0.03),
        ({"reward": "rl"}, 0.1),
        ({"es_variant": "table3", "init_range": 0.1}, 0.1),
        ({"init_range": 0.05}, 0.05),
    ],
)
def test_initial_joint_ranges(options: dict, half_range: float) -> None:
    task = es_tasks.make("pybullet/Humanoid", **options)
    assert task.init_range == half_range
    angles = []
    for seed in range(5):
        task.world.reset(seed, task.init_range)
        angles.append(_joint_angles(task.world))
        draws = np.random.default_rng(seed).uniform(-half_range, half_range, N_JOINTS)
        np.testing.assert_allclose(angles[-1], draws, rtol=0, atol=1e-12)
    spread = np.abs(np.concatenate(angles))
    assert spread.max() <= half_range
    assert spread.max() > 0.9 * half_range  # the whole range is used, not a narrower one
    task.close()


@pytest.fixture(scope="module")
def cheetahs():
    tasks = {on: es_tasks.make("pybullet/HalfCheetah", es_termination=on) for on in (True, False)}
    yield tasks
    for task in tasks.values():
        task.close()


@pytest.mark.parametrize("action", [1.0, -1.0, "alternate"])
def test_half_cheetah_es_termination(action, cheetahs) -> None:
    """A falling policy's episode ends exactly where the rule fires, and only with the rule."""
    a = np.array([1.0, -1.0] * 3) if action == "alternate" else np.full(6, action)
    lengths, rewards = {}, {}
    for on, task in cheetahs.items():
        world = task.world
        world.reset(5, task.init_range)
        previous = (0.0,) * 6  # contacts of the previous step (none before the first)
        rewards[on] = []
        for _ in range(1000):
            obs, done, terms = world.step(a)
            rewards[on].append(task._reward(terms))
            z, pitch = obs[0] + world.initial_z, _pitch(world)
            shin_or_thigh = any(previous[i] > 0 for i in (1, 2, 4, 5))
            rule = z < 0.3 or abs(pitch) > 1.0 or shin_or_thigh
            assert done == (on and rule)
            previous = _contacts(world)
            assert terms.feet_contact == previous
            if done:
                break
        lengths[on] = len(rewards[on])
    assert lengths[True] < 100  # large constant torques topple it within a few steps
    assert lengths[False] == 1000
    # the rule ends the episode and changes nothing else (reward progress - 0.1 per limit)
    assert rewards[True] == rewards[False][: lengths[True]]


def test_half_cheetah_evaluate_ends_early_with_the_rule(cheetahs) -> None:
    steps = {}
    for on, task in cheetahs.items():
        spec = task.settings["policy"]
        genome = np.zeros(num_params(spec, task.obs_dim, task.act_dim), dtype=np.float32)
        genome[-6:] = 1.0  # output biases: full torque on every joint
        result = task.evaluate(
            genome[None], spec,
            EvalConditions(episode_seeds=np.array([5]), noise_keys=np.array([0]),
                           max_steps=300, action_noise=0.0),
        )  # fmt: skip
        steps[on] = int(result.episode_steps[0, 0])
    assert steps[True] < 100
    assert steps[False] == 300


def test_defaults_are_unchanged() -> None:
    humanoid = es_tasks.make("pybullet/Humanoid")
    assert (humanoid.es_variant, humanoid.init_range) == ("text", 0.1)
    assert humanoid._reward is humanoid_es
    humanoid.close()
    cheetah = es_tasks.make("pybullet/HalfCheetah")
    assert cheetah.es_termination is False and cheetah.world.fall_rule is None
    cheetah.close()
    assert reward_function("Humanoid", "es", "table3") is humanoid_es_table3


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("pybullet/Humanoid", {"es_variant": "paper"}, r"es_variant must be one of .*'paper'"),
        ("pybullet/Humanoid", {"es_variant": "table3", "reward": "rl"},
         r"es_variant='table3' .* reward='rl'"),
        ("pybullet/Ant", {"es_variant": "table3"}, r"pybullet/Humanoid only.*pybullet/Ant"),
        ("pybullet/HalfCheetah", {"es_termination": "yes"},
         r"es_termination must be true or false, got 'yes'"),
        ("pybullet/HalfCheetah", {"es_termination": 1}, r"true or false, got 1"),
        ("pybullet/HalfCheetah", {"es_termination": True, "reward": "rl"},
         r"es_termination=True .* reward='rl'"),
        ("pybullet/Hopper", {"es_termination": True}, r"HalfCheetah only.*pybullet/Hopper"),
        ("pybullet/Humanoid", {"init_range": -0.1}, r"must be finite and >= 0, got -0.1"),
        ("pybullet/Humanoid", {"init_range": "0.03"}, r"init_range must be a number.*'0.03'"),
        ("pybullet/Humanoid", {"init_range": float("nan")}, r"init_range .* got nan"),
    ],
)  # fmt: skip
def test_options_are_validated(name: str, options: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        es_tasks.make(name, **options)
