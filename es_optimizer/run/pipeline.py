"""Generations in flight: g's post-evaluation overlaps g+1's evaluation, with the same results.

Generation g+1's candidates depend only on the algorithm told g's fitness, never on g's
post-evaluation, which only judges g's champion against the run's best policy. So the optimizer
node concludes g (tells the algorithm), plans and publishes g+1 at once, and lets g's
post-evaluation run on the evaluators alongside g+1's leases, so that short generations do not
wait for a long post-evaluation and the statistics in between (docs/speed.md, "Pipelined
generations"). :class:`Pipeline` keeps everything bit-identical to the generation-at-a-time
cycle of :mod:`es_optimizer.run.local`:

- the checkpoint of g holds the state right after conclude(g) (taken before g+1 is planned,
  whose ``ask`` moves the algorithm on), with g's steps and best policy filled in when g's
  post-evaluation returns: resuming from it is resuming after g, exactly;
- a checkpoint is written at most once per ``checkpoint_interval_s`` (and after the run's last
  generation): a resumed run redoes the generations since, with the same results, and the
  recorder drops what it already holds. The copy of the state is taken at conclude only when a
  checkpoint is due and a later generation may be planned before g finishes (depth > 1);
  otherwise nothing has moved the algorithm on when g finishes, and its state is read then;
- post-evaluations finish in generation order, so the best policy evolves as in the
  generation-at-a-time cycle;
- a generation is planned only when the run surely goes on: its generation limit is known at
  once, its step budget only after the post-evaluations in flight, so near the end of the
  budget the node waits for them (at most ``depth`` are in flight);
- a generation is planned only after every post-evaluation whose episodes feed the
  observation statistics (``post_eval_feeds_normaliser``; which ones do is known when the
  generation is concluded, about 3 % of them on PyBullet), since the next generation's
  normaliser includes them;
- the statistics of g read the algorithm as it was after tell(g), the budget after g's own
  post-evaluation, and a wall time from g's start to g+1's (the periods add up to the run's
  time; a generation's own span overlaps the next one's).

Only the Generation message's ``steps_used`` differs: it is the budget spent when the
generation was published, without the previous generation's post-evaluation, still running.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from es_optimizer.run.evolution import Champion, Evolution, GenerationPlan, GenerationResults
from es_optimizer.run.post_eval import EpisodeResults, post_eval_sampled
from es_optimizer.run.records import StatsRow


@dataclass
class Concluded:
    """A generation told to the algorithm whose post-evaluation is still out."""

    plan: GenerationPlan
    results: GenerationResults
    champion: Champion
    state: dict[str, Any] | None  # Evolution.state_dict() right after conclude (a copy), if due
    training_steps: int  # budget its training episodes used
    best_fitness_ever: float  # the algorithm after tell(g)
    sigma_mean: float
    started: float  # when the generation was published (monotonic seconds)
    feeds_statistics: bool = False  # its post-evaluation samples observations

    @property
    def generation(self) -> int:
        return self.plan.generation


@dataclass(frozen=True)
class Finished:
    """What a generation leaves once its post-evaluation is in: publish and save these."""

    improved: bool  # the run's best policy is now this generation's champion
    row: StatsRow
    state: dict[str, Any] | None  # its checkpoint; None: none is due


class Pipeline:
    """The generations of one run between conclude and their post-evaluation's return."""

    def __init__(self, evolution: Evolution, depth: int = 3,
                 checkpoint_interval_s: float = 0.0) -> None:
        if depth < 1:
            raise ValueError(f"pipeline depth must be at least 1, got {depth}")
        self.evolution, self.depth = evolution, depth
        self.checkpoint_interval_s = checkpoint_interval_s
        self.in_flight: deque[Concluded] = deque()
        self._starts: dict[int, float] = {}
        self._checkpointed = -math.inf  # when the last checkpoint's state was taken

    def _take_checkpoint(self, now: float) -> bool:
        """Whether a checkpoint is due at ``now`` (and, if so, that one is taken now)."""
        if now - self._checkpointed < self.checkpoint_interval_s:
            return False
        self._checkpointed = now
        return True

    def started(self, plan: GenerationPlan, now: float) -> None:
        """Note that generation ``plan`` was published at ``now``."""
        self._starts[plan.generation] = now

    def may_plan_next(self) -> bool | None:
        """True: plan the next generation now; False: the run is over (finish what is in
        flight); None: not yet known, finish the oldest post-evaluation first."""
        ev, config = self.evolution, self.evolution.config
        if config.generation_limit_reached(ev.generation):
            return False
        if not self.in_flight:
            return not ev.done
        if len(self.in_flight) >= self.depth or any(c.feeds_statistics for c in self.in_flight):
            return None
        most = ev.budget_of(np.full(config.post_eval_episodes, config.max_steps))
        if ev.centre_after_update:  # a generation in flight may still evaluate its centre
            most += ev.budget_of(np.full(config.episodes, config.max_steps))
        if ev.steps_used + most * len(self.in_flight) < config.total_steps:
            return True
        return None

    def conclude(self, plan: GenerationPlan, results: GenerationResults, *,
                 now: float) -> Concluded:
        """Tell the algorithm (Evolution.conclude) and keep what g's checkpoint needs."""
        ev = self.evolution
        before = ev.steps_used
        champion = ev.conclude(plan, results)
        copied = self.depth > 1 and self._take_checkpoint(now)
        concluded = Concluded(
            plan=plan, results=results, champion=champion,
            state=copy.deepcopy(ev.state_dict()) if copied else None,
            training_steps=ev.steps_used - before,
            best_fitness_ever=float(ev.algorithm.best_fitness),
            sigma_mean=float(ev.algorithm.sigma_mean),
            started=self._starts.get(plan.generation, float("nan")),
            feeds_statistics=bool(np.any(post_eval_sampled(ev.config, plan.generation))))
        self.in_flight.append(concluded)
        return concluded

    def settle_centre(self, concluded: Concluded, genome: np.ndarray,
                      centre: EpisodeResults) -> None:
        """Weigh ``concluded``'s centre ``genome``, evaluated after its update, against its
        champion (Evolution.settle_centre); its episodes count as the generation's own."""
        before = self.evolution.steps_used
        concluded.champion = self.evolution.settle_centre(concluded.plan, concluded.champion,
                                                          genome, centre)
        concluded.training_steps += self.evolution.steps_used - before
        concluded.results.eval_seconds += centre.seconds  # its evaluation time too

    @property
    def oldest(self) -> Concluded | None:
        return self.in_flight[0] if self.in_flight else None

    def finish(self, post: EpisodeResults | None, *, now: float, evaluators_alive: int,
               stamp: float) -> Finished:
        """The oldest generation in flight, judged by ``post`` (None: by its training score,
        a run without post-evaluation): its best-policy verdict, statistics and checkpoint."""
        if not self.in_flight:
            raise RuntimeError("no generation is waiting for its post-evaluation")
        done = self.in_flight.popleft()
        ev = self.evolution
        improved = ev.keep_best(done.plan, done.results, done.champion, post)
        steps = ev.steps_used - sum(later.training_steps for later in self.in_flight)
        state = done.state
        nothing_since = not self.in_flight and done.generation + 1 not in self._starts
        if state is None and nothing_since and (self.may_plan_next() is False
                                                or self._take_checkpoint(now)):
            state = ev.state_dict()  # nothing concluded or planned since g: the state is g's
        if state is not None:
            state = {**state, "steps_used": steps,
                     "best": None if ev.best is None else ev.best.state_dict()}
            if done.feeds_statistics:  # nothing was concluded after it (may_plan_next waited)
                state["stats"] = ev.stats.state_dict()
        end = self._starts.get(done.generation + 1, now)  # g's period: to g+1's start
        self._starts.pop(done.generation, None)
        row = ev.stats_row(done.plan, done.results, done.champion, post,
                           wall_s=end - done.started, evaluators_alive=evaluators_alive,
                           stamp=stamp, steps_used=steps,
                           best_fitness_ever=done.best_fitness_ever,
                           sigma_mean=done.sigma_mean)
        return Finished(improved, row, state)
