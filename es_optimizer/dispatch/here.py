"""A run's evaluations done in the optimizer's own process (``evaluate_in_process``).

Where an episode costs microseconds (the long double pole: a generation is ~50 ms of one
core), the messages of a lease cost more than the episodes they carry, and an optimizer
process beside its evaluators takes CPU they need. The fastest layout for a study of such runs
is the authors' one — a run per core, each evaluating its own candidates — and this module is
its evaluation: the same :func:`es_optimizer.evaluation.evaluate` an evaluator runs on a
lease, on the whole generation at once, and the same episodes for post-evaluations and the
final test, so the results are those of the run served by evaluator nodes, bit for bit (every
candidate and episode has its own random stream; docs/speed.md). The optimizer node still
publishes every generation, statistic and policy for its recorder and writes its checkpoints:
only the lease traffic is gone.
"""

from __future__ import annotations

import time

import numpy as np

from es_optimizer.dispatch.driver import PostEvaluation
from es_optimizer.dispatch.generation import GenerationInProgress, RunAborted
from es_optimizer.evaluation import evaluate
from es_optimizer.run.post_eval import EpisodeResults, evaluate_genome
from es_tasks.base import Task


def evaluate_generation(current: GenerationInProgress, task: Task) -> None:
    """Fill ``current`` with every candidate's results, evaluated here.

    A non-finite fitness ends the run at once (a node-served run re-issues such a lease up to
    three times, but here the same episodes would give the same value)."""
    ids = current.plan.candidate_ids
    started = time.perf_counter()
    batch = evaluate(task, current.work, ids)
    finite = np.isfinite(batch.fitness) & np.isfinite(
        np.asarray(batch.episode_returns).reshape(len(ids), -1)).all(axis=1)
    if not finite.all():
        bad = [int(c) for c, ok in zip(ids, finite.tolist(), strict=True) if not ok]
        raise RunAborted(f"generation {current.generation}: non-finite fitness or episode "
                         f"returns for candidates {bad[:5]}")
    current.results.store_batch(list(ids), batch)
    current.results.eval_seconds += time.perf_counter() - started


def judge_here(post: PostEvaluation, task: Task, policy: dict) -> EpisodeResults | None:
    """Evaluate ``post`` here, step by step where it has steps (``settle``: e.g. the centre
    evaluated after the update decides which genome is post-evaluated); None where the settled
    judgement needs no post-evaluation."""
    step: PostEvaluation | None = post
    while True:
        result = evaluate_genome(task, policy, step.genome, step.conditions)
        if step.settle is None:
            return result
        step = step.settle(result)
        if step is None:
            return None
