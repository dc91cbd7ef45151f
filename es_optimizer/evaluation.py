"""What the optimizer and its evaluators share: the work a lease describes, how its
candidates are rebuilt and evaluated, and the records a controller runs.

es_evaluators uses es_optimizer through this module, the policy runtime
(:mod:`es_optimizer.controller`) and the ROS layer (:mod:`es_optimizer.ros`: the messages and
their conversion, names, QoS, signing, spinning, and how a refused message is logged); tasks
come from :func:`es_tasks.task_for`.

- :class:`GenerationWork`: the ROS-free twin of the ``es_interfaces/msg/Generation`` message,
  everything an evaluator needs to rebuild and evaluate any candidate of a generation;
- :func:`evaluate`: what every evaluator runs on a lease, and what the single-process run
  (:mod:`es_optimizer.run.local`) runs on a whole generation: candidates are rebuilt with the
  algorithms' own ``build_candidates`` and their private streams keyed by (run seed,
  generation, id), so a candidate's result does not depend on who evaluates it or with which
  other candidates; :func:`prepare` builds the noise table they are rebuilt from;
- :class:`~es_optimizer.run.records.BestPolicy`: the record of the run's best policy, which
  the controller node runs.

The results travel back as a task's :class:`~es_tasks.base.BatchResult`
(:func:`es_optimizer.ros.convert.fill_results`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.candidates import build_candidates
from es_optimizer.algorithms.noise import get_table
from es_optimizer.run import seeds
from es_optimizer.run.records import BestPolicy
from es_tasks.base import BatchResult, EvalConditions, Normaliser, Task

__all__ = ["BestPolicy", "GenerationWork", "candidate_conditions", "canonical_yaml",
           "evaluate", "prepare"]


@dataclass(frozen=True)
class GenerationWork:
    run_id: str
    run_seed: int
    generation: int
    algorithm: str
    protocol: str
    task: str
    task_options: dict[str, Any]
    family: str
    policy: dict[str, Any]
    batch: CandidateBatch
    evaluate_centre: bool
    episode_seeds: np.ndarray  # [e] shared by every candidate, or [num_ids, e] one row per id
    max_steps: int
    action_noise: float
    normaliser: Normaliser | None
    obs_sample_probability: float
    budget_unit: str
    steps_used: int
    step_budget: int
    lease_timeout_s: float

    @property
    def num_ids(self) -> int:
        """Candidate ids run 0..num_ids−1; the last is the centre when it is evaluated."""
        return self.batch.num_candidates + (1 if self.evaluate_centre else 0)

    @property
    def per_candidate_episodes(self) -> bool:
        return self.episode_seeds.ndim == 2

    @property
    def episodes(self) -> int:
        return int(self.episode_seeds.shape[-1])


_YAML: dict[tuple[str, bool], str] = {}


def canonical_yaml(mapping: dict[str, Any], flow: bool = False) -> str:
    """``yaml.safe_dump(mapping, sort_keys=True)`` (one line when ``flow``), remembered: a
    run sends the same task options and policy spec with every lease and evaluation request,
    and pure-Python YAML is slow (docs/speed.md). Keyed by ``repr``, which tells apart every
    value YAML can tell apart."""
    key = (repr(mapping), flow)
    text = _YAML.get(key)
    if text is None:
        if flow:
            text = yaml.safe_dump(mapping, sort_keys=True, default_flow_style=True).strip()
        else:
            text = yaml.safe_dump(mapping, sort_keys=True)
        if len(_YAML) > 256:
            _YAML.clear()
        _YAML[key] = text
    return text


def candidate_conditions(work: GenerationWork, candidate_ids: Sequence[int]) -> EvalConditions:
    """The conditions of candidates ``candidate_ids`` of ``work``: the generation's episodes,
    each candidate's private stream keyed by (run seed, generation, id)."""
    ids = [int(c) for c in candidate_ids]
    return EvalConditions(
        episode_seeds=work.episode_seeds[ids] if work.per_candidate_episodes
        else work.episode_seeds,
        noise_keys=seeds.noise_keys(work.run_seed, work.generation, ids),
        max_steps=work.max_steps,
        action_noise=work.action_noise,
        normaliser=work.normaliser,
        obs_sample_probability=work.obs_sample_probability,
    )


def evaluate(task: Task, work: GenerationWork, candidate_ids: Sequence[int]) -> BatchResult:
    """Evaluate the candidates ``candidate_ids`` of ``work``."""
    ids = [int(c) for c in candidate_ids]
    bad = [c for c in ids if not 0 <= c < work.num_ids]
    if bad:
        raise ValueError(f"candidate ids {bad[:5]} outside 0..{work.num_ids - 1} of generation "
                         f"{work.generation}")
    return task.evaluate(build_candidates(work.batch, ids), work.policy,
                         candidate_conditions(work, ids))


def prepare(work: GenerationWork) -> None:
    """Build the noise table ``work``'s candidates are rebuilt from now, not inside the first
    lease (a no-op for explicit candidates)."""
    if work.batch.seeded:
        get_table(work.batch.noise_seed, work.batch.noise_table_size)
