"""PyBullet locomotion tasks against ``pybullet_envs_gymnasium``'s original envs.

- ``rl``: observations, rewards and terminations are bit-identical to the original env's.
- every reward component, recomputed by hand from the original env's own pybullet client after
  a recorded step, matches ours;
- ``es`` differs from ``rl`` exactly as paper §5 specifies, per robot;
- ``distance_m`` is the torso's displacement toward the target.
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pybullet
import pybullet_envs_gymnasium  # noqa: F401 (registers the envs)
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.base import episode_stream
from es_tasks.normaliser import normalise
from es_tasks.policies import initial_genome, make_policy, num_params
from es_tasks.pybullet.rewards import humanoid_es, reward_function, rl_reward
from es_tasks.pybullet.robots import ROBOTS
from es_tasks.pybullet.world import DT, BulletWalker, StepTerms

ENV_IDS = {
    "Hopper": "HopperBulletEnv-v0",
    "Walker2d": "Walker2DBulletEnv-v0",
    "HalfCheetah": "HalfCheetahBulletEnv-v0",
    "Ant": "AntBulletEnv-v0",
    "Humanoid": "HumanoidBulletEnv-v0",
}


def original_env(robot: str):
    """The original env, past its first episode (whose first progress step sees a part list
    without the floor: an artefact of the env's lazy loading, not part of the task)."""
    env = gymnasium.make(ENV_IDS[robot]).unwrapped
    env.reset(seed=12345)
    return env


@pytest.fixture(scope="module")
def walkers():
    made: dict[str, BulletWalker] = {}
    yield lambda robot: made.setdefault(robot, BulletWalker(ROBOTS[robot]))
    for walker in made.values():
        walker.close()


@pytest.mark.parametrize("robot", list(ENV_IDS))
def test_rl_is_bit_identical_to_the_original(robot: str, walkers) -> None:
    """Two consecutive episodes (the second after a restoreState), each to 1000 steps or a fall."""
    env, ours = original_env(robot), walkers(robot)
    for seed in (3, 4):
        ref_obs, _ = env.reset(seed=seed)
        obs = ours.reset(seed)
        assert obs.dtype == ref_obs.dtype == np.float32
        np.testing.assert_array_equal(obs, ref_obs)
        rng = np.random.default_rng(seed)
        for _ in range(1000):
            action = rng.normal(0.0, 0.5, ROBOTS[robot].act_dim)
            ref_obs, ref_reward, ref_done, _, _ = env.step(action)
            obs, done, terms = ours.step(action)
            np.testing.assert_array_equal(obs, ref_obs)
            assert rl_reward(terms) == ref_reward
            assert done == ref_done
            if done:
                break
    env.close()


def _torso_and_parts(env) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """Torso position, all part positions and torso roll/pitch/yaw, read by hand from ``env``."""
    client, robot = env._p._client, env.robot
    parts = []
    for part in robot.parts.values():
        body = part.bodies[part.bodyIndex]
        if part.bodyPartIndex == -1:
            pos, _ = pybullet.getBasePositionAndOrientation(body, physicsClientId=client)
        else:
            pos = pybullet.getLinkState(body, part.bodyPartIndex, physicsClientId=client)[0]
        parts.append(pos)
    torso = robot.robot_body
    body = torso.bodies[torso.bodyIndex]
    if torso.bodyPartIndex == -1:
        pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=client)
    else:
        pos, orn = pybullet.getLinkState(body, torso.bodyPartIndex, physicsClientId=client)[:2]
    return np.array(pos), np.array(parts), pybullet.getEulerFromQuaternion(orn)


