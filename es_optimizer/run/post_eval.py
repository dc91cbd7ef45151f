"""Post-evaluation: a genome on held-out episodes, spread over whichever evaluators are free.

:func:`post_eval_conditions` is the one place the conditions of a post-evaluation are made
(the node, the in-process run and the final test call it). An episode's result depends only on
its seed and the post-evaluation's noise key, so splitting the episodes among evaluators
(:class:`PostEvalSchedule`) changes nothing but the time; a chunk whose evaluator fails or
vanishes is sent again to another. Times are passed in.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from es_optimizer.run import seeds
from es_optimizer.run.config import RunConfig
from es_optimizer.run.records import BestPolicy, FinalTest
from es_tasks.base import BatchResult, EvalConditions, Normaliser, Task


def post_eval_sampled(config: RunConfig, generation: int) -> np.ndarray | None:
    """[post_eval_episodes] which of generation ``generation``'s post-evaluation episodes feed
    the observation statistics (None: the run's post-evaluations feed none). The authors'
    code samples them as it samples every rollout (``post_eval_feeds_normaliser``)."""
    if not (config.post_eval_feeds_normaliser and config.normalise
            and config.obs_sample_probability > 0.0 and config.post_eval_episodes > 0):
        return None
    draws = seeds.post_eval_sample_draws(config.seed, generation, config.post_eval_episodes)
    return draws < config.obs_sample_probability


def post_eval_conditions(config: RunConfig, generation: int,
                         normaliser: Normaliser | None) -> EvalConditions:
    """Conditions of generation ``generation``'s post-evaluation: held-out seeds (the same
    every generation under the authors' protocol), one noise key, the run's episode length
    and action noise, and the episodes that feed the statistics (:func:`post_eval_sampled`)."""
    g = seeds.FIXED if config.fixed_post_eval_seeds else generation
    return EvalConditions(
        episode_seeds=seeds.post_eval_seeds(config.seed, g, config.post_eval_episodes),
        noise_keys=np.array([seeds.post_eval_noise_key(config.seed, g)], np.int64),
        max_steps=config.max_steps, action_noise=config.action_noise, normaliser=normaliser,
        episodes_sampled=post_eval_sampled(config, generation))


def final_test_conditions(config: RunConfig, normaliser: Normaliser | None,
                          episodes: int | None = None) -> EvalConditions:
    """Conditions of the final test of the run's best policy: ``episodes`` (default the run's
    ``final_test_episodes``) on seeds no evaluation of the run used."""
    count = config.final_test_episodes if episodes is None else int(episodes)
    return EvalConditions(
        episode_seeds=seeds.final_test_seeds(config.seed, count),
        noise_keys=np.array([seeds.final_test_noise_key(config.seed)], np.int64),
        max_steps=config.max_steps, action_noise=config.action_noise, normaliser=normaliser)


def _no_rows() -> np.ndarray:
    return np.zeros((0, 0))


@dataclass(frozen=True)
class EpisodeResults:
    """One genome's results on some episodes (a post-evaluation, or a part of one).

    ``obs_sum``/``obs_sumsq``/``obs_count`` hold one row per episode that was chosen to feed
    the statistics (``EvalConditions.episodes_sampled``), in episode order: the statistics
    take them row by row, so a post-evaluation split over evaluators adds exactly what one
    evaluated in one piece adds."""

    returns: np.ndarray  # [e]
    steps: np.ndarray  # [e]
    behaviour: np.ndarray  # [e, b]
    seconds: float = 0.0  # evaluator-side time
    obs_sum: np.ndarray = field(default_factory=_no_rows)  # [s, obs_dim]
    obs_sumsq: np.ndarray = field(default_factory=_no_rows)  # [s, obs_dim]
    obs_count: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s]

    @classmethod
    def of_batch(cls, result: BatchResult, seconds: float = 0.0) -> EpisodeResults:
        """The first (only) candidate of a task's batch result, with the observation sums of
        the episodes it sampled."""
        per_episode = result.episode_observations
        if per_episode is None:
            rows = (_no_rows(), _no_rows(), np.zeros(0))
        else:
            sampled, obs_sum, obs_sumsq, count = (np.asarray(a)[0] for a in per_episode)
            rows = (obs_sum[sampled], obs_sumsq[sampled], count[sampled])
        return cls(result.episode_returns[0].astype(np.float64),
                   result.episode_steps[0].astype(np.int64),
                   result.behaviour[0].astype(np.float64), seconds, *rows)

    @classmethod
    def concatenate(cls, parts: list[EpisodeResults]) -> EpisodeResults:
        observed = [p for p in parts if p.obs_count.size]
        rows = ((np.concatenate([p.obs_sum for p in observed]),
                 np.concatenate([p.obs_sumsq for p in observed]),
                 np.concatenate([p.obs_count for p in observed]))
                if observed else (_no_rows(), _no_rows(), np.zeros(0)))
        return cls(np.concatenate([p.returns for p in parts]),
                   np.concatenate([p.steps for p in parts]),
                   np.concatenate([p.behaviour for p in parts]),
                   float(sum(p.seconds for p in parts)), *rows)

    def check_observations(self, sampled: np.ndarray | None, obs_dim: int) -> None:
        """Raise ValueError unless the observation rows are what episodes ``sampled`` (None:
        none) of these lengths can have produced: one finite row of ``obs_dim`` per sampled
        episode, squares non-negative, at most one observation per step and one more."""
        chosen = np.zeros(len(self.returns), dtype=bool) if sampled is None else sampled
        rows = int(np.count_nonzero(chosen))
        if self.obs_count.size != rows:
            raise ValueError(f"{self.obs_count.size} observation rows for {rows} sampled "
                             f"episodes")
        if rows == 0:
            return
        if self.obs_sum.shape != (rows, obs_dim) or self.obs_sumsq.shape != (rows, obs_dim):
            raise ValueError(f"observation sums of shape {self.obs_sum.shape} and "
                             f"{self.obs_sumsq.shape}, expected ({rows}, {obs_dim})")
        values = (self.obs_sum, self.obs_sumsq, self.obs_count)
        if not all(np.isfinite(v).all() for v in values):
            raise ValueError("non-finite observation sums")
        most = self.steps[chosen] + 1
        if (self.obs_sumsq < 0).any() or (self.obs_count < 0).any() or (
                self.obs_count > most).any():
            raise ValueError(f"observation counts {self.obs_count.tolist()} for sampled "
                             f"episodes of {self.steps[chosen].tolist()} steps")

    @property
    def fitness(self) -> float:
        """Mean return over the episodes: the post-evaluated reward."""
        return float(self.returns.mean())

    @property
    def mean_behaviour(self) -> np.ndarray:
        return self.behaviour.mean(axis=0)

    @property
    def total_steps(self) -> int:
        return int(self.steps.sum())


class PostEvalSchedule:
    """Which chunk of a post-evaluation's episodes runs where, and which are done."""

    def __init__(self, conditions: EvalConditions, evaluators: int, timeout_s: float) -> None:
        episode_seeds = np.asarray(conditions.episode_seeds)
        parts = max(1, min(evaluators, len(episode_seeds)))
        self.conditions = conditions
        self.chunks = np.array_split(episode_seeds, parts)
        self.timeout_s = timeout_s
        self.done: dict[int, EpisodeResults] = {}
        self.running: dict[int, tuple[str, float]] = {}  # chunk -> (evaluator, deadline)

    def chunk_conditions(self, chunk: int) -> EvalConditions:
        sampled = self.conditions.episodes_sampled
        if sampled is not None:
            sampled = np.asarray(sampled)[self._span(chunk)]
        return dataclasses.replace(self.conditions, episode_seeds=self.chunks[chunk],
                                   episodes_sampled=sampled)

    def _span(self, chunk: int) -> slice:
        start = sum(len(c) for c in self.chunks[:chunk])
        return slice(start, start + len(self.chunks[chunk]))

    @property
    def busy(self) -> set[str]:
        return {name for name, _ in self.running.values()}

    def assign(self, free: list[str], now: float) -> list[tuple[int, str]]:
        """Give waiting chunks, in order, to evaluators of ``free`` that hold none."""
        idle = [e for e in free if e not in self.busy]
        waiting = [i for i in range(len(self.chunks)) if i not in self.done
                   and i not in self.running]
        pairs = list(zip(waiting, idle, strict=False))
        for chunk, evaluator in pairs:
            self.running[chunk] = (evaluator, now + self.timeout_s)
        return pairs

    def finished(self, chunk: int, result: EpisodeResults) -> None:
        """File ``chunk``'s result; ValueError (and the chunk stays to be sent again) where it
        has the wrong number of episodes or observation rows the chunk cannot have made."""
        if self.running.pop(chunk, None) is None and chunk in self.done:
            return
        expected = len(self.chunks[chunk])
        if len(result.returns) != expected:
            raise ValueError(f"post-evaluation chunk {chunk} returned {len(result.returns)} "
                             f"episodes, expected {expected}")
        normaliser = self.conditions.normaliser
        result.check_observations(self.chunk_conditions(chunk).episodes_sampled,
                                  0 if normaliser is None else len(normaliser.mean))
        self.done[chunk] = result

    def retry(self, chunk: int) -> None:
        """Put a running chunk back in the queue (its answer was refused)."""
        self.running.pop(chunk, None)

    def lost(self, now: float, alive: list[str] | set[str]) -> list[tuple[int, str]]:
        """Chunks past their deadline or whose evaluator died; they wait for another."""
        gone = [(i, name) for i, (name, deadline) in self.running.items()
                if now > deadline or name not in alive]
        for chunk, _ in gone:
            del self.running[chunk]
        return gone

    @property
    def waiting(self) -> bool:
        """Whether some chunk is neither done nor running."""
        return len(self.done) + len(self.running) < len(self.chunks)

    @property
    def complete(self) -> bool:
        return len(self.done) == len(self.chunks)

    def result(self) -> EpisodeResults:
        """Every chunk's results, in episode order."""
        return EpisodeResults.concatenate([self.done[i] for i in range(len(self.chunks))])


