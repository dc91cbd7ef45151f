"""A PPO run as the optimizer node drives it (:class:`es_optimizer.dispatch.driver.RunDriver`).

A generation is one PPO update (:class:`~es_optimizer.ppo.run.PPORun`):

1. :meth:`PPODriver.next_work` announces it: a Generation without candidates (evaluators get
   ``wait`` from the run's request_work until the run is over; the centre is the mean policy
   being trained, so the bag keeps its genome per update);
2. the update (SB3 rollout on the run's own vectorised envs, then training) runs in a worker
   thread, so the node keeps serving heartbeats and services meanwhile;
3. the mean policy is post-evaluated by the evaluators on the ES runs' held-out episodes,
   every ``eval_interval`` updates and the last; :meth:`PPODriver.finish` keeps it as the
   run's best policy when it is the best so far.

PPO has no post-evaluation to overlap: the next update is announced once the last is finished.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from es_optimizer.dispatch.driver import Outcome, PostEvaluation
from es_optimizer.dispatch.generation import Submission, Verdict, admit
from es_optimizer.evaluation import GenerationWork
from es_optimizer.ppo.run import PPORun
from es_optimizer.run.post_eval import EpisodeResults


class PPODriver:
    """One PPO run, one update per generation (see the module doc)."""

    current = None  # no candidates are ever leased

    def __init__(self, run: PPORun) -> None:
        self._run = run
        run.start()  # envs and network now, not inside the first update's wait
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ppo")
        self._started = 0.0  # when the update in flight was announced (monotonic seconds)
        self._update: Future[Any] | None = None  # announced, not yet concluded
        self._concluded: Any = None  # the update whose post-evaluation is out

    @property
    def run(self) -> PPORun:
        return self._run

    @property
    def over(self) -> bool:
        return self._run.done

    def next_work(self, now: float) -> GenerationWork | None:
        if self._concluded is not None or self._run.done:
            return None
        self._started = now
        return self._run.work()

    def admit(self, submission: Submission) -> Verdict:
        return admit(self._run.config.run_id, None, submission)

    def evaluated(self) -> bool:
        if self._update is None:
            self._update = self._worker.submit(self._run.update)
        return self._update.done()

    def conclude(self, now: float) -> None:
        if self._update is None:
            raise RuntimeError("no update is running")
        self._concluded, self._update = self._update.result(), None

    def post_evaluation(self) -> PostEvaluation | None:
        update = self._concluded
        if update is None or not self._run.evaluation_due(update):
            return None
        return PostEvaluation(self._run.post_eval_conditions(update), update.genome)

    def finish(self, post: EpisodeResults | None, *, now: float, evaluators_alive: int,
               stamp: float) -> Outcome:
        update, self._concluded, run = self._concluded, None, self._run
        if update is None:
            raise RuntimeError("no update is waiting for its post-evaluation")
        improved = run.record_post_eval(update, post)
        row = run.stats_row(update, post, wall_s=now - self._started,
                            evaluators_alive=evaluators_alive, stamp=stamp)
        return Outcome(generation=update.index, improved=improved, best=run.best, row=row,
                       fitness=update.episode_returns,
                       behaviour=update.episode_behaviour,
                       state=run.state_dict(), note=f"update of {update.steps_used} steps")

    def close(self) -> None:
        """Stop the env processes and the worker."""
        self._run.close()
        self._worker.shutdown(wait=False, cancel_futures=True)