def _hand_terms(env, action: np.ndarray, before: np.ndarray) -> dict[str, float]:
    """Each reward component of the step just taken in ``env``, from raw pybullet state."""
    client, robot = env._p._client, env.robot
    torso, parts, (_, pitch, yaw) = _torso_and_parts(env)
    x, y = parts[:, 0].mean(), parts[:, 1].mean()
    x0, y0 = before
    progress = (math.hypot(1000 - x0, y0) - math.hypot(1000 - x, y)) / DT
    scaled, speeds = [], []
    for joint in robot.ordered_joints:
        body = joint.bodies[joint.bodyIndex]
        pos, vel = pybullet.getJointState(body, joint.jointIndex, physicsClientId=client)[:2]
        lo, hi = pybullet.getJointInfo(body, joint.jointIndex, physicsClientId=client)[8:10]
        scaled.append(2 * (pos - lo) / (hi - lo) - 1)
        speeds.append(0.1 * vel)
    scaled, speeds = np.array(scaled), np.array(speeds)
    spec = ROBOTS[next(k for k, v in ENV_IDS.items() if v == env.spec.id)]
    z = torso[2]  # the alive test's height (observed z − initial z, plus initial z)
    upright = {
        "Hopper": z > 0.8 and abs(pitch) < 1.0,
        "Walker2d": z > 0.8 and abs(pitch) < 1.0,
        "Ant": z > 0.26,
        "Humanoid": z > 0.78,
    }  # HalfCheetah's depends on the previous step's contacts: checked bit-exactly above
    return {
        "progress": progress,
        "electricity": spec.electricity_cost * np.abs(action * speeds).mean()
        + spec.stall_torque_cost * np.square(action).mean(),
        "joints_at_limit": int(np.sum(np.abs(scaled) > 0.99)),
        "mean_sq_action": float(np.square(action).mean()),
        "angle_to_target": math.atan2(-y, 1000 - x) - yaw,
        "joint_excess": float(np.sum(np.maximum(np.abs(np.clip(scaled, -5, 5)) - 1, 0))),
        "alive_ok": upright.get(spec.name),
        "bonus": 2.0 if spec.name == "Humanoid" else 1.0,
    }


@pytest.mark.parametrize("robot", list(ENV_IDS))
def test_each_component_matches_a_hand_computation(robot: str, walkers) -> None:
    env, ours = original_env(robot), walkers(robot)
    env.reset(seed=8)
    ours.reset(8)
    rng = np.random.default_rng(8)
    for step in range(12):
        action = rng.normal(0.0, 1.5, ROBOTS[robot].act_dim)  # also beyond ±1: costs see it
        _, parts, _ = _torso_and_parts(env)
        before = (parts[:, 0].mean(), parts[:, 1].mean())
        env.step(action)
        _, done, terms = ours.step(action)
        hand = _hand_terms(env, action, before)
        assert terms.progress == pytest.approx(hand["progress"], abs=1e-9)
        assert terms.electricity == pytest.approx(hand["electricity"], abs=1e-6)
        assert terms.joints_at_limit == hand["joints_at_limit"]
        assert terms.joints_at_limit_cost == pytest.approx(-0.1 * hand["joints_at_limit"])
        assert terms.mean_sq_action == pytest.approx(hand["mean_sq_action"], rel=1e-12)
        assert terms.angle_to_target == pytest.approx(hand["angle_to_target"], abs=1e-9)
        assert terms.joint_excess == pytest.approx(hand["joint_excess"], abs=1e-5)
        assert terms.feet_collision == 0.0
        if hand["alive_ok"] is not None:
            assert terms.alive == (hand["bonus"] if hand["alive_ok"] else -1.0)
        if done:
            assert step > 0
            break
    env.close()


def _terms(**changes: float) -> StepTerms:
    base = dict(
        alive=1.0, progress=0.37, electricity=-0.21, joints_at_limit_cost=-0.2,
        feet_collision=0.0, joints_at_limit=2, mean_sq_action=0.44, angle_to_target=0.3,
        joint_excess=0.05,
    )  # fmt: skip
    return StepTerms(**{**base, **changes})


@pytest.mark.parametrize("robot", list(ENV_IDS))
def test_es_reward_differs_from_rl_as_specified(robot: str, walkers) -> None:
    """On real steps: rl − es is exactly the components the paper drops or re-weights."""
    ours = walkers(robot)
    ours.reset(21)
    rng = np.random.default_rng(21)
    rl, es = reward_function(robot, "rl"), reward_function(robot, "es")
    for _ in range(10):
        _, done, t = ours.step(rng.normal(0.0, 0.8, ROBOTS[robot].act_dim))
        dropped = t.alive + t.electricity + t.feet_collision
        expected_gap = {
            "Hopper": dropped + t.joints_at_limit_cost,
            "Walker2d": dropped + t.joints_at_limit_cost,
            "HalfCheetah": dropped,
            "Ant": dropped - 0.01 + 0.01 * t.mean_sq_action,
            "Humanoid": dropped - 0.75 + 10 * t.joint_excess + 0.1 * abs(t.angle_to_target),
        }[robot]
        assert rl(t) - es(t) == pytest.approx(expected_gap, abs=1e-12)
        if done:
            break
    # the humanoid's heading cost is on the wrapped angle, and the excess is weighted by 10
    wrapped = humanoid_es(_terms(angle_to_target=2 * math.pi - 0.1))
    assert wrapped == pytest.approx(0.37 + 0.75 - 0.5 - 0.2 - 0.01, abs=1e-12)