class Unanswered:
    """Evaluators that let a post-evaluation request expire, set aside for ``hold_s``.

    An evaluator can keep its heartbeats going and never answer ~/evaluate (stuck in a call,
    a reply path DDS lost, or hostile); without this, every generation sent it a chunk and
    waited a whole lease timeout for the re-send (seen in the fault suite after five optimizer
    kills: 3 s a generation for a minute). Leases are unaffected: they expire on their own.
    """

    def __init__(self, hold_s: float) -> None:
        self.hold_s = hold_s
        self._until: dict[str, float] = {}

    def note(self, name: str, now: float) -> None:
        self._until[name] = now + self.hold_s

    def available(self, takers: list[str], alive: list[str], now: float) -> list[str]:
        """``takers`` without the evaluators set aside, unless every one alive is: then a
        chunk had better wait on one of them than on nobody."""
        self._until = {n: t for n, t in self._until.items() if t > now}
        if all(name in self._until for name in alive):
            return takers
        return [name for name in takers if name not in self._until]


def final_test_record(best: BestPolicy, protocol: str, conditions: EvalConditions,
                      result: EpisodeResults, stamp: float) -> FinalTest:
    """The record of ``best`` tested under ``conditions`` with ``result``."""
    summary = best.summary  # length and mean |w| of the genome, computed in one place
    return FinalTest(
        run_id=best.run_id, protocol=protocol, generation=best.generation,
        selection_fitness=best.fitness,
        episode_seeds=np.asarray(conditions.episode_seeds, dtype=np.int64),
        episode_returns=result.returns, episode_steps=result.steps,
        behaviour_names=best.behaviour_names, behaviour=result.mean_behaviour,
        abs_weight_mean=summary["abs_mean"], num_params=summary["length"], stamp=stamp)


def evaluate_genome(task: Task, policy: dict[str, Any], genome: np.ndarray,
                    conditions: EvalConditions) -> EpisodeResults:
    """``genome`` on the episodes of ``conditions``, evaluated in this process in one piece:
    what an evaluator's ~/evaluate answers for the same episodes, chunk by chunk."""
    started = time.perf_counter()
    result = task.evaluate(genome[None], policy, conditions)
    return EpisodeResults.of_batch(result, seconds=time.perf_counter() - started)


def final_test_here(config: RunConfig, task: Task, best: BestPolicy,
                    episodes: int | None = None) -> FinalTest:
    """The final test of ``best`` run in this process (the in-process run, ``es-test``, an
    optimizer that evaluates in its own process)."""
    conditions = final_test_conditions(config, best.normaliser, episodes)
    result = evaluate_genome(task, best.policy_spec, best.genome, conditions)
    return final_test_record(best, config.protocol, conditions, result, time.time())
