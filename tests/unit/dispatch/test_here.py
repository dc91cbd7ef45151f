"""A run evaluated in the optimizer's own process (es_optimizer.dispatch.here) is the
in-process run, and a candidate whose fitness is not finite ends it at once.

The node's loop with ``evaluate_in_process`` (optimizer_node.evolve_here) is replayed without
ROS: each generation handed out, evaluated whole, concluded, judged at once (the centre step
first, where the run has one) and finished."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_driver import _config, _row

import es_tasks
from es_optimizer.dispatch.driver import EvolutionDriver
from es_optimizer.dispatch.generation import RunAborted
from es_optimizer.dispatch.here import evaluate_generation, judge_here
from es_optimizer.run.config import PARAMETERS, resolve
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.local import evolve_locally


def _drive_here(driver: EvolutionDriver, config, task) -> list:
    outcomes, clock = [], 0.0
    while not driver.over:
        clock += 1.0
        work = driver.next_work(clock)
        assert work is not None  # nothing is ever in flight
        evaluate_generation(driver.current, task)
        assert driver.evaluated()
        driver.conclude(clock)
        post = driver.post_evaluation()
        result = None if post is None else judge_here(post, task, config.policy)
        outcomes.append(driver.finish(result, now=clock, evaluators_alive=0, stamp=clock))
    return outcomes


@pytest.mark.parametrize("changes", [{}, {"post_eval_episodes": 0}, {"pipeline_depth": 3}],
                         ids=["centre_step", "no_post_evaluation", "depth_3"])
def test_a_run_evaluated_here_is_the_in_process_run(changes):
    config, task = _config(**changes)
    assert config.centre_after_update  # the double pole's centre step settles the champion
    local = evolve_locally(config, task, config.max_generations)
    driver = EvolutionDriver(Evolution(config, task))
    outcomes = _drive_here(driver, config, task)
    assert [_row(o.row) for o in outcomes] == [_row(r.row) for r in local]
    for outcome, reference in zip(outcomes, local, strict=True):
        np.testing.assert_array_equal(outcome.fitness, reference.fitness)
    assert all(o.row.eval_seconds > 0 for o in outcomes)  # the evaluation's own time


def test_a_candidate_with_a_non_finite_fitness_ends_the_run_at_once():
    task = es_tasks.make("mujoco/HalfCheetah")
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update({"task": "mujoco/HalfCheetah", "popsize": 4, "episodes": 1, "max_steps": 5,
                   "run_id": "nan"})
    config = resolve(values, task)
    driver = EvolutionDriver(Evolution(config, task))
    driver.next_work(0.0)
    current = driver.current
    batch = dataclasses.replace(current.work.batch,
                                centre=np.full_like(current.work.batch.centre, np.nan))
    current.work = dataclasses.replace(current.work, batch=batch)
    with pytest.raises(RunAborted, match=r"generation 0: non-finite fitness or episode returns "
                                         r"for candidates \[0, 1, 2"):
        evaluate_generation(current, task)
    assert not current.complete  # nothing was stored
