"""One run's scientific state and its generation cycle, without any middleware.

``plan()`` asks the algorithm for a generation and fixes its evaluation conditions;
``conclude()`` takes every candidate's results (however they were produced), merges the
observation statistics in candidate order, tells the algorithm and picks the champion to
post-evaluate; ``record_post_eval()`` keeps the best post-evaluated policy, the run's result
(and, as the authors' code, adds its sampled episodes' observations to the statistics).
Where the centre is evaluated after the update (``centre_after_update``, the authors'
salimans.py), the champion is settled in between: ``centre_evaluation()`` gives the new centre
and its episodes, ``settle_centre()`` weighs its result against the best candidate.
The optimizer node and the single-process benchmark drive exactly this class.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from es_optimizer import algorithms
from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.candidates import build_candidates
from es_optimizer.run import seeds
from es_optimizer.run.config import RunConfig
from es_optimizer.run.post_eval import EpisodeResults
from es_optimizer.run.records import BestPolicy, StatsRow
from es_tasks import policies
from es_tasks.base import GENOME_DTYPE, BatchResult, EvalConditions, Normaliser, Task
from es_tasks.normaliser import RunningStats

STATE_VERSION = 3  # 2: no per-generation history (it lives in the bag); 3: typed best policy


@dataclass
class GenerationPlan:
    """What the evaluators need for one generation (the Generation message, in values)."""

    generation: int
    batch: CandidateBatch
    candidate_ids: list[int]  # 0..λ−1, plus λ (the centre) when it is evaluated
    episode_seeds: np.ndarray  # [e] shared by every candidate, or [ids, e] one row per id
    normaliser: Normaliser | None
    steps_used: int


@dataclass
class GenerationResults:
    """Per-candidate results of one generation, filled in any order, read in id order."""

    num_ids: int
    episodes: int
    behaviour_names: tuple[str, ...]
    obs_dim: int
    fitness: np.ndarray = field(init=False)
    episode_returns: np.ndarray = field(init=False)
    episode_steps: np.ndarray = field(init=False)
    behaviour: np.ndarray = field(init=False)
    obs_sum: np.ndarray = field(init=False)
    obs_sumsq: np.ndarray = field(init=False)
    obs_count: np.ndarray = field(init=False)
    filled: np.ndarray = field(init=False)
    eval_seconds: float = 0.0

    def __post_init__(self) -> None:
        n, e, b, d = self.num_ids, self.episodes, len(self.behaviour_names), self.obs_dim
        self.fitness = np.full(n, np.nan)
        self.episode_returns = np.zeros((n, e))
        self.episode_steps = np.zeros((n, e), dtype=np.int64)
        self.behaviour = np.zeros((n, e, b))
        self.obs_sum, self.obs_sumsq = np.zeros((n, d)), np.zeros((n, d))
        self.obs_count = np.zeros(n)
        self.filled = np.zeros(n, dtype=bool)

    def store(self, ids: list[int], *, fitness, episode_returns, episode_steps, behaviour,
              obs_sum, obs_sumsq, obs_count) -> None:
        idx = np.asarray(ids, dtype=np.int64)
        self.fitness[idx] = fitness
        self.episode_returns[idx] = episode_returns
        self.episode_steps[idx] = episode_steps
        self.behaviour[idx] = behaviour
        self.obs_sum[idx], self.obs_sumsq[idx], self.obs_count[idx] = obs_sum, obs_sumsq, obs_count
        self.filled[idx] = True

    def store_batch(self, ids: list[int], batch: BatchResult) -> None:
        """Store a task's results for candidates ``ids`` (evaluated here, not over the wire)."""
        self.store(ids, fitness=batch.fitness, episode_returns=batch.episode_returns,
                   episode_steps=batch.episode_steps, behaviour=batch.behaviour,
                   obs_sum=batch.obs_sum, obs_sumsq=batch.obs_sumsq, obs_count=batch.obs_count)

    @property
    def complete(self) -> bool:
        return bool(self.filled.all())


@dataclass
class Champion:
    """The genome a generation sends to post-evaluation, and why."""

    genome: np.ndarray
    fitness: float
    source: str  # "centre" or "candidate <id>"
    candidate_id: int  # its id in the generation (λ for the centre)
    best_candidate_abs_mean: float  # mean |w| of the generation's best candidate (Table 2)
    centre_fitness: float = math.nan  # the evaluated centre's fitness (nan: not evaluated)
    #: the episodes it won on when it is a centre evaluated after the update (not in the batch)
    centre_episodes: EpisodeResults | None = None


