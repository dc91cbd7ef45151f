"""MuJoCo locomotion tasks against gymnasium's v5 environments, and the batched evaluation.

Equivalence: from the same seed and action sequence, our batched simulation and gymnasium's
env give the same observations, rewards and terminations (to 1e-8) over 1000 steps or until
termination. Evaluation: ``evaluate`` on a batch equals a one-at-a-time gymnasium rollout of
each candidate with the same policy, normaliser and noise stream, whatever the batch.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.base import episode_stream
from es_tasks.mujoco.assets import mujoco_warnings_to_python
from es_tasks.mujoco.episodes import MujocoEpisodes
from es_tasks.normaliser import RunningStats, normalise
from es_tasks.policies import initial_genome, make_policy, num_params

TASKS = ["Swimmer", "Hopper", "HalfCheetah", "Walker2d", "Ant", "Humanoid"]
TOL = 1e-8


def gym_env(name: str) -> gymnasium.Env:
    """Gymnasium's env without wrappers (MuJoCo's deprecation notice kept out of the tree)."""
    with mujoco_warnings_to_python(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gymnasium.make(f"{name}-v5").unwrapped


def reset_side_by_side(ours: MujocoEpisodes, refs: list, seeds: np.ndarray) -> None:
    """Reset our batch and one gymnasium env per row with the same seeds; same observations."""
    obs = ours.reset(seeds)
    for row, (ref, seed) in enumerate(zip(refs, seeds, strict=True)):
        ref_obs, _ = ref.reset(seed=int(seed))
        np.testing.assert_allclose(obs[row], ref_obs, rtol=0, atol=TOL)


@pytest.mark.parametrize("name", TASKS)
def test_batch_matches_gymnasium_step_by_step(name: str) -> None:
    """Three episodes (different seeds, action scales) side by side; each row against its env."""
    ours = MujocoEpisodes(name)
    seeds = np.array([3, 11, 3])
    scales = np.array([0.2, 1.3, 0.05])  # gentle actions keep walkers up; 1.3 leaves ctrlrange
    refs = [gym_env(name) for _ in seeds]
    reset_side_by_side(ours, refs, seeds)
    rng = np.random.default_rng(0)
    live = np.arange(len(seeds))
    lengths = np.zeros(len(seeds), dtype=int)
    for _ in range(1000):
        high = ours.action_high * scales[live, None]
        actions = rng.uniform(-high, high)
        reward, terminated = ours.step(live, actions)
        obs = ours.observe(live)
        for i, row in enumerate(live):
            ref_obs, ref_reward, ref_terminated, _, _ = refs[row].step(actions[i])
            np.testing.assert_allclose(obs[i], ref_obs, rtol=0, atol=TOL)
            assert reward[i] == pytest.approx(ref_reward, rel=0, abs=TOL)
            assert bool(terminated[i]) == ref_terminated
        lengths[live] += 1
        live = live[~terminated]
        if live.size == 0:
            break
    if name in ("Swimmer", "HalfCheetah"):
        assert (lengths == 1000).all()
    else:
        assert (lengths < 1000).any()  # some episode ended: termination was compared too


def test_initial_state_noise_follows_gymnasium_per_task() -> None:
    """The reset noise differs per task in scale and law; the seed alone fixes it."""
    cheetah = MujocoEpisodes("HalfCheetah")
    qpos_a, qvel_a = cheetah.initial_state(5)
    qpos_b, qvel_b = cheetah.initial_state(5)
    np.testing.assert_array_equal(qpos_a, qpos_b)
    np.testing.assert_array_equal(qvel_a, qvel_b)
    assert np.abs(qpos_a - cheetah.init_qpos).max() <= 0.1
    assert np.abs(qvel_a).max() > 0.1  # normal, not uniform(±0.1), velocity noise
    hopper = MujocoEpisodes("Hopper")
    qpos, qvel = hopper.initial_state(5)
    assert np.abs(qpos - hopper.init_qpos).max() <= 5e-3
    assert np.abs(qvel).max() <= 5e-3
    assert not np.array_equal(hopper.initial_state(6)[0], qpos)


def replay_in_gymnasium(
    name: str,
    spec: dict,
    genome: np.ndarray,
    key: int,
    seed: int,
    normaliser,
    p: float,
    noise_std: float,
    max_steps: int,
) -> dict:
    """One candidate's episode in gymnasium, with the documented stream order."""
    env = gym_env(name)
    obs, _ = env.reset(seed=seed)
    ours = MujocoEpisodes(name)
    policy = make_policy(
        spec, ours.obs_dim, ours.act_dim, genome[None], ours.action_low, ours.action_high
    )
    rng = episode_stream(key, seed)
    sampled = rng.random() < p
    noise = rng.standard_normal((max_steps, ours.act_dim))
    total, steps, raw = 0.0, 0, []
    x0 = env.unwrapped.data.qpos[0]
    for t in range(max_steps):
        raw.append(obs)
        action = policy.act(normalise(obs, normaliser)[None, None])[0, 0] + noise_std * noise[t]
        obs, reward, terminated, _, _ = env.step(action)
        total += reward
        steps += 1
        if terminated:
            break
    raw = np.array(raw)
    return {
        "return": total,
        "steps": steps,
        "dx": env.unwrapped.data.qpos[0] - x0,
        "sum": raw.sum(axis=0) if sampled else np.zeros(ours.obs_dim),
        "count": len(raw) if sampled else 0,
    }


