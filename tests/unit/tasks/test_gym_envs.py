"""The step-by-step Gymnasium envs (es_tasks.gym_env) against the batched evaluation.

Every task passes Gymnasium's env checker, and stepping an env with a policy (plus the noise
the batch adds, :meth:`TaskEnv.batch_noise`) reproduces the batch evaluation of the same
genome, episode seed, noise key and normaliser bit for bit, step for step:

- locomotion (PyBullet, MuJoCo): the batch reports an episode's totals only, so it is run
  once per prefix length t = 1..T (``max_steps=t``); its return and its sum of observations
  (``obs_sample_probability=1``) after t steps must equal the env's running sums after step t,
  exactly; the full episode's length, return, sums and behaviour too;
- double pole and swarm: the batch's ``trace`` gives the states / observations of every step
  (noise-free); with noise, the totals and observation sums of a full episode.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import es_tasks
from es_tasks import EvalConditions, Normaliser
from es_tasks.gym_env import IDS, TaskEnv, gym_id, make_env, simulated_tasks
from es_tasks.normaliser import normalise
from es_tasks.policies import make_policy, num_params

FEEDFORWARD = {"type": "feedforward", "hidden": [16], "output": "linear"}
RECURRENT = {"type": "recurrent", "hidden": 10, "output": "tanh"}

CHECKED = [(name, {}) for name in simulated_tasks()] + [
    ("pybullet/Hopper", {"reward": "rl"}),
    ("pybullet/HalfCheetah", {"reward": "es", "es_termination": True}),
    ("pybullet/Humanoid", {"reward": "es", "es_variant": "feet_cost"}),
    ("mujoco/Humanoid", {"observation": "v4", "reward": "v4"}),
    ("cartpole/LongDoublePole", {"variant": "eme"}),
    ("cartpole/LongDoublePole", {"variant": "paper"}),
    ("swarm/Foraging", {"end_when_exhausted": False}),
]


@pytest.mark.parametrize(("task", "options"), CHECKED, ids=lambda v: str(v))
def test_env_checker_passes(task: str, options: dict) -> None:
    env = make_env(task, **options)
    try:
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=5)
        assert env.observation_space.contains(obs)
        obs2, _ = env.reset(seed=5)
        np.testing.assert_array_equal(obs, obs2)
        _, reward, terminated, _, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and isinstance(terminated, bool)
        for name in env.task.behaviour_names:
            assert name in info
    finally:
        env.close()


def test_every_task_is_registered_with_gymnasium() -> None:
    assert sorted(IDS) == sorted(gym_id(name) for name in simulated_tasks())
    assert set(simulated_tasks()) >= set(es_tasks.names()) - {"load/Humanoid", "load/DoublePole"}
    env = gymnasium.make("es_tasks/pybullet-Hopper", reward="rl", max_steps=3)
    try:
        assert isinstance(env.unwrapped, TaskEnv)
        assert env.unwrapped.task.reward == "rl"
        env.reset(seed=1)
        for _ in range(3):
            *_, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        assert truncated or terminated
    finally:
        env.close()


def _normaliser(rng: np.random.Generator, d: int) -> Normaliser:
    return Normaliser(rng.normal(0.0, 0.2, d), rng.uniform(0.5, 2.0, d))


def _genome(rng: np.random.Generator, spec: dict, task, scale: float = 0.4) -> np.ndarray:
    n = num_params(spec, task.obs_dim, task.act_dim)
    return rng.normal(0.0, scale, n).astype(np.float32)


def _conditions(seed: int, key: int, max_steps: int, std: float,
                normaliser: Normaliser | None) -> EvalConditions:
    return EvalConditions(np.array([seed]), np.array([key]), max_steps, std, normaliser, 1.0)


def _replay_locomotion(env: TaskEnv, genome, spec, seed, key, std, normaliser, max_steps):
    """Step ``env`` with the policy of ``genome`` plus the batch's noise: the running return,
    running raw-observation sum and info after every step."""
    task = env.task
    policy = make_policy(spec, task.obs_dim, task.act_dim, genome[None], task.action_low,
                         task.action_high)
    policy.reset((1,))
    obs, _ = env.reset(seed=seed)
    noise = env.batch_noise(key, std)
    total, obs_sum, records = 0.0, np.zeros(task.obs_dim), []
    for t in range(max_steps):
        raw = np.asarray(obs, dtype=np.float64)
        obs_sum += raw
        action = policy.act(normalise(raw, normaliser)[None, None])[0] + noise(t)
        obs, reward, terminated, truncated, info = env.step(action[0])
        total += reward
        records.append((total, obs_sum.copy(), info))
        if terminated or truncated:
            break
    return records


LOCOMOTION = [
    ("pybullet/Hopper", {"reward": "rl"}, 1000, True),
    ("pybullet/Hopper", {"reward": "es"}, 1000, False),
    ("pybullet/HalfCheetah", {"reward": "es", "es_termination": True}, 300, True),
    ("pybullet/Ant", {"reward": "rl"}, 150, True),
    ("pybullet/Humanoid", {"reward": "es", "es_variant": "feet_cost"}, 300, True),
    ("mujoco/Hopper", {}, 1000, True),
    ("mujoco/HalfCheetah", {}, 150, False),
    ("mujoco/Ant", {}, 100, True),
]


@pytest.mark.parametrize(("task_name", "options", "max_steps", "normalised"), LOCOMOTION,
                         ids=lambda v: str(v))
def test_locomotion_env_steps_as_the_batch(task_name, options, max_steps, normalised) -> None:
    rng = np.random.default_rng(7)
    env = make_env(task_name, max_steps=max_steps, **options)
    batch_task = es_tasks.make(task_name, **options)  # its own simulator, as an evaluator's
    try:
        genome = _genome(rng, FEEDFORWARD, batch_task)
        normaliser = _normaliser(rng, batch_task.obs_dim) if normalised else None
        seed, key, std = 123456789, 987654321, 0.05
        records = _replay_locomotion(env, genome, FEEDFORWARD, seed, key, std, normaliser,
                                     max_steps)
        full = batch_task.evaluate(genome[None], FEEDFORWARD,
                                   _conditions(seed, key, max_steps, std, normaliser))
        assert full.episode_steps[0, 0] == len(records)
        assert full.episode_returns[0, 0] == records[-1][0]
        np.testing.assert_array_equal(full.obs_sum[0], records[-1][1])
        behaviour = [records[-1][2][name] for name in batch_task.behaviour_names]
        np.testing.assert_array_equal(full.behaviour[0, 0], behaviour)
        for t in range(1, min(len(records), 25) + 1):  # every prefix: step for step
            part = batch_task.evaluate(genome[None], FEEDFORWARD,
                                       _conditions(seed, key, t, std, normaliser))
            assert part.episode_steps[0, 0] == t
            assert part.episode_returns[0, 0] == records[t - 1][0], t
            np.testing.assert_array_equal(part.obs_sum[0], records[t - 1][1])
    finally:
        env.close()
        if hasattr(batch_task, "close"):
            batch_task.close()


def test_locomotion_info_carries_the_reward_terms() -> None:
    env = make_env("pybullet/Hopper", reward="rl")
    try:
        env.reset(seed=3)
        _, reward, _, _, info = env.step(np.full(3, 0.3))
        terms = (info["alive"] + info["progress"] + info["electricity"]
                 + info["joints_at_limit_cost"] + info["feet_collision"])
        assert reward == terms
        assert "distance_m" in info
    finally:
        env.close()
    env = make_env("mujoco/Hopper")
    env.reset(seed=3)
    _, reward, _, _, info = env.step(np.full(3, 0.3))
    assert reward == pytest.approx(info["reward_forward"] + info["reward_survive"]
                                   + info["reward_ctrl"])
    assert "x_displacement" in info


def _recurrent_replay(env: TaskEnv, genome, seed, key, std, normaliser, max_steps, robots=None):
    task = env.task
    policy = make_policy(RECURRENT, task.obs_dim, task.act_dim, genome[None])
    policy.reset((1,) if robots is None else (robots,))
    obs, _ = env.reset(seed=seed)
    noise = env.batch_noise(key, std)
    out = {"obs": [], "reward": [], "obs_sum": np.zeros(task.obs_dim), "actions": [],
           "states": [], "info": None}
    for t in range(max_steps):
        raw = np.asarray(obs, dtype=np.float64)
        out["obs"].append(raw.copy())
        for row in raw.reshape(-1, task.obs_dim):  # robot after robot, as the kernel sums
            out["obs_sum"] += row
        x = normalise(raw, normaliser)
        action = policy.act(x[None] if robots else x[None, None])[0] + noise(t)
        action = action.reshape(env.action_space.shape)
        out["actions"].append(action.copy())
        obs, reward, terminated, truncated, info = env.step(action)
        if robots is None:
            out["states"].append(env._stepper.state[:, 0].copy())
        out["reward"].append(reward)
        out["info"] = info
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("variant", ["evorobotpy", "eme", "paper"])
def test_double_pole_env_steps_as_the_batch(variant: str) -> None:
    rng = np.random.default_rng(11)
    env = make_env("cartpole/LongDoublePole", variant=variant)
    task = es_tasks.make("cartpole/LongDoublePole", variant=variant)
    genome = _genome(rng, RECURRENT, task, scale=0.5)
    seeds = np.array([5, 77, 901])
    result, states, actions = task.trace(genome[None], RECURRENT, episode_seeds=seeds,
                                         max_steps=1000)
    for j, seed in enumerate(seeds):
        run = _recurrent_replay(env, genome, int(seed), 0, 0.0, None, 1000)
        steps = len(run["reward"])
        assert steps == result.episode_steps[0, j]
        np.testing.assert_array_equal(np.array(run["states"]), states[0, j, 1 : steps + 1])
        np.testing.assert_array_equal(np.array(run["actions"])[:, 0], actions[0, j, :steps])
        assert run["info"]["balanced_steps"] == result.behaviour[0, j, 0]
        assert run["info"]["mean_abs_x"] == result.behaviour[0, j, 1]
        assert run["info"]["failure"] == result.behaviour[0, j, 2]
        assert sum(run["reward"]) == pytest.approx(result.episode_returns[0, j], abs=1e-12)
    # with action noise and a normaliser: the full episode's totals and observation sums
    normaliser = _normaliser(rng, 3)
    for seed, key in ((5, 31), (901, 4)):
        run = _recurrent_replay(env, genome, seed, key, 0.2, normaliser, 1000)
        batch = task.evaluate(genome[None], RECURRENT, _conditions(seed, key, 1000, 0.2,
                                                                    normaliser))
        assert len(run["reward"]) == batch.episode_steps[0, 0]
        np.testing.assert_array_equal(run["obs_sum"], batch.obs_sum[0])
        assert run["info"]["balanced_steps"] == batch.behaviour[0, 0, 0]


def test_swarm_env_steps_as_the_batch() -> None:
    rng = np.random.default_rng(13)
    env = make_env("swarm/Foraging", max_steps=300)
    task = es_tasks.make("swarm/Foraging")
    robots = task.params.robots
    genome = _genome(rng, RECURRENT, task, scale=0.5)
    seeds = np.array([3, 8])
    result, records = task.trace(genome[None], RECURRENT, episode_seeds=seeds, max_steps=300)
    for j, seed in enumerate(seeds):
        run = _recurrent_replay(env, genome, int(seed), 0, 0.0, None, 300, robots)
        steps = len(run["reward"])
        assert steps == result.episode_steps[0, j]
        np.testing.assert_array_equal(np.array(run["obs"]), records["obs"][0, j, :steps])
        np.testing.assert_array_equal(np.cumsum(run["reward"]),
                                      records["delivered"][0, j, 1 : steps + 1])
        assert run["info"]["food_collected"] == result.behaviour[0, j, 0]
    normaliser = _normaliser(rng, task.obs_dim)
    run = _recurrent_replay(env, genome, 8, 21, 0.3, normaliser, 300, robots)
    batch = task.evaluate(genome[None], RECURRENT, _conditions(8, 21, 300, 0.3, normaliser))
    assert len(run["reward"]) == batch.episode_steps[0, 0]
    assert sum(run["reward"]) == batch.episode_returns[0, 0]
    np.testing.assert_array_equal(run["obs_sum"], batch.obs_sum[0])


def test_reset_without_seed_draws_reproducible_episode_seeds() -> None:
    env = make_env("cartpole/LongDoublePole")
    env.reset(seed=42)
    first = [env.reset()[0] for _ in range(3)]
    seeds = [env.episode_seed]
    env.reset(seed=42)
    again = [env.reset()[0] for _ in range(3)]
    np.testing.assert_array_equal(first, again)
    assert env.episode_seed == seeds[0]
    obs, _ = env.reset(options={"episode_seed": 9})
    np.testing.assert_array_equal(obs, make_env("cartpole/LongDoublePole").reset(seed=9)[0])
