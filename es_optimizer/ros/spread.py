"""One genome's episodes split over the evaluators' ~/evaluate services: a post-evaluation
or the final test.

The split and its bookkeeping are :class:`~es_optimizer.run.post_eval.PostEvalSchedule`'s;
this module sends the chunks, files the answers and re-sends what was lost. Several spread
evaluations may be out at once (a pipelined run's post-evaluations); each is moved on by
:meth:`SpreadEvaluation.poll` from the node's loop, with the evaluators that may take a chunk
now (:func:`takers`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.node import Node

from es_interfaces.srv import Evaluate
from es_optimizer.dispatch.generation import GenerationInProgress, RunAborted
from es_optimizer.ros import convert
from es_optimizer.ros.gate import RequestGate
from es_optimizer.ros.qos import SERVICE
from es_optimizer.ros.signing import new_nonce
from es_optimizer.run.config import RunConfig
from es_optimizer.run.post_eval import EpisodeResults, PostEvalSchedule, Unanswered
from es_tasks.base import EvalConditions

#: Seconds an evaluator's ~/evaluate service found ready counts as ready without asking the
#: graph again: the loop asks on every turn while a chunk waits (~15 turns a double-pole
#: generation), and a chunk sent to an evaluator that went away is re-sent (``lost``).
READY_FOR_S = 0.5


class EvaluateClients:
    """One ~/evaluate client per evaluator, made on first use."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self._clients: dict[str, Any] = {}
        self._ready_until: dict[str, float] = {}

    def __call__(self, name: str) -> Any:
        if name not in self._clients:
            self._clients[name] = self.node.create_client(Evaluate, f"{name}/evaluate",
                                                          qos_profile=SERVICE)
        return self._clients[name]

    def ready(self, names: list[str]) -> list[str]:
        now = time.monotonic()
        return [name for name in names if self._ready(name, now)]

    def _ready(self, name: str, now: float) -> bool:
        if self._ready_until.get(name, -1.0) > now:
            return True
        if not self(name).service_is_ready():
            return False
        self._ready_until[name] = now + READY_FOR_S
        return True


def takers(clients: EvaluateClients, alive: list[str], unanswered: Unanswered,
           busy: set[str], current: GenerationInProgress | None) -> list[str]:
    """Evaluators to send a chunk now: ready, not in ``busy``, not set aside for letting one
    expire. While ``current`` has candidates left to lease, only those holding a lease: the
    chunk waits in their queue and runs when they submit, which fills the gap at the next
    generation boundary instead of delaying this generation's candidates."""
    ready = unanswered.available([e for e in clients.ready(alive) if e not in busy], alive,
                                 time.monotonic())
    if current is None or not current.leases.free:
        return ready
    holders = current.leases.holders()
    return [e for e in ready if e in holders]


class SpreadEvaluation:
    """``genome`` on the episodes of ``conditions``, split over ``evaluators`` chunks."""

    def __init__(self, conditions: EvalConditions, genome: np.ndarray, config: RunConfig,
                 evaluators: int, clients: EvaluateClients, gate: RequestGate,
                 unanswered: Unanswered, warn: Callable[[str], None]) -> None:
        self.genome, self.config, self.clients = genome, config, clients
        self.gate, self.unanswered, self.warn = gate, unanswered, warn
        self.schedule = PostEvalSchedule(conditions, evaluators, config.lease_timeout_s)
        self.futures: dict[int, tuple[Any, int]] = {}  # chunk -> (future, nonce)

    @property
    def complete(self) -> bool:
        return self.schedule.complete

    def result(self) -> EpisodeResults:
        return self.schedule.result()

    def poll(self, free: list[str], alive: list[str]) -> None:
        """Send waiting chunks to ``free``, file the answers that came, re-send the lost
        (``alive``: the evaluators alive; a chunk out to another is lost)."""
        schedule, config = self.schedule, self.config
        for chunk, name in schedule.assign(free, time.monotonic()) if free else ():
            request = convert.evaluate_request(config.task, config.task_options, config.policy,
                                               self.genome, schedule.chunk_conditions(chunk))
            request.nonce = new_nonce()
            self.futures[chunk] = (self.clients(name).call_async(self.gate.sign(request)),
                                   request.nonce)
        for chunk, (name, _) in list(schedule.running.items()):
            if self.futures[chunk][0].done():
                future, nonce = self.futures.pop(chunk)
                self._take(chunk, name, future.result(), nonce)
        now = time.monotonic()
        for chunk, name in schedule.lost(now, alive) if schedule.running else ():
            self.clients(name).remove_pending_request(self.futures.pop(chunk)[0])
            self.unanswered.note(name, now)
            self.warn(f"{name} did not answer an evaluation request; re-sending its episodes "
                      f"(it gets no other for {self.unanswered.hold_s:g} s while others are "
                      f"alive)")

    def _take(self, chunk: int, name: str, response: Any, nonce: int) -> None:
        """File one ~/evaluate answer; an unauthentic or malformed one is asked again."""
        if not self.gate.evaluation(response, nonce, name):
            self.schedule.retry(chunk)
            return
        if not response.ok:
            raise RunAborted(f"evaluation of a policy failed on {name}: {response.error}")
        try:
            self.schedule.finished(chunk, convert.episode_results(response))
        except ValueError as exc:
            self.gate.refuse("an evaluation", name, str(exc))
            self.schedule.retry(chunk)


Start = Callable[[EvalConditions, np.ndarray], SpreadEvaluation]


class StagedEvaluation:
    """A judgement in steps (a :class:`~es_optimizer.dispatch.driver.PostEvaluation` with
    ``settle``, e.g. the centre evaluated after the update): each step is spread like any
    evaluation (``start``), and when one completes its result settles the next. ``result()``
    is the last step's, or None where the settled judgement needs no post-evaluation."""

    def __init__(self, first: Any, start: Start) -> None:
        self.post, self.start = first, start
        self.step = start(first.conditions, first.genome)
        self.needs_none = False  # settled without a post-evaluation

    @property
    def schedule(self) -> PostEvalSchedule:
        return self.step.schedule

    @property
    def complete(self) -> bool:
        return self.needs_none or (self.post.settle is None and self.step.complete)

    def result(self) -> EpisodeResults | None:
        return None if self.needs_none else self.step.result()

    def poll(self, free: list[str], alive: list[str]) -> None:
        if self.complete:
            return
        self.step.poll(free, alive)
        if self.step.complete and self.post.settle is not None:
            following = self.post.settle(self.step.result())
            if following is None:
                self.needs_none = True
            else:
                self.post = following
                self.step = self.start(following.conditions, following.genome)


Judgement = SpreadEvaluation | StagedEvaluation


def judge(post: Any, start: Start) -> Judgement:
    """Spread the evaluation ``post`` asks for, in steps where it has them."""
    return StagedEvaluation(post, start) if post.settle else start(post.conditions, post.genome)