def _replay_in_original(robot: str, genome, spec, key: int, seed: int, max_steps: int):
    """One candidate's episode in the original env with the documented stream order."""
    env = original_env(robot)
    obs, _ = env.reset(seed=seed)
    task_spec = ROBOTS[robot]
    policy = make_policy(spec, task_spec.obs_dim, task_spec.act_dim, genome[None])
    rng = episode_stream(key, seed)
    rng.random()  # the statistics-sampling draw
    noise = rng.standard_normal((max_steps, task_spec.act_dim))
    start = env.robot.robot_body.pose().xyz()[:2].copy()
    total, steps = 0.0, 0
    for t in range(max_steps):
        x = normalise(obs.astype(np.float64), None)
        action = policy.act(x[None, None])[0, 0] + 0.01 * noise[t]
        obs, reward, done, _, _ = env.step(action)
        total += reward
        steps += 1
        if done:
            break
    end = env.robot.robot_body.pose().xyz()[:2]
    distance = math.hypot(1000 - start[0], start[1]) - math.hypot(1000 - end[0], end[1])
    env.close()
    return total, steps, distance


@pytest.mark.parametrize("robot", ["Hopper", "Ant"])
def test_evaluate_rl_equals_the_original_and_distance_is_torso_progress(robot: str) -> None:
    task = es_tasks.make(f"pybullet/{robot}", reward="rl")
    spec = task.settings["policy"]
    rng = np.random.default_rng(2)
    base = initial_genome(spec, task.obs_dim, task.act_dim, rng)
    genomes = base + 0.5 * rng.standard_normal((3, base.size)).astype(np.float32)
    keys, max_steps = np.array([5, 6, 7]), 150
    result = task.evaluate(
        genomes, spec, EvalConditions(episode_seeds=np.array([9]), noise_keys=keys,
                                      max_steps=max_steps, action_noise=0.01),
    )  # fmt: skip
    for i in range(3):
        ret, steps, distance = _replay_in_original(robot, genomes[i], spec, keys[i], 9, max_steps)
        assert result.episode_returns[i, 0] == ret
        assert result.episode_steps[i, 0] == steps
        assert result.behaviour[i, 0, 0] == pytest.approx(distance, abs=1e-12)
    again = task.evaluate(
        genomes[::-1], spec, EvalConditions(episode_seeds=np.array([9]), noise_keys=keys[::-1],
        max_steps=max_steps, action_noise=0.01),
    )  # fmt: skip
    np.testing.assert_array_equal(again.episode_returns[::-1], result.episode_returns)
    task.close()


def test_observation_sums_and_settings() -> None:
    task = es_tasks.make("pybullet/Hopper")
    assert task.reward == "es"
    spec = task.settings["policy"]
    genome = initial_genome(spec, task.obs_dim, task.act_dim, np.random.default_rng(0))
    result = task.evaluate(
        np.stack([genome, genome]), spec, EvalConditions(episode_seeds=np.array([1, 2]),
        noise_keys=np.array([3, 4]), max_steps=30, obs_sample_probability=1.0),
    )  # fmt: skip
    assert (result.obs_count == result.episode_steps.sum(axis=1)).all()
    first = task.world.reset(1)
    assert (result.obs_sum[0] != 0).any() and np.isfinite(result.obs_sum).all()
    assert first.shape == (task.obs_dim,)
    assert result.behaviour_names == ("distance_m",)
    task.close()
    dims = {"Hopper": (15, 3), "HalfCheetah": (26, 6), "Ant": (28, 8), "Walker2d": (22, 6),
            "Humanoid": (44, 17)}  # fmt: skip
    for robot, (obs_dim, act_dim) in dims.items():
        assert f"pybullet/{robot}" in es_tasks.names()
        assert (ROBOTS[robot].obs_dim, ROBOTS[robot].act_dim) == (obs_dim, act_dim)
    humanoid = es_tasks.make("pybullet/Humanoid")
    s = humanoid.settings
    assert (s["episodes"], s["popsize"], s["policy"]["hidden"]) == (3, 500, [256, 256])
    assert num_params(s["policy"], 44, 17) == 81_681
    humanoid.close()
    with pytest.raises(ValueError, match="reward must be one of"):
        es_tasks.make("pybullet/Ant", reward="ppo")
