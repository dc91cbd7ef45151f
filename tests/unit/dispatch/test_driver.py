"""The ES run driver (es_optimizer.dispatch.driver) gives the in-process run's numbers.

The optimizer node's loop is replayed without ROS: each generation is handed out, leased in
small pieces to two evaluators whose results go through ``admit`` as submissions, concluded,
and post-evaluated one generation late, as the node's spread evaluations return (after the
step that settles the champion, where the run has one).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
import pytest

import es_tasks
from es_optimizer.dispatch.driver import EvolutionDriver, RunDriver
from es_optimizer.dispatch.generation import Submission
from es_optimizer.dispatch.here import judge_here
from es_optimizer.evaluation import evaluate
from es_optimizer.run.config import PARAMETERS, resolve
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.local import evolve_locally

#: Row fields that measure time, not the run.
TIMING = {"stamp", "generation_wall_s", "eval_seconds", "env_steps_per_s", "evaluators_alive"}


def _config(**changes):
    task = es_tasks.make("cartpole/LongDoublePole")
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update({"task": "cartpole/LongDoublePole", "algorithm": "openai_es", "popsize": 6,
                   "episodes": 3, "max_steps": 60, "post_eval_episodes": 4, "run_id": "drive",
                   "max_generations": 5, **changes})
    return resolve(values, task), task


def _submit(driver: RunDriver, task, evaluator: str, now: float) -> None:
    """One lease of ``evaluator``, evaluated here and submitted."""
    current = driver.current
    offer, _ = current.offer(evaluator, 2, 2, now)
    if offer.lease is None:
        return
    ids = offer.lease.candidate_ids
    result = evaluate(task, current.work, ids)
    verdict = driver.admit(Submission(
        run_id=current.work.run_id, generation=current.generation, evaluator_id=evaluator,
        lease_id=offer.lease.lease_id, candidate_ids=list(ids),
        episodes=current.work.episodes, fitness=result.fitness,
        episode_returns=result.episode_returns.ravel(),
        episode_steps=result.episode_steps.ravel(), behaviour=result.behaviour.ravel(),
        obs_sum=result.obs_sum.ravel(), obs_sumsq=result.obs_sumsq.ravel(),
        obs_count=result.obs_count))
    assert verdict.accepted, verdict.reason


def _drive(driver: RunDriver, config, task) -> list:
    """The node's loop (optimizer_node.evolve), post-evaluations returning one turn late."""
    posts: deque = deque()
    outcomes, clock = [], 0.0

    def turn() -> None:
        nonlocal clock
        clock += 1.0
        if posts:  # a step that settles the next (the centre) comes first
            post = posts.popleft()
            result = None if post is None else judge_here(post, task, config.policy)
            outcomes.append(driver.finish(result, now=clock, evaluators_alive=2, stamp=clock))

    while not driver.over:
        work = driver.next_work(clock)
        if work is None:
            turn()
            continue
        while not driver.evaluated():
            for evaluator in ("a", "b"):
                _submit(driver, task, evaluator, clock)
        driver.conclude(clock)
        posts.append(driver.post_evaluation())
    while posts:
        turn()
    return outcomes


def _row(row) -> dict:
    """The row's values that do not measure time, NaN made comparable."""
    return {k: "nan" if isinstance(v, float) and math.isnan(v) else v
            for k, v in dataclasses.asdict(row).items() if k not in TIMING}


@pytest.mark.parametrize("depth", [1, 3])
def test_the_driver_reproduces_the_in_process_run(depth):
    config, task = _config(pipeline_depth=depth)
    local = evolve_locally(config, task, config.max_generations)
    driver = EvolutionDriver(Evolution(config, task))
    outcomes = _drive(driver, config, task)
    assert [o.generation for o in outcomes] == list(range(config.max_generations))
    for outcome, reference in zip(outcomes, local, strict=True):
        assert _row(outcome.row) == _row(reference.row)
        np.testing.assert_array_equal(outcome.fitness, reference.fitness)
    assert driver.run.generation == config.max_generations
    assert driver.current is None and driver.over


def test_without_post_evaluation_the_champion_is_judged_by_its_training_episodes():
    config, task = _config(post_eval_episodes=0, max_generations=3)
    local = evolve_locally(config, task, config.max_generations)
    driver = EvolutionDriver(Evolution(config, task))
    outcomes = _drive(driver, config, task)
    assert [_row(o.row) for o in outcomes] == [_row(r.row) for r in local]
    assert driver.run.best is not None
