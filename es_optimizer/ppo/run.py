"""A PPO run's state and cycle, without middleware: the PPO twin of ``run.evolution``.

One PPO *update* (2048 env steps of rollout, then the training epochs) is the run's
"generation": after each, the mean policy is post-evaluated on the held-out episodes of
:func:`es_optimizer.run.post_eval.post_eval_conditions` — the very episodes, noise and
normalisation rules an ES run's champion gets — and the best post-evaluated policy is the
run's best policy, re-tested by the same final test. A run's budget counts the env steps PPO
trained on (SB3's ``num_timesteps``, the x-axis of PPO learning curves); the held-out
evaluations are measurements and are not charged to it.

:class:`PPORun` is what the optimizer node drives through
:class:`es_optimizer.ppo.driver.PPODriver`; it is the run's state the node reports
(:class:`es_optimizer.dispatch.driver.RunState`: ``num_params``, ``generation``, ``steps_used``,
``best``). :func:`train_here` runs a whole PPO run in this process, with the held-out
evaluation done here too.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.evaluation import GenerationWork
from es_optimizer.ppo.options import ALGORITHM, resolve_options
from es_optimizer.run.config import RunConfig
from es_optimizer.run.post_eval import EpisodeResults, post_eval_conditions
from es_optimizer.run.records import BestPolicy, StatsRow
from es_tasks import policies
from es_tasks.base import EvalConditions, Normaliser, Task

STATE_VERSION = 1


class PPORun:
    """PPO on ``config.task``; the trainer (torch, envs) is built on the first update."""

    def __init__(self, config: RunConfig, task: Task) -> None:
        if config.algorithm != ALGORITHM:
            raise ValueError(f"PPORun runs algorithm {ALGORITHM!r}, not {config.algorithm!r}")
        self.config, self.task = config, task
        self.options = resolve_options(config.algorithm_options)
        self.num_params = policies.num_params(config.policy, task.obs_dim, task.act_dim)
        self.generation = 0
        self.steps_used = 0
        self.best: BestPolicy | None = None
        self.best_training_return = -math.inf
        self._trainer: Any = None
        self.genome = np.zeros(self.num_params, dtype=np.float32)
        self.normaliser: Normaliser | None = None

    @property
    def trainer(self) -> Any:
        if self._trainer is None:
            from es_optimizer.ppo.trainer import PPOTrainer

            c = self.config
            self._trainer = PPOTrainer(c.task, c.task_options, self.options, seed=c.seed,
                                       max_steps=c.max_steps, normalise=c.normalise,
                                       total_steps=c.total_steps,
                                       behaviour_names=tuple(self.task.behaviour_names))
            self.genome, self.normaliser = self._trainer.genome(), self._trainer.normaliser()
        return self._trainer

    @property
    def done(self) -> bool:
        return self.config.run_over(self.steps_used, self.generation)

    def start(self) -> None:
        """Build the trainer (envs, network) before the first update's announcement."""
        self.trainer  # noqa: B018

    def work(self) -> GenerationWork:
        """The Generation message's values of the update about to run: no candidates, the
        current mean policy as the centre (what the bag keeps per generation)."""
        c, n = self.config, self.num_params
        batch = CandidateBatch(generation=self.generation, num_candidates=0, num_params=n,
                               centre=self.genome.astype(np.float64),
                               explicit=np.zeros((0, n), dtype=np.float32))
        return GenerationWork(
            run_id=c.run_id, run_seed=c.seed, generation=self.generation, algorithm=c.algorithm,
            protocol=c.protocol, task=c.task, task_options=c.task_options, family=c.family,
            policy=c.policy, batch=batch, evaluate_centre=False,
            episode_seeds=np.zeros(0, dtype=np.int64), max_steps=c.max_steps,
            action_noise=c.action_noise, normaliser=self.normaliser,
            obs_sample_probability=0.0, budget_unit=c.budget_unit, steps_used=self.steps_used,
            step_budget=c.total_steps, lease_timeout_s=c.lease_timeout_s)

    def update(self) -> Any:
        """One PPO update (:class:`es_optimizer.ppo.trainer.Update`)."""
        update = self.trainer.update()
        self.genome, self.normaliser = update.genome, update.normaliser
        self.steps_used = update.steps_used
        if update.episode_returns.size:
            self.best_training_return = max(self.best_training_return,
                                            float(update.episode_returns.max()))
        return update

    def evaluation_due(self, update: Any) -> bool:
        """Whether ``update`` is post-evaluated: every ``eval_interval`` updates, and the last."""
        last = self.config.run_over(self.steps_used, update.index + 1)
        return last or (update.index + 1) % self.options.eval_interval == 0

    def post_eval_conditions(self, update: Any) -> EvalConditions:
        return post_eval_conditions(self.config, update.index, update.normaliser)

    def record_post_eval(self, update: Any, post: EpisodeResults | None) -> bool:
        """Conclude ``update``; keep its policy if its post-evaluation is the best so far."""
        self.generation = update.index + 1
        if post is None or (self.best is not None and post.fitness <= self.best.fitness):
            return False
        c, task = self.config, self.task
        self.best = BestPolicy(
            run_id=c.run_id, generation=update.index, task=c.task, task_options=c.task_options,
            policy_spec=c.policy, obs_dim=task.obs_dim, act_dim=task.act_dim,
            genome=update.genome.copy(), normaliser=update.normaliser, fitness=post.fitness,
            behaviour_names=tuple(task.behaviour_names),
            behaviour=np.asarray(post.mean_behaviour, dtype=np.float64),
            action_low=task.action_low, action_high=task.action_high)
        return True

    def stats_row(self, update: Any, post: EpisodeResults | None, *, wall_s: float,
                  evaluators_alive: int, stamp: float) -> StatsRow:
        """/es/stats of an update: fitness = the returns of the training episodes that ended
        in it (the stochastic policy's), sigma = the Gaussian's mean std."""
        returns = update.episode_returns
        abs_mean = float(np.abs(update.genome.astype(np.float64)).mean())
        post_steps = post.total_steps if post is not None else 0
        gen_steps = self.options.n_steps + post_steps
        return StatsRow(
            stamp=stamp, run_id=self.config.run_id, generation=update.index,
            algorithm=self.config.algorithm, task=self.config.task,
            steps_used=self.steps_used, step_budget=self.config.total_steps,
            fitness_best=float(returns.max()) if returns.size else math.nan,
            fitness_mean=float(returns.mean()) if returns.size else math.nan,
            fitness_best_ever=self.best_training_return,
            centre_fitness=math.nan,
            post_eval_fitness=post.fitness if post is not None else math.nan,
            post_eval_best=self.best.fitness if self.best else math.nan,
            centre_abs_weight_mean=abs_mean, best_abs_weight_mean=abs_mean,
            sigma_mean=update.action_std_mean, evaluators_alive=int(evaluators_alive),
            generation_wall_s=wall_s,
            eval_seconds=update.seconds + (post.seconds if post is not None else 0.0),
            env_steps_per_s=gen_steps / wall_s if wall_s > 0 else 0.0)

    def state_dict(self) -> dict[str, Any]:
        """What the run directory's checkpoint keeps: progress and the best policy (a PPO run
        does not resume: the envs' mid-episode states are not saved)."""
        return {"version": STATE_VERSION, "algorithm": ALGORITHM, "resumable": False,
                "config": self.config.__dict__.copy(), "steps_used": self.steps_used,
                "generation": self.generation,
                "best": None if self.best is None else self.best.state_dict()}

    def close(self) -> None:
        if self._trainer is not None:
            self._trainer.close()
            self._trainer = None


Evaluate = Callable[[EvalConditions, np.ndarray], EpisodeResults]


def evaluate_here(config: RunConfig, task: Task) -> Evaluate:
    """Held-out evaluation in this process, by the task's batch evaluation."""
    def evaluate(conditions: EvalConditions, genome: np.ndarray) -> EpisodeResults:
        t0 = time.monotonic()
        result = task.evaluate(genome[None], config.policy, conditions)
        return EpisodeResults.of_batch(result, time.monotonic() - t0)
    return evaluate


def train_here(config: RunConfig, task: Task,
               evaluate: Evaluate | None = None) -> Iterator[tuple[StatsRow, Any]]:
    """A whole PPO run in this process: (statistics row, update) after every update."""
    run = PPORun(config, task)
    evaluate = evaluate or evaluate_here(config, task)
    try:
        while not run.done:
            t0 = time.monotonic()
            update = run.update()
            post = (evaluate(run.post_eval_conditions(update), update.genome)
                    if run.evaluation_due(update) else None)
            run.record_post_eval(update, post)
            yield run.stats_row(update, post, wall_s=time.monotonic() - t0,
                                evaluators_alive=0, stamp=time.time()), update
    finally:
        run.close()
