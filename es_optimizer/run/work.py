"""A generation's work as the optimizer describes it to the evaluators.

:func:`work_of` turns a planned generation into the
:class:`~es_optimizer.evaluation.GenerationWork` the Generation message carries. The work
description itself, and how evaluators rebuild and evaluate its candidates, are
:mod:`es_optimizer.evaluation`'s, the module evaluators and optimizer share.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from es_optimizer.evaluation import GenerationWork

if TYPE_CHECKING:
    from es_optimizer.run.config import RunConfig


def work_of(config: RunConfig, plan: Any) -> GenerationWork:
    """The work description of an :class:`~es_optimizer.run.evolution.GenerationPlan`."""
    return GenerationWork(
        run_id=config.run_id, run_seed=config.seed, generation=plan.generation,
        algorithm=config.algorithm, protocol=config.protocol, task=config.task,
        task_options=config.task_options,
        family=config.family, policy=config.policy, batch=plan.batch,
        # the centre is one of the ids only where it is evaluated beside the candidates
        evaluate_centre=len(plan.candidate_ids) > plan.batch.num_candidates,
        episode_seeds=plan.episode_seeds,
        max_steps=config.max_steps, action_noise=config.action_noise,
        normaliser=plan.normaliser, obs_sample_probability=config.obs_sample_probability,
        budget_unit=config.budget_unit, steps_used=plan.steps_used,
        step_budget=config.total_steps,
        lease_timeout_s=config.lease_timeout_s,
    )
