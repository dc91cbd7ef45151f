"""A whole run in this process, without middleware: the reference the nodes must reproduce.

Exactly the optimizer node's cycle (plan → evaluate every candidate → conclude → the centre
after the update, where the run evaluates it so → post-evaluate → statistics) with the
evaluation done here, in one batch. The system benchmark times it against the nodes, and the
tests check that the nodes give the very same numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from es_optimizer.evaluation import evaluate
from es_optimizer.run.config import RunConfig
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.post_eval import evaluate_genome, post_eval_conditions
from es_optimizer.run.records import StatsRow
from es_optimizer.run.work import work_of
from es_tasks.base import Task


@dataclass(frozen=True)
class LocalGeneration:
    row: StatsRow  # what the optimizer node would publish on /es/stats
    fitness: np.ndarray  # [λ] candidate fitness, candidate order
    centre: np.ndarray  # [n] centre the generation was sampled around

    @property
    def generation(self) -> int:
        return self.row.generation

    @property
    def post_eval_fitness(self) -> float:
        return self.row.post_eval_fitness

    @property
    def wall_s(self) -> float:
        return self.row.generation_wall_s


def evolve_locally(config: RunConfig, task: Task,
                   generations: int | None = None) -> list[LocalGeneration]:
    """Run ``generations`` generations of ``config`` on ``task`` here and now (None: until the
    run is over, its budget or generation limit reached, as the node's run)."""
    evolution = Evolution(config, task)
    out = []
    while not (evolution.done if generations is None else len(out) >= generations):
        t0 = time.perf_counter()
        plan = evolution.plan()
        results = evolution.new_results(plan)
        evaluating = time.perf_counter()  # what the node's evaluate_generation times
        batch = evaluate(task, work_of(config, plan), plan.candidate_ids)
        results.store_batch(plan.candidate_ids, batch)
        results.eval_seconds += time.perf_counter() - evaluating
        champion = evolution.conclude(plan, results)
        if evolution.centre_after_update:
            genome, conditions = evolution.centre_evaluation(plan)
            centre = evaluate_genome(task, config.policy, genome, conditions)
            champion = evolution.settle_centre(plan, champion, genome, centre)
            results.eval_seconds += centre.seconds
        post = None
        if config.post_eval_episodes:
            conditions = post_eval_conditions(config, plan.generation, plan.normaliser)
            post = evaluate_genome(task, config.policy, champion.genome, conditions)
        evolution.keep_best(plan, results, champion, post)
        wall = time.perf_counter() - t0
        row = evolution.stats_row(plan, results, champion, post, wall_s=wall,
                                  evaluators_alive=0, stamp=time.time())
        lam = plan.batch.num_candidates
        out.append(LocalGeneration(row, results.fitness[:lam].copy(), plan.batch.centre.copy()))
    return out
