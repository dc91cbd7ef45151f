"""A whole run in this process, without middleware: the reference the nodes must reproduce.

Exactly the optimizer node's cycle (plan → evaluate every candidate → conclude →
post-evaluate) with the evaluation done here, in one batch. The system benchmark times it
against the nodes, and the tests check that the nodes give the very same numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from es_optimizer.run import seeds
from es_optimizer.run.config import RunConfig
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.work import evaluate, work_of
from es_tasks.base import Task


@dataclass
class LocalGeneration:
    generation: int
    fitness: np.ndarray  # [λ] candidate fitness, candidate order
    centre: np.ndarray  # [n] centre the generation was sampled around
    post_eval_fitness: float
    wall_s: float


def evolve_locally(config: RunConfig, task: Task, generations: int) -> list[LocalGeneration]:
    """Run ``generations`` generations of ``config`` on ``task`` here and now."""
    evolution = Evolution(config, task)
    out = []
    for _ in range(generations):
        t0 = time.perf_counter()
        plan = evolution.plan()
        results = evolution.new_results(plan)
        batch = evaluate(task, work_of(config, plan), plan.candidate_ids)
        results.store(plan.candidate_ids, fitness=batch.fitness,
                      episode_returns=batch.episode_returns, episode_steps=batch.episode_steps,
                      behaviour=batch.behaviour, obs_sum=batch.obs_sum,
                      obs_sumsq=batch.obs_sumsq, obs_count=batch.obs_count)
        champion = evolution.conclude(plan, results)
        post = float("nan")
        if config.post_eval_episodes:
            result = task.evaluate(
                champion.genome[None], config.policy,
                episode_seeds=seeds.post_eval_seeds(config.seed, plan.generation,
                                                    config.post_eval_episodes),
                noise_keys=np.array([seeds.post_eval_noise_key(config.seed, plan.generation)]),
                max_steps=config.max_steps, action_noise=config.action_noise,
                normaliser=plan.normaliser)
            post = float(result.episode_returns[0].mean())
            evolution.record_post_eval(plan, champion, post, result.behaviour[0].mean(axis=0),
                                       int(result.steps[0]))
        lam = plan.batch.num_candidates
        out.append(LocalGeneration(plan.generation, results.fitness[:lam].copy(),
                                   plan.batch.centre.copy(), post, time.perf_counter() - t0))
    return out
