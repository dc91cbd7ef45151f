"""Post-evaluation episodes feed the observation normaliser under ``protocol: paper``, as every
rollout of the authors' evolution does (EME ``policy.py:193-196``, ER ``bin/policy.py:189-192``;
docs/fidelity.md row 19), and nothing under ``standard``.

Which episodes are sampled is chosen by the optimizer, new every generation (the authors draw
it from numpy's global stream), while the episodes and their action noise stay the same every
generation; the tasks honour the choice without touching the noise; the sums come back one row
per sampled episode, so a post-evaluation split over evaluators feeds exactly what one
evaluated in one piece feeds; the next generation's normaliser includes them.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

import es_tasks
from conftest import REPO
from es_optimizer.evaluation import evaluate
from es_optimizer.evolve_cli import read_params
from es_optimizer.run.config import PARAMETERS, resolve
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.local import evolve_locally
from es_optimizer.run.pipeline import Pipeline
from es_optimizer.run.post_eval import (
    EpisodeResults,
    PostEvalSchedule,
    post_eval_conditions,
    post_eval_sampled,
)
from es_optimizer.run.work import work_of
from es_tasks import EvalConditions, policies
from es_tasks.normaliser import RunningStats

#: Small runs of each task family that samples observations; p high enough to sample often.
SMALL = {
    "cartpole/LongDoublePole": {"popsize": 6, "episodes": 2, "max_steps": 40},
    "mujoco/Hopper": {"popsize": 4, "episodes": 1, "max_steps": 15},
    "pybullet/Hopper": {"popsize": 4, "episodes": 1, "max_steps": 10},
    "swarm/Foraging": {"popsize": 4, "episodes": 1, "max_steps": 5},
}


def _config(task_name: str = "cartpole/LongDoublePole", **changes):
    task = es_tasks.make(task_name)
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update({"task": task_name, "algorithm": "openai_es", "normalise": True,
                   "post_eval_episodes": 4, "obs_sample_probability": 0.4,
                   "max_generations": 6, "run_id": "stats", **SMALL[task_name], **changes})
    return resolve(values, task), task


def _params(stem: str, **overrides):
    params = {**read_params(REPO / "params" / f"{stem}.yaml"), **overrides}
    task = es_tasks.make(params["task"], **yaml.safe_load(params.get("task_options", "{}")))
    return resolve({**{s.name: s.default for s in PARAMETERS}, **params}, task)


def test_the_paper_protocol_feeds_the_normaliser_with_post_evaluations_the_standard_does_not():
    paper = _params("ant")
    assert paper.post_eval_feeds_normaliser and paper.post_eval_episodes == 3
    assert post_eval_sampled(paper, 0) is not None
    standard = _params("ant", protocol="standard")
    assert not standard.post_eval_feeds_normaliser
    assert post_eval_sampled(standard, 0) is None
    switched = _params("ant", protocol="standard", post_eval_feeds_normaliser=True)
    assert post_eval_sampled(switched, 0) is not None  # one switch away
    assert post_eval_sampled(_params("double_pole"), 0) is None  # not normalised
    assert post_eval_sampled(_params("hopper"), 0) is None  # no post-evaluation (EME MuJoCo)
    ppo = _params("hopper_bullet", algorithm="ppo")
    assert not ppo.post_eval_feeds_normaliser  # PPO's statistics are VecNormalize's


def test_the_sampled_episodes_are_new_every_generation_though_the_episodes_are_not():
    config = _params("humanoid", obs_sample_probability=0.5)  # 10 post-evaluation episodes
    draws = [post_eval_sampled(config, g) for g in range(6)]
    assert all(d.shape == (10,) and d.dtype == bool for d in draws)
    assert len({d.tobytes() for d in draws}) > 1
    seeds = [post_eval_conditions(config, g, None).episode_seeds for g in range(6)]
    assert all(np.array_equal(s, seeds[0]) for s in seeds)
    rate = np.mean([post_eval_sampled(_params("humanoid"), g).mean() for g in range(2000)])
    assert 0.005 < rate < 0.015  # the authors' 1 %


@pytest.mark.parametrize("task_name", sorted(SMALL))
def test_a_chosen_episode_feeds_the_statistics_without_changing_its_result(task_name):
    """``episodes_sampled`` overrides the streams' draws (probability 0 here, so none would
    be sampled) and leaves returns and action noise as they were."""
    config, task = _config(task_name, action_noise=0.01)
    genome = policies.initial_genome(config.policy, task.obs_dim, task.act_dim,
                                     np.random.default_rng(3))[None]
    plain = EvalConditions(np.array([11, 12, 13]), np.array([5]), config.max_steps,
                           action_noise=0.01, obs_sample_probability=0.0)
    chosen = EvalConditions(np.array([11, 12, 13]), np.array([5]), config.max_steps,
                            action_noise=0.01, obs_sample_probability=0.0,
                            episodes_sampled=np.array([True, False, True]))
    a, b = task.evaluate(genome, config.policy, plain), task.evaluate(genome, config.policy,
                                                                      chosen)
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
    assert a.obs_count[0] == 0
    rows = EpisodeResults.of_batch(b)
    assert rows.obs_sum.shape == (2, task.obs_dim)
    assert rows.obs_count.tolist() == [b.episode_observations[3][0, 0],
                                       b.episode_observations[3][0, 2]]
    assert rows.obs_count.sum() == b.obs_count[0] > 0
    np.testing.assert_allclose(rows.obs_sum.sum(axis=0), b.obs_sum[0])


def test_a_bad_choice_of_episodes_is_named():
    config, task = _config()
    genome = np.zeros((1, policies.num_params(config.policy, task.obs_dim, task.act_dim)),
                      np.float32)
    for bad, message in ((np.array([True, False]), r"must be \[3\] or \[1, 3\]"),
                         (np.array([1, 0, 1]), "must be booleans")):
        conditions = EvalConditions(np.array([1, 2, 3]), np.array([5]), 10,
                                    episodes_sampled=bad)
        with pytest.raises(ValueError, match=message):
            task.evaluate(genome, config.policy, conditions)


def test_a_post_evaluation_split_over_evaluators_feeds_what_one_piece_feeds():
    config, task = _config("mujoco/Hopper", post_eval_episodes=5, obs_sample_probability=0.7)
    genome = policies.initial_genome(config.policy, task.obs_dim, task.act_dim,
                                     np.random.default_rng(1))[None]
    normaliser = RunningStats(task.obs_dim).normaliser()
    conditions = post_eval_conditions(config, 2, normaliser)
    assert conditions.episodes_sampled.sum() >= 2
    whole = EpisodeResults.of_batch(task.evaluate(genome, config.policy, conditions))
    schedule = PostEvalSchedule(conditions, evaluators=3, timeout_s=60.0)
    for chunk, _ in schedule.assign(["a", "b", "c"], 0.0):
        part = task.evaluate(genome, config.policy, schedule.chunk_conditions(chunk))
        schedule.finished(chunk, EpisodeResults.of_batch(part))
    split = schedule.result()
    for name in ("returns", "obs_sum", "obs_sumsq", "obs_count"):
        np.testing.assert_array_equal(getattr(split, name), getattr(whole, name))
    one, other = RunningStats(task.obs_dim), RunningStats(task.obs_dim)
    one.merge(whole.obs_sum, whole.obs_sumsq, whole.obs_count)
    other.merge(split.obs_sum, split.obs_sumsq, split.obs_count)
    np.testing.assert_array_equal(one.sum, other.sum)


def test_observation_rows_a_chunk_cannot_have_made_are_refused():
    config, task = _config("mujoco/Hopper", post_eval_episodes=2, obs_sample_probability=1.0)
    conditions = post_eval_conditions(config, 0, RunningStats(task.obs_dim).normaliser())
    d = task.obs_dim
    base = dict(returns=np.zeros(2), steps=np.array([10, 10]), behaviour=np.zeros((2, 1)))
    good = EpisodeResults(**base, obs_sum=np.ones((2, d)), obs_sumsq=np.ones((2, d)),
                          obs_count=np.array([10.0, 11.0]))
    bad = {
        "1 observation rows for 2": dict(obs_sum=np.ones((1, d)), obs_sumsq=np.ones((1, d)),
                                        obs_count=np.array([3.0])),
        "expected \\(2, 11\\)": dict(obs_sum=np.ones((2, 3)), obs_sumsq=np.ones((2, 3)),
                                     obs_count=np.array([3.0, 3.0])),
        "observation counts": dict(obs_sum=np.ones((2, d)), obs_sumsq=np.ones((2, d)),
                                   obs_count=np.array([3.0, 12.0])),
        "non-finite": dict(obs_sum=np.full((2, d), np.nan), obs_sumsq=np.ones((2, d)),
                           obs_count=np.array([3.0, 3.0])),
    }
    for message, rows in bad.items():
        schedule = PostEvalSchedule(conditions, evaluators=1, timeout_s=60.0)
        schedule.assign(["a"], 0.0)
        with pytest.raises(ValueError, match=message):
            schedule.finished(0, EpisodeResults(**base, **rows))
        assert schedule.waiting  # to be sent again
        schedule.finished(0, good)
        assert schedule.complete


def _sequential(config, task, generations):
    evolution = Evolution(config, task)
    normalisers = []
    for _ in range(generations):
        plan = evolution.plan()
        normalisers.append(plan.normaliser)
        results = evolution.new_results(plan)
        results.store_batch(plan.candidate_ids,
                            evaluate(task, work_of(config, plan), plan.candidate_ids))
        champion = evolution.conclude(plan, results)
        conditions = post_eval_conditions(config, plan.generation, plan.normaliser)
        evolution.keep_best(plan, results, champion, EpisodeResults.of_batch(
            task.evaluate(champion.genome[None], config.policy, conditions)))
    return evolution, normalisers


def test_the_next_generation_is_normalised_with_the_post_evaluations_observations():
    config, task = _config(evaluate_centre=False, centre_after_update=False)
    fed, normalisers = _sequential(config, task, 4)
    off = copy.deepcopy(config)
    off.post_eval_feeds_normaliser = False
    unfed, unfed_normalisers = _sequential(off, task, 4)
    sampled = sum(int(post_eval_sampled(config, g).sum()) for g in range(4))
    assert sampled > 0
    assert fed.stats.count > unfed.stats.count
    assert not np.array_equal(normalisers[-1].mean, unfed_normalisers[-1].mean)


def test_a_pipelined_run_waits_for_a_post_evaluation_that_feeds_and_stays_exact():
    """The node's order (g+1 planned before g's post-evaluation, three deep) gives the
    generation-at-a-time numbers: a generation whose post-evaluation samples holds the next
    one back until it is in; its checkpoint carries the statistics with it and resumes."""
    config, task = _config(evaluate_centre=False, centre_after_update=False)
    assert any(post_eval_sampled(config, g).any() for g in range(6))
    assert not all(post_eval_sampled(config, g).any() for g in range(6))
    local = evolve_locally(config, task, 6)
    evolution = Evolution(config, task)
    pipeline, finished, held = Pipeline(evolution, depth=3), [], 0

    def finish_oldest():
        oldest = pipeline.oldest
        plan = oldest.plan
        conditions = post_eval_conditions(config, plan.generation, plan.normaliser)
        post = EpisodeResults.of_batch(task.evaluate(oldest.champion.genome[None],
                                                     config.policy, conditions))
        finished.append(pipeline.finish(post, now=0.0, evaluators_alive=1, stamp=0.0))

    while (decision := pipeline.may_plan_next()) is not False:
        if decision is None:
            held += pipeline.oldest.feeds_statistics
            finish_oldest()
            continue
        plan = evolution.plan()
        results = evolution.new_results(plan)
        results.store_batch(plan.candidate_ids,
                            evaluate(task, work_of(config, plan), plan.candidate_ids))
        pipeline.conclude(plan, results, now=0.0)
    while pipeline.in_flight:
        finish_oldest()
    assert held > 0
    assert [f.row.post_eval_fitness for f in finished] == [g.post_eval_fitness for g in local]
    assert [f.row.fitness_mean for f in finished] == [g.row.fitness_mean for g in local]
    fed = next(i for i, f in enumerate(finished[:-1]) if post_eval_sampled(config, i).any())
    resumed = Evolution(config, task)
    resumed.load_state_dict(copy.deepcopy(finished[fed].state))
    reference, _ = _sequential(config, task, fed + 1)
    np.testing.assert_array_equal(resumed.stats.sum, reference.stats.sum)
    assert resumed.stats.count == reference.stats.count
