"""es_tasks.load: the load generators stand in for the real tasks, sleep, and return results the
optimizer admits."""

from __future__ import annotations

import time

import numpy as np
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.load import TARGET
from es_tasks.policies import initial_genome, num_params


def _conditions(k: int, episodes: int = 2, max_steps: int = 7) -> EvalConditions:
    return EvalConditions(episode_seeds=np.arange(episodes), noise_keys=np.arange(k),
                          max_steps=max_steps, action_noise=0.01, obs_sample_probability=1.0)


@pytest.mark.parametrize(("load", "real", "options"), [
    ("load/Humanoid", "mujoco/Humanoid", {"observation": "v4", "reward": "v4"}),
    ("load/Humanoid", "mujoco/Humanoid", {}),
    ("load/DoublePole", "cartpole/LongDoublePole", {"variant": "eme"}),
])
def test_stands_in_for_the_real_task(load, real, options):
    """Same sizes, behaviour names and Table-4 settings as the real task (built here: the
    load task's constants must not drift from it); a family of its own."""
    fake, true = es_tasks.make(load, **options), es_tasks.make(real, **options)
    assert (fake.obs_dim, fake.act_dim) == (true.obs_dim, true.act_dim)
    assert fake.behaviour_names == tuple(true.behaviour_names)
    assert fake.settings == true.settings
    assert fake.family == es_tasks.family_of(load) == "load"


def test_result_shape_and_determinism():
    task = es_tasks.make("load/DoublePole", seconds_per_step=0.0)
    spec = task.settings["policy"]
    rng = np.random.default_rng(3)
    genomes = np.stack([initial_genome(spec, 3, 1, rng) for _ in range(3)])
    result = task.evaluate(genomes, spec, _conditions(3))
    assert result.episode_returns.shape == result.episode_steps.shape == (3, 2)
    assert result.behaviour.shape == (3, 2, len(task.behaviour_names))
    assert result.obs_sum.shape == result.obs_sumsq.shape == (3, task.obs_dim)
    assert result.obs_count.shape == (3,)
    assert (result.episode_steps == 7).all()  # full-length episodes: the budget advances
    expected = -np.mean((genomes.astype(np.float64) - TARGET) ** 2, axis=1)
    np.testing.assert_allclose(result.fitness, expected)
    again = task.evaluate(genomes[::-1], spec, _conditions(3))  # any order, any batch
    np.testing.assert_array_equal(again.fitness, result.fitness[::-1])


def test_episode_steps_option_caps_at_max_steps():
    task = es_tasks.make("load/DoublePole", seconds_per_step=0.0, episode_steps=30)
    spec = task.settings["policy"]
    genome = np.zeros((1, num_params(spec, 3, 1)), np.float32)
    assert (task.evaluate(genome, spec, _conditions(1, max_steps=1000)).episode_steps
            == 30).all()
    assert (task.evaluate(genome, spec, _conditions(1, max_steps=10)).episode_steps == 10).all()


def test_sleeps_at_least_the_stated_time():
    task = es_tasks.make("load/Humanoid", observation="v4", seconds_per_step=0.002)
    spec = {**task.settings["policy"], "hidden": [4]}  # a small net: the sleep is what counts
    genomes = np.zeros((2, num_params(spec, task.obs_dim, task.act_dim)), np.float32)
    stated = task.seconds_for(2, 3, 20)
    assert stated == pytest.approx(2 * 3 * 20 * 0.002)
    t0 = time.monotonic()
    task.evaluate(genomes, spec, _conditions(2, episodes=3, max_steps=20))
    assert time.monotonic() - t0 >= stated


@pytest.mark.parametrize(("name", "options"), [
    ("load/Humanoid", {"observation": "v3"}),
    ("load/Humanoid", {"seconds_per_step": -1.0}),
    ("load/DoublePole", {"variant": "nope"}),
    ("load/DoublePole", {"episode_steps": 2.5}),
])
def test_bad_options_are_refused_by_name(name, options):
    with pytest.raises(ValueError, match=next(iter(options))):
        es_tasks.make(name, **options)


def test_wrong_genome_length_is_refused():
    task = es_tasks.make("load/DoublePole", seconds_per_step=0.0)
    with pytest.raises(ValueError, match="genomes must be"):
        task.evaluate(np.zeros((1, 5), np.float32), task.settings["policy"], _conditions(1))
