"""What the optimizer node drives: one run, generation by generation, without middleware.

The node (:mod:`es_optimizer.optimizer_node`) knows a run only through :class:`RunDriver`:

1. :meth:`~RunDriver.next_work` hands out the next generation (the node publishes it; the
   evaluators lease its candidates from :attr:`~RunDriver.current`);
2. :meth:`~RunDriver.admit` files each evaluator's results, until
   :meth:`~RunDriver.evaluated`;
3. :meth:`~RunDriver.conclude` tells the algorithm, and :meth:`~RunDriver.post_evaluation`
   names the episodes its champion is judged on (the node spreads them over the evaluators);
   where the centre is evaluated after the update, that evaluation comes first and settles
   which genome is the champion (``PostEvaluation.settle``);
4. :meth:`~RunDriver.finish` takes that judgement and returns what to publish and save.

Two runs implement it: :class:`EvolutionDriver` here (an ES run, whose
:class:`~es_optimizer.run.pipeline.Pipeline` lets generation g's post-evaluation overlap
g+1's leases) and :class:`es_optimizer.ppo.driver.PPODriver`. The single-process loop of
:mod:`es_optimizer.run.local` is the same cycle with the evaluation done in place.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from es_optimizer.dispatch.generation import GenerationInProgress, Submission, Verdict, admit
from es_optimizer.evaluation import GenerationWork
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.pipeline import Concluded, Pipeline
from es_optimizer.run.post_eval import EpisodeResults, post_eval_conditions
from es_optimizer.run.records import BestPolicy, StatsRow
from es_optimizer.run.work import work_of
from es_tasks.base import EvalConditions


class RunState(Protocol):
    """The run's progress as the node reports it (banner, summary, recorder, final test)."""

    num_params: int
    generation: int  # generations concluded
    steps_used: int
    best: BestPolicy | None


@dataclass(frozen=True)
class PostEvaluation:
    """One genome to be evaluated on the episodes of ``conditions``.

    With ``settle`` it is a step before the post-evaluation (the centre evaluated after the
    update): its result goes to ``settle``, which returns the evaluation that follows (None:
    none, the generation is judged by its training score). Without, its result is the
    post-evaluation :meth:`RunDriver.finish` takes."""

    conditions: EvalConditions
    genome: np.ndarray
    settle: Callable[[EpisodeResults], PostEvaluation | None] | None = None


@dataclass(frozen=True)
class Outcome:
    """What a finished generation leaves: the node publishes and saves exactly this."""

    generation: int
    improved: bool  # ``best`` is now this generation's policy: publish and save it
    best: BestPolicy | None
    row: StatsRow
    fitness: np.ndarray  # the /es/stats fitness array
    behaviour: np.ndarray  # the /es/stats behaviour array, one row per fitness value
    state: dict[str, Any] | None  # the checkpoint; None: none is due (checkpoint_interval_s)
    note: str  # a debug line on the generation


class RunDriver(Protocol):
    """One run as the optimizer node drives it (see the module doc)."""

    @property
    def run(self) -> RunState: ...

    @property
    def current(self) -> GenerationInProgress | None:
        """The generation whose candidates are leased now, if any."""
        ...

    @property
    def over(self) -> bool:
        """Whether no generation will be handed out any more."""
        ...

    def next_work(self, now: float) -> GenerationWork | None:
        """The next generation, planned now; None: not yet (finish those in flight first)."""
        ...

    def admit(self, submission: Submission) -> Verdict: ...

    def evaluated(self) -> bool:
        """Whether the generation handed out last has every result it needs."""
        ...

    def conclude(self, now: float) -> None:
        """Conclude the generation handed out last (it has been evaluated) at ``now``."""
        ...

    def post_evaluation(self) -> PostEvaluation | None:
        """The post-evaluation the generation concluded last asks for (None: none)."""
        ...

    def finish(self, post: EpisodeResults | None, *, now: float, evaluators_alive: int,
               stamp: float) -> Outcome:
        """Judge the oldest concluded generation by ``post`` (what :meth:`post_evaluation`
        asked for, in the order they were asked)."""
        ...

    def close(self) -> None: ...


class EvolutionDriver:
    """An ES run (:class:`~es_optimizer.run.evolution.Evolution`) and its pipeline."""

    def __init__(self, evolution: Evolution) -> None:
        self.evolution = evolution
        self.config = evolution.config
        self.pipeline = Pipeline(evolution, depth=self.config.pipeline_depth,
                                 checkpoint_interval_s=self.config.checkpoint_interval_s)
        self.current: GenerationInProgress | None = None
        self._concluded: Concluded | None = None

    @property
    def run(self) -> Evolution:
        return self.evolution

    @property
    def over(self) -> bool:
        return self.pipeline.may_plan_next() is False

    def next_work(self, now: float) -> GenerationWork | None:
        if not self.pipeline.may_plan_next():
            return None
        plan = self.evolution.plan()
        work = work_of(self.config, plan)
        self.current = GenerationInProgress(plan, work, self.evolution.new_results(plan),
                                            self.config.lease_timeout_s, now)
        self.pipeline.started(plan, now)
        return work

    def admit(self, submission: Submission) -> Verdict:
        return admit(self.config.run_id, self.current, submission)

    def evaluated(self) -> bool:
        return self.current is not None and self.current.complete

    def conclude(self, now: float) -> None:
        current, self.current = self.current, None
        if current is None:
            raise RuntimeError("no generation is being evaluated")
        self._concluded = self.pipeline.conclude(current.plan, current.results, now=now)

    def post_evaluation(self) -> PostEvaluation | None:
        concluded = self._concluded
        if concluded is None:
            return None
        if self.evolution.centre_after_update:
            genome, conditions = self.evolution.centre_evaluation(concluded.plan)
            return PostEvaluation(conditions, genome,
                                  functools.partial(self._after_centre, concluded, genome))
        return self._judgement(concluded)

    def _after_centre(self, concluded: Concluded, genome: np.ndarray,
                      centre: EpisodeResults) -> PostEvaluation | None:
        self.pipeline.settle_centre(concluded, genome, centre)
        return self._judgement(concluded)

    def _judgement(self, concluded: Concluded) -> PostEvaluation | None:
        """The post-evaluation of ``concluded``'s champion (None: the run has none)."""
        if self.config.post_eval_episodes <= 0:
            return None
        plan = concluded.plan
        return PostEvaluation(post_eval_conditions(self.config, plan.generation, plan.normaliser),
                              concluded.champion.genome)

    def finish(self, post: EpisodeResults | None, *, now: float, evaluators_alive: int,
               stamp: float) -> Outcome:
        concluded = self.pipeline.oldest
        if concluded is None:
            raise RuntimeError("no generation is waiting for its post-evaluation")
        finished = self.pipeline.finish(post, now=now, evaluators_alive=evaluators_alive,
                                        stamp=stamp)
        lam, results = concluded.plan.batch.num_candidates, concluded.results
        return Outcome(generation=concluded.generation, improved=finished.improved,
                       best=self.evolution.best, row=finished.row,
                       fitness=results.fitness[:lam],
                       behaviour=results.behaviour[:lam].mean(axis=1), state=finished.state,
                       note=f"champion {concluded.champion.source}")

    def close(self) -> None:
        """Nothing to release: the evolution holds no processes or threads."""