@pytest.mark.parametrize("name", ["Hopper", "HalfCheetah"])
def test_evaluate_equals_one_at_a_time_gymnasium(name: str) -> None:
    """Batch of 6 with noise, normaliser and sampling; each candidate replayed in gymnasium.

    Hopper (bins, terminating) exercises the dropping of fallen episodes and the policy
    rebuild; candidates differ enough to fall at different steps.
    """
    task = es_tasks.make(f"mujoco/{name}")
    spec = task.settings["policy"]
    rng = np.random.default_rng(1)
    base = initial_genome(spec, task.obs_dim, task.act_dim, rng)
    genomes = base + 0.3 * rng.standard_normal((6, base.size)).astype(np.float32)
    stats = RunningStats(task.obs_dim)
    stats.merge(rng.normal(size=task.obs_dim), 5.0 + rng.random(task.obs_dim), 3.0)
    norm = stats.normaliser()
    keys = np.arange(100, 106)
    max_steps = 300
    kwargs = dict(
        episode_seeds=np.array([42]), max_steps=max_steps, action_noise=0.01,
        normaliser=norm, obs_sample_probability=0.5,
    )  # fmt: skip
    result = task.evaluate(genomes, spec, EvalConditions(noise_keys=keys, **kwargs))
    for i in range(len(genomes)):
        ref = replay_in_gymnasium(name, spec, genomes[i], keys[i], 42, norm, 0.5, 0.01, max_steps)
        assert result.episode_steps[i, 0] == ref["steps"]
        assert result.episode_returns[i, 0] == pytest.approx(ref["return"], rel=1e-9, abs=1e-9)
        assert result.behaviour[i, 0, 0] == pytest.approx(ref["dx"], abs=1e-12)
        assert result.obs_count[i] == ref["count"]
        np.testing.assert_allclose(result.obs_sum[i], ref["sum"], rtol=1e-12, atol=1e-12)
    if name == "Hopper":
        assert len(set(result.episode_steps[:, 0].tolist())) > 2
    alone = task.evaluate(genomes[3:4], spec, EvalConditions(noise_keys=keys[3:4], **kwargs))
    assert alone.episode_returns[0, 0] == result.episode_returns[3, 0]  # batch-independent


def test_several_episodes_per_candidate_share_initial_states() -> None:
    """Episode j of every candidate starts from seed j's state; seeds differ between episodes."""
    task = es_tasks.make("mujoco/Swimmer")
    spec = task.settings["policy"]
    genome = initial_genome(spec, task.obs_dim, task.act_dim, np.random.default_rng(0))
    genomes = np.stack([genome, genome])
    result = task.evaluate(
        genomes, spec,
        EvalConditions(episode_seeds=np.array([1, 2, 3]), noise_keys=np.array([7, 7]),
                       max_steps=20),
    )  # fmt: skip
    np.testing.assert_array_equal(result.episode_returns[0], result.episode_returns[1])
    assert len(set(result.episode_returns[0].tolist())) == 3
    assert result.behaviour.shape == (2, 3, 2)
    assert result.fitness.shape == (2,)


def test_settings_and_registry() -> None:
    """Table 4: bins for Swimmer and Hopper, linear elsewhere, 2 × 256 for the Humanoid."""
    dims = {
        "Swimmer": (8, 2), "Hopper": (11, 3), "HalfCheetah": (17, 6), "Walker2d": (17, 6),
        "Ant": (105, 8), "Humanoid": (348, 17),
    }  # fmt: skip
    for name, (obs_dim, act_dim) in dims.items():
        task = es_tasks.make(f"mujoco/{name}")
        assert (task.name, task.family) == (f"mujoco/{name}", "mujoco")
        assert (task.obs_dim, task.act_dim) == (obs_dim, act_dim)
        s = task.settings
        assert set(s) == {
            "policy", "normalise", "episodes", "action_noise", "max_steps", "popsize",
            "total_steps", "weight_decay", "shared_episodes", "evaluate_centre",
            "post_eval_episodes", "final_test_episodes",
        }  # fmt: skip
        # what the authors' MuJoCo runs did (EME .ini): no centre, no per-generation
        # post-evaluation but on the Humanoid, each candidate its own episodes
        assert (s["evaluate_centre"], s["shared_episodes"], s["weight_decay"]) == (
            False, False, 0.005)
        assert s["post_eval_episodes"] == (10 if name == "Humanoid" else 0)
        assert s["policy"]["output"] == ("bins" if name in ("Swimmer", "Hopper") else "linear")
        assert s["policy"]["hidden"] == ([256, 256] if name == "Humanoid" else [50])
        assert (s["action_noise"], s["max_steps"], s["normalise"]) == (0.01, 1000, True)
        assert s["popsize"] == (500 if name == "Humanoid" else 40)
        assert task.behaviour_names[0] == "x_displacement"
    # the paper's smallest genome: 1,206 parameters for Halfcheetah and Walker2D
    cheetah = es_tasks.make("mujoco/HalfCheetah")
    assert num_params(cheetah.settings["policy"], 17, 6) == 1206