class Evolution:
    """A run: algorithm + normaliser statistics + budget + best post-evaluated policy."""

    def __init__(self, config: RunConfig, task: Task) -> None:
        self.config, self.task = config, task
        self.num_params = policies.num_params(config.policy, task.obs_dim, task.act_dim)
        rng = np.random.default_rng(config.seed)
        x0 = policies.initial_genome(config.policy, task.obs_dim, task.act_dim, rng)
        options = dict(config.algorithm_options, popsize=config.popsize, seed=config.seed,
                       x0=np.asarray(x0, dtype=np.float64))
        if config.sigma is not None:
            options["sigma"] = config.sigma
        self.algorithm = algorithms.make(config.algorithm, self.num_params, **options)
        self.stats = RunningStats(task.obs_dim)
        self.steps_used = 0
        self.generation = 0
        self.best: BestPolicy | None = None

    # --- the generation cycle ------------------------------------------------------------------

    @property
    def done(self) -> bool:
        return self.config.run_over(self.steps_used, self.generation)

    @property
    def centre_after_update(self) -> bool:
        """The centre is evaluated after the update, apart from the generation's candidates."""
        return self.config.evaluate_centre and self.config.centre_after_update

    def plan(self) -> GenerationPlan:
        batch = self.algorithm.ask()
        in_batch = self.config.evaluate_centre and not self.centre_after_update
        ids = list(range(batch.num_candidates + (1 if in_batch else 0)))
        c = self.config
        if c.shared_episodes:
            episode_seeds = seeds.episode_seeds(c.seed, self.generation, c.episodes)
        else:
            episode_seeds = seeds.candidate_episode_seeds(c.seed, self.generation, ids, c.episodes)
        return GenerationPlan(
            generation=self.generation,
            batch=batch,
            candidate_ids=ids,
            episode_seeds=episode_seeds,
            normaliser=self.stats.normaliser() if self.config.normalise else None,
            steps_used=self.steps_used,
        )

    def new_results(self, plan: GenerationPlan) -> GenerationResults:
        return GenerationResults(len(plan.candidate_ids), self.config.episodes,
                                 tuple(self.task.behaviour_names), self.task.obs_dim)

    def conclude(self, plan: GenerationPlan, results: GenerationResults) -> Champion:
        """Tell the algorithm, merge statistics (candidate order), count steps, pick champion."""
        if not results.complete:
            missing = np.flatnonzero(~results.filled).tolist()
            raise ValueError(f"generation {plan.generation} lacks results for ids {missing[:10]}")
        lam = plan.batch.num_candidates
        self.stats.merge(results.obs_sum, results.obs_sumsq, results.obs_count)
        self.steps_used += self.budget_of(results.episode_steps)
        self.algorithm.tell(results.fitness[:lam])
        best_id = int(np.argmax(results.fitness[:lam]))
        best = build_candidates(plan.batch, [best_id])[0]
        abs_mean = float(np.abs(best.astype(np.float64)).mean())
        champion = Champion(best, float(results.fitness[best_id]), f"candidate {best_id}",
                            best_id, abs_mean)
        if len(plan.candidate_ids) > lam:
            centre_fitness = float(results.fitness[lam])
            champion = dataclasses.replace(champion, centre_fitness=centre_fitness)
            if centre_fitness > champion.fitness:
                champion = Champion(build_candidates(plan.batch, [lam])[0], centre_fitness,
                                    "centre", lam, abs_mean, centre_fitness)
        self.generation += 1
        return champion

    def centre_evaluation(self, plan: GenerationPlan) -> tuple[np.ndarray, EvalConditions]:
        """After ``conclude(plan)``: the centre the update made, and the conditions it is
        evaluated on — the episodes and noise stream id λ has in ``plan`` (so, on shared
        episodes, the candidates' own). Its episodes feed no observation statistics."""
        c, lam = self.config, plan.batch.num_candidates
        episode_seeds = (plan.episode_seeds if c.shared_episodes else
                         seeds.candidate_episode_seeds(c.seed, plan.generation, [lam],
                                                       c.episodes)[0])
        conditions = EvalConditions(
            episode_seeds=episode_seeds,
            noise_keys=seeds.noise_keys(c.seed, plan.generation, [lam]),
            max_steps=c.max_steps, action_noise=c.action_noise, normaliser=plan.normaliser)
        return np.asarray(self.algorithm.centre, dtype=GENOME_DTYPE), conditions

    def settle_centre(self, plan: GenerationPlan, champion: Champion, genome: np.ndarray,
                      centre: EpisodeResults) -> Champion:
        """Count the episodes of the centre ``genome`` (what :meth:`centre_evaluation` gave
        right after ``plan`` was concluded: the algorithm may have moved on since) and let it
        take the champion's place if it did better than the best candidate (the authors'
        ``centroidfit > fitness[best]``)."""
        self.steps_used += self.budget_of(centre.steps)
        fitness = centre.fitness
        if fitness > champion.fitness:
            return Champion(genome, fitness, "centre", plan.batch.num_candidates,
                            champion.best_candidate_abs_mean, fitness, centre)
        return dataclasses.replace(champion, centre_fitness=fitness)

    def budget_of(self, episode_steps: np.ndarray) -> int:
        """What episodes of these lengths cost: their steps, or their number where the task
        counts its budget in episodes (the authors' swarm code)."""
        steps = np.asarray(episode_steps)
        return int(steps.size) if self.config.budget_unit == "episodes" else int(steps.sum())

    def training_score(self, results: GenerationResults, champion: Champion) -> EpisodeResults:
        """The champion's own training episodes: its score where there is no post-evaluation
        (the authors' MuJoCo runs keep the best training sample, ``bestS``)."""
        if champion.centre_episodes is not None:
            return champion.centre_episodes
        i = champion.candidate_id
        return EpisodeResults(results.episode_returns[i].copy(), results.episode_steps[i].copy(),
                              results.behaviour[i].copy())

    def keep_best(self, plan: GenerationPlan, results: GenerationResults, champion: Champion,
                  post: EpisodeResults | None) -> bool:
        """Judge the champion by its post-evaluation, or (``post`` None: the run has none) by
        its training score; True when it became the run's best policy."""
        if post is None:
            return self.record_post_eval(plan, champion, self.training_score(results, champion),
                                         new_episodes=False)
        return self.record_post_eval(plan, champion, post)

    def record_post_eval(self, plan: GenerationPlan, champion: Champion, post: EpisodeResults,
                         *, new_episodes: bool = True) -> bool:
        """Count the post-evaluation's budget and add the observations of its sampled
        episodes to the statistics (unless its episodes were counted already, as a training
        score's are); keep the champion if it is the best so far."""
        if new_episodes:
            self.steps_used += self.budget_of(post.steps)
            self.stats.merge(post.obs_sum, post.obs_sumsq, post.obs_count)
        fitness = post.fitness
        if self.best is not None and fitness <= self.best.fitness:
            return False
        config, task = self.config, self.task
        self.best = BestPolicy(
            run_id=config.run_id, generation=plan.generation, task=config.task,
            task_options=config.task_options, policy_spec=config.policy, obs_dim=task.obs_dim,
            act_dim=task.act_dim, genome=champion.genome.copy(), normaliser=plan.normaliser,
            fitness=fitness, behaviour_names=tuple(task.behaviour_names),
            behaviour=np.asarray(post.mean_behaviour, dtype=np.float64),
            action_low=task.action_low, action_high=task.action_high)
        return True

    def stats_row(self, plan: GenerationPlan, results: GenerationResults, champion: Champion,
                  post: EpisodeResults | None, *, wall_s: float, evaluators_alive: int,
                  stamp: float, steps_used: int | None = None,
                  best_fitness_ever: float | None = None,
                  sigma_mean: float | None = None) -> StatsRow:
        """The statistics of the generation ``plan`` just concluded (after its post-evaluation).

        The last three default to the run's state now; a pipelined node (es_optimizer.run.
        pipeline), which has moved on to the next generation, passes them as they were."""
        lam = plan.batch.num_candidates
        steps_used = self.steps_used if steps_used is None else steps_used
        if best_fitness_ever is None:
            best_fitness_ever = float(self.algorithm.best_fitness)
        sigma_mean = float(self.algorithm.sigma_mean) if sigma_mean is None else sigma_mean
        post_steps = post.total_steps if post is not None else 0
        gen_steps = int(results.episode_steps.sum()) + post_steps
        return StatsRow(
            stamp=stamp, run_id=self.config.run_id, generation=plan.generation,
            algorithm=self.config.algorithm, task=self.config.task,
            steps_used=steps_used, step_budget=self.config.total_steps,
            fitness_best=float(results.fitness[:lam].max()),
            fitness_mean=float(results.fitness[:lam].mean()),
            fitness_best_ever=best_fitness_ever,
            centre_fitness=champion.centre_fitness,
            post_eval_fitness=post.fitness if post is not None else math.nan,
            post_eval_best=self.best.fitness if self.best else math.nan,
            centre_abs_weight_mean=float(np.abs(plan.batch.centre).mean()),
            best_abs_weight_mean=champion.best_candidate_abs_mean,
            sigma_mean=sigma_mean,
            evaluators_alive=int(evaluators_alive),
            generation_wall_s=wall_s,
            eval_seconds=results.eval_seconds + (post.seconds if post is not None else 0.0),
            env_steps_per_s=gen_steps / wall_s if wall_s > 0 else 0.0,
        )

    # --- checkpoints -----------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        return {
            "version": STATE_VERSION,
            "config": self.config.__dict__.copy(),
            "algorithm": self.algorithm.state_dict(),
            "stats": self.stats.state_dict(),
            "steps_used": self.steps_used,
            "generation": self.generation,
            "best": None if self.best is None else self.best.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"checkpoint version {state.get('version')!r}, "
                             f"expected {STATE_VERSION}")
        self.algorithm.load_state_dict(state["algorithm"])
        self.stats.load_state_dict(state["stats"])
        self.steps_used = int(state["steps_used"])
        self.generation = int(state["generation"])
        self.best = None if state["best"] is None else BestPolicy(**state["best"])
