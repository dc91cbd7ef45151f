"""Pipelined generations (es_optimizer.run.pipeline) give the generation-at-a-time results.

The node's order is replayed in-process: generation g+1 is planned, evaluated and concluded
before g's post-evaluation is computed, and each finished generation's statistics and
checkpoint are compared with :func:`evolve_locally`'s and with a run resumed from them.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math

import numpy as np
import pytest

import es_tasks
from es_optimizer.evaluation import evaluate
from es_optimizer.run.config import PARAMETERS, resolve
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.local import evolve_locally
from es_optimizer.run.pipeline import Pipeline
from es_optimizer.run.post_eval import EpisodeResults, post_eval_conditions
from es_optimizer.run.work import work_of

#: Row fields that measure time, not the run.
TIMING = {"stamp", "generation_wall_s", "eval_seconds", "env_steps_per_s", "evaluators_alive"}


def _config(algorithm: str = "openai_es", **changes):
    task = es_tasks.make("cartpole/LongDoublePole")
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update({"task": "cartpole/LongDoublePole", "algorithm": algorithm, "popsize": 6,
                   "episodes": 3, "max_steps": 60, "post_eval_episodes": 4, "run_id": "pipe",
                   "max_generations": 6, **changes})
    return resolve(values, task), task


def _post(config, task, concluded) -> EpisodeResults:
    plan = concluded.plan
    conditions = post_eval_conditions(config, plan.generation, plan.normaliser)
    return EpisodeResults.of_batch(task.evaluate(concluded.champion.genome[None],
                                                 config.policy, conditions))


def _centre(config, task, evolution, plan) -> tuple[np.ndarray, EpisodeResults]:
    """The centre evaluated after ``plan``'s update (the double pole's paper protocol)."""
    genome, conditions = evolution.centre_evaluation(plan)
    return genome, EpisodeResults.of_batch(task.evaluate(genome[None], config.policy,
                                                         conditions))


def _pipelined(config, task, evolution: Evolution | None = None, depth: int = 3,
               checkpoint_interval_s: float = 0.0):
    """The node's order: post-evaluations finish one generation late (two in flight). Each
    generation's centre, taken right after it is concluded as the node takes it, is evaluated
    and settled only when the generation is the oldest in flight, after later generations
    have moved the algorithm on. The clock advances 1 s a generation."""
    evolution = evolution or Evolution(config, task)
    pipeline = Pipeline(evolution, depth=depth,  # 3: the overlap, as deep as it goes
                        checkpoint_interval_s=checkpoint_interval_s)
    finished, clock, centres = [], 0.0, {}

    def finish_oldest() -> None:
        oldest = pipeline.oldest
        if oldest.generation in centres:
            genome, conditions = centres.pop(oldest.generation)
            pipeline.settle_centre(oldest, genome, EpisodeResults.of_batch(
                task.evaluate(genome[None], config.policy, conditions)))
        post = _post(config, task, oldest) if config.post_eval_episodes else None
        finished.append(pipeline.finish(post, now=clock, evaluators_alive=2, stamp=clock))

    while True:
        decision = pipeline.may_plan_next()
        if decision is None:
            finish_oldest()
            continue
        if not decision:
            break
        plan = evolution.plan()
        clock += 1.0
        pipeline.started(plan, clock)
        results = evolution.new_results(plan)
        results.store_batch(plan.candidate_ids,
                            evaluate(task, work_of(config, plan), plan.candidate_ids))
        pipeline.conclude(plan, results, now=clock)
        if evolution.centre_after_update:
            centres[plan.generation] = evolution.centre_evaluation(plan)
    while pipeline.in_flight:
        clock += 1.0
        finish_oldest()
    return finished, evolution


def _row(row) -> dict:
    return {k: v for k, v in dataclasses.asdict(row).items() if k not in TIMING}


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k]
        for k in a)


@pytest.mark.parametrize("algorithm", ["openai_es", "cma_es", "snes"])
def test_pipelined_generations_equal_the_generation_at_a_time_run(algorithm):
    config, task = _config(algorithm)
    local = evolve_locally(config, task, 6)
    finished, evolution = _pipelined(config, task)
    assert [f.row.generation for f in finished] == list(range(6))
    for mine, ref in zip(finished, local, strict=True):
        assert _same(_row(mine.row), _row(ref.row)), (mine.row, ref.row)
    assert evolution.best.fitness == max(r.post_eval_fitness for r in (g.row for g in local))


def test_a_pipelined_checkpoint_resumes_exactly():
    """Resuming from generation 2's checkpoint, written while generation 3 was in flight (its
    ask already done), continues as the uninterrupted run."""
    config, task = _config("cma_es")
    finished, _ = _pipelined(config, task)
    state = copy.deepcopy(finished[2].state)
    assert state["generation"] == 3
    resumed = Evolution(config, task)
    resumed.load_state_dict(state)
    rest, _ = _pipelined(config, task, resumed)
    assert [f.row.generation for f in rest] == [3, 4, 5]
    for mine, ref in zip(rest, finished[3:], strict=True):
        assert _same(_row(mine.row), _row(ref.row))


def test_a_step_budget_ends_the_pipeline_where_the_sequential_run_ends():
    """Near the end of the budget the next generation waits for the post-evaluations in
    flight: the run stops after the same generation, with the same budget used."""
    config, task = _config(max_generations=0, total_steps=2500)
    finished, evolution = _pipelined(config, task)
    sequential = Evolution(config, task)
    generations = 0
    while not sequential.done:
        generations += 1
        assert generations < 100
        plan = sequential.plan()
        results = sequential.new_results(plan)
        results.store_batch(plan.candidate_ids,
                            evaluate(task, work_of(config, plan), plan.candidate_ids))
        champion = sequential.conclude(plan, results)
        champion = sequential.settle_centre(plan, champion,
                                            *_centre(config, task, sequential, plan))
        conditions = post_eval_conditions(config, plan.generation, plan.normaliser)
        sequential.keep_best(plan, results, champion, EpisodeResults.of_batch(
            task.evaluate(champion.genome[None], config.policy, conditions)))
    assert len(finished) == generations and generations > 2
    assert evolution.steps_used == sequential.steps_used
    assert finished[-1].state["steps_used"] == sequential.steps_used
    assert np.array_equal(evolution.best.genome, sequential.best.genome)


def test_periods_add_up_and_runs_without_post_evaluation_finish_at_once():
    config, task = _config(post_eval_episodes=0)
    finished, _ = _pipelined(config, task)
    local = evolve_locally(config, task, 6)
    assert all(f.row.generation_wall_s == pytest.approx(1.0) for f in finished[:-1])
    for mine, ref in zip(finished, local, strict=True):
        assert _same(_row(mine.row), _row(ref.row))


@pytest.mark.parametrize("depth", [1, 3])
def test_checkpoints_on_an_interval_resume_exactly_and_the_last_generation_has_one(depth):
    """With a checkpoint at most every 2.5 s (generations take 1 s), only some generations
    carry a state — taken at conclude (depth 3: a later one is planned before g finishes) or
    read when g finishes (depth 1: nothing moved the algorithm on) — the last always does, and
    each resumes as the uninterrupted run; the rows are those of a checkpoint every time."""
    config, task = _config("cma_es", max_generations=8)
    every, _ = _pipelined(config, task, depth=depth)
    spaced, _ = _pipelined(config, task, depth=depth, checkpoint_interval_s=2.5)
    assert [_row(f.row) for f in spaced] == [_row(f.row) for f in every]
    with_state = [f.row.generation for f in spaced if f.state is not None]
    assert with_state[0] == 0 and with_state[-1] == 7, with_state
    assert 2 <= len(with_state) < 8
    assert all(b - a >= 2 for a, b in itertools.pairwise(with_state[:-1]))
    for g in with_state[:-1]:
        assert _same_state(spaced[g].state, every[g].state)
        resumed = Evolution(config, task)
        resumed.load_state_dict(copy.deepcopy(spaced[g].state))
        rest, _ = _pipelined(config, task, resumed, depth=depth, checkpoint_interval_s=2.5)
        assert [f.row.generation for f in rest] == list(range(g + 1, 8))
        for mine, ref in zip(rest, every[g + 1:], strict=True):
            assert _same(_row(mine.row), _row(ref.row))


def _same_state(a, b) -> bool:
    """Two checkpoint states hold the same values (arrays compared by content)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same_state(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same_state(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def test_a_generations_eval_seconds_count_its_centre_evaluation():
    """The centre evaluated after the update is evaluation time of its generation: left out,
    the node's time outside evaluation (bench_system) counted the double pole's 50 centre
    episodes as the node's own."""
    config, task = _config(protocol="paper")
    assert config.centre_after_update
    evolution = Evolution(config, task)
    pipeline = Pipeline(evolution, depth=1)
    plan = evolution.plan()
    pipeline.started(plan, 0.0)
    results = evolution.new_results(plan)
    results.store_batch(plan.candidate_ids,
                        evaluate(task, work_of(config, plan), plan.candidate_ids))
    results.eval_seconds = 0.25
    concluded = pipeline.conclude(plan, results, now=1.0)
    genome, centre = _centre(config, task, evolution, plan)
    pipeline.settle_centre(concluded, genome, dataclasses.replace(centre, seconds=0.5))
    post = dataclasses.replace(_post(config, task, concluded), seconds=0.125)
    row = pipeline.finish(post, now=2.0, evaluators_alive=0, stamp=2.0).row
    assert row.eval_seconds == 0.875


def test_the_local_loop_times_its_evaluations():
    """The one-core loop's rows carry their evaluation time as the node's do (bench_system
    subtracts the loop's own time outside evaluation from the node's)."""
    config, task = _config(protocol="paper")
    for generation in evolve_locally(config, task, 2):
        row = generation.row
        assert 0.0 < row.eval_seconds < row.generation_wall_s
