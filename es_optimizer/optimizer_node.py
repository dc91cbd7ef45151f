"""The optimizer node: runs one evolution and hands its candidates out over ROS 2.

ROS wiring around the run core (:mod:`es_optimizer.run`): it publishes each generation on
/es/generation (latched), answers the run's own request_work and submit_results services with
the core's offers and verdicts, spreads the post-evaluation over the evaluators' ~/evaluate
services, publishes /es/stats and /es/best and writes an atomic checkpoint after every
generation so that ``resume: true`` continues exactly.

Run: ``ros2 run es_optimizer optimizer --ros-args --params-file params/ant.yaml``.
"""

from __future__ import annotations

import fcntl
import os
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node

from es_interfaces.msg import EvaluatorStatus, FinalTest, Generation, GenerationStats, Policy
from es_interfaces.srv import Evaluate, RequestWork, SubmitResults
from es_optimizer.ros import convert, dds, names, spinning
from es_optimizer.ros.lanes import Lanes
from es_optimizer.ros.params import ParameterError, declare_parameters
from es_optimizer.ros.qos import HEARTBEAT, LATCHED, RECENT, SERVICE, STREAM
from es_optimizer.ros.recorder_link import RecorderLink
from es_optimizer.ros.signing import SecretError, Signer, new_nonce
from es_optimizer.run.config import PARAMETERS, ConfigError, configure
from es_optimizer.run.evaluators import EvaluatorRegistry
from es_optimizer.run.generation import GenerationInProgress, RunAborted, admit, offer_work
from es_optimizer.run.leases import LeasePace
from es_optimizer.run.outbox import Outbox
from es_optimizer.run.pipeline import Concluded, Pipeline
from es_optimizer.run.post_eval import (
    EpisodeResults,
    PostEvalSchedule,
    Unanswered,
    final_test_conditions,
    final_test_record,
    post_eval_conditions,
)
from es_optimizer.run.progress import ProgressLog
from es_optimizer.run.rate_limit import RateLimit
from es_optimizer.run.records import BestPolicy
from es_optimizer.run.refusals import Refusals
from es_optimizer.run.replies import Answered
from es_optimizer.run.run_dir import RunDirectory
from es_optimizer.run.work import work_of
from es_optimizer.run.writes import WriteError, Writes
from es_tasks.base import EvalConditions

#: How stale the list of evaluators alive may be (heartbeats come about once a second).
ALIVE_EVERY_S = 0.05
#: Heartbeat timeouts an evaluator may be silent before its lane closes. An evaluator on a
#: closed lane waits out its call's timeout (30 s) before it goes back to the run-wide pair,
#: so a slow machine's late heartbeats must not close it; a dead one's lane costs only two
#: services in the wait set meanwhile.
LANE_KEPT_TIMEOUTS = 10
#: Lease timeouts an evaluator that let a post-evaluation chunk expire gets no other chunk.
UNANSWERED_HOLD = 10

_STATUS = {"work": RequestWork.Response.STATUS_WORK, "wait": RequestWork.Response.STATUS_WAIT,
           "done": RequestWork.Response.STATUS_DONE,
           "wrong_family": RequestWork.Response.STATUS_WRONG_FAMILY}


def hold_run_lock(runs_dir: Path, run_id: str) -> Any:
    """An exclusive lock on ``runs_dir/.<run_id>.lock`` for as long as the returned file stays
    open (None: another process holds it). The kernel drops it when the process dies."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    handle = open(runs_dir / f".{run_id}.lock", "a")  # noqa: SIM115 - held for the run's life
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


class OptimizerNode(Node):
    def __init__(self) -> None:
        super().__init__("optimizer", automatically_declare_parameters_from_overrides=True)
        self.config, self.task = configure(declare_parameters(self, PARAMETERS))
        self.refuse_a_second_optimizer()
        self.run_dir = RunDirectory(Path(self.config.runs_dir) / self.config.run_id,
                                    Writes(background=True))  # off the generation boundary
        self.evolution = self.open_run()
        self.evaluators = EvaluatorRegistry(self.config.heartbeat_timeout_s)
        self._alive: list[str] = []
        self._alive_at = -float("inf")
        self._answered = Answered()
        self.pace = LeasePace()
        self.progress = ProgressLog(self.config, self.get_logger().info)
        self.current: GenerationInProgress | None = None
        self.finished = False
        self.evaluate_clients: dict[str, Any] = {}
        self.unanswered = Unanswered(UNANSWERED_HOLD * self.config.lease_timeout_s)
        self.signer = Signer.from_environment()
        self.refusals = Refusals()
        self.request_rate = RateLimit()

        run_id = self.config.run_id
        self.pub_generation = self.create_publisher(Generation, names.GENERATION, RECENT)
        self.pub_stats = self.create_publisher(GenerationStats, names.STATS, STREAM)
        self.pub_best = self.create_publisher(Policy, names.BEST, RECENT)
        self.pub_final = self.create_publisher(FinalTest, names.FINAL_TEST, LATCHED)
        self.publishers_by_topic = {names.GENERATION: (self.pub_generation, Generation),
                                    names.STATS: (self.pub_stats, GenerationStats),
                                    names.BEST: (self.pub_best, Policy)}
        self.create_service(RequestWork, names.request_work_service(run_id),
                            self.on_request_work, qos_profile=SERVICE)
        self.create_service(SubmitResults, names.submit_results_service(run_id),
                            self.on_submit_results, qos_profile=SERVICE)
        self.lanes = Lanes(self, run_id, self.on_request_work, self.on_submit_results)
        self.create_subscription(EvaluatorStatus, names.EVALUATOR_STATUS, self.on_status,
                                 HEARTBEAT)
        self.recorder: RecorderLink | None = None
        if self.config.wait_for_recorder:
            self.recorder = RecorderLink(self, run_id, Outbox(self.run_dir.path / "outbox",
                                                                self.run_dir.writes),
                                         self.config.recorder_timeout_s, self.spin_for,
                                         self.publishers_by_topic)
        self.get_logger().info(self.progress.banner(self.evolution.num_params, self.run_dir.path))

    def open_run(self) -> Any:
        """The run this node drives: an :class:`~es_optimizer.run.evolution.Evolution`, fresh
        or resumed (the PPO node, ``es_optimizer.ppo_node``, opens a PPO run instead)."""
        return self.run_dir.open(self.config, self.task, self.get_logger().info)

    def refuse_a_second_optimizer(self, discovery_s: float = 0.3) -> None:
        """Stop before touching the run directory if another optimizer already serves this run:
        two would hand out the same run's work and overwrite one checkpoint. (Runs with other
        ids may share the domain and its evaluators.) One runs directory: a lock held for the
        process's life, exact. Other machines: the other's services on this domain and
        namespace, as far as discovery has found them by now."""
        run_id = self.config.run_id
        self._run_lock = hold_run_lock(Path(self.config.runs_dir), run_id)
        service = self.resolve_service_name(names.request_work_service(run_id))
        spinning.spin_until(self, discovery_s, lambda: self.count_services(service) > 0)
        if self._run_lock is None or self.count_services(service) > 0:
            where = (f"runs directory {self.config.runs_dir}" if self._run_lock is None else
                     f"ROS domain {os.environ.get('ROS_DOMAIN_ID', '0')}, namespace "
                     f"{self.get_namespace()}")
            raise ConfigError(f"another optimizer already runs {run_id} ({where}); stop it, "
                              f"or give this run another run_id")

    def alive(self) -> list[str]:
        """The evaluators alive, read at most every :data:`ALIVE_EVERY_S` (each read scans the
        registry; every request and every turn of the loop asks)."""
        now = time.monotonic()
        if now - self._alive_at > ALIVE_EVERY_S:
            self._alive, self._alive_at = self.evaluators.alive(now, self.config.family), now
            self.lanes.keep_only(self.evaluators.heard_since(
                now - LANE_KEPT_TIMEOUTS * self.config.heartbeat_timeout_s))
        return self._alive

    # --- services ------------------------------------------------------------------------

    def refuse(self, what: str, sender: str, reason: str) -> None:
        line = self.refusals.note(what, sender, reason)
        if line:
            self.get_logger().warning(line)

    def on_status(self, msg: EvaluatorStatus) -> None:
        unauthentic = self.signer.check(msg)
        if unauthentic:
            self.refuse("a heartbeat", msg.evaluator_id, unauthentic)
            return
        self.evaluators.heard(msg.evaluator_id, list(msg.families), time.monotonic())
        if msg.run_id == self.config.run_id and self.config.family in msg.families:
            self.open_lane(msg.evaluator_id)  # it worked for this run: a restart, a lane lost

    def on_request_work(self, req: RequestWork.Request, resp: RequestWork.Response,
                        lane: str | None = None):
        """A lease request, on the run-wide service or (``lane``: its owner) on a lane."""
        now = time.monotonic()
        unauthentic = self.signer.check(req) or _wrong_lane(req, lane)
        if unauthentic or not self.request_rate.allow(req.evaluator_id, now):
            reason = unauthentic or "too many requests (over 50 a second)"
            self.refuse("a work request", req.evaluator_id, reason)
            resp.status = RequestWork.Response.STATUS_WAIT
            resp.reason = f"request refused: {reason}"
            return self.signer.sign(resp, req.nonce)
        again = self._answered.get(req.evaluator_id, req.nonce)
        if again is not None:  # a re-sent request: its first answer was late, not lost
            return again
        if self.current is not None and not self.evaluators.known(req.evaluator_id):
            self.evaluators.heard(req.evaluator_id, list(req.families), now)  # before a beat
            self._alive_at = -float("inf")
        if (lane is None and self.config.family in req.families
                and self.evaluators.is_alive(req.evaluator_id, now)):
            self.open_lane(req.evaluator_id)
        offer, lost = offer_work(self.config.run_id, self.config.family, self.config.task,
                                 self.finished, self.current, req.evaluator_id,
                                 list(req.families), req.capacity, len(self.alive()), now,
                                 self.pace.seconds_per_id(req.evaluator_id))
        if lost:  # logged once per evaluator: a flood of requests must not flood the log
            line = self.refusals.note("a held lease", req.evaluator_id, "it asked for work "
                                      "while holding one (its reply was lost?); re-issued")
            if line:
                self.get_logger().info(line)
        resp.run_id, resp.status, resp.reason = self.config.run_id, _STATUS[offer.status], \
            offer.reason
        if offer.lease is not None:
            resp.generation, resp.lease_id = offer.generation, offer.lease.lease_id
            resp.candidate_ids = offer.lease.candidate_ids
            resp.lease_timeout_s = self.config.lease_timeout_s
        return self._answered.keep(req.evaluator_id, req.nonce, self.signer.sign(resp, req.nonce))

    def open_lane(self, evaluator_id: str) -> None:
        """Open ``evaluator_id``'s lane (es_optimizer.ros.lanes) on a request on the run-wide
        service from an evaluator known alive, or on a heartbeat that names this run as the
        evaluator's last (after a restart, evaluators call their lanes, not the run-wide
        pair): heartbeats of other runs' or of none open nothing, so ids made up in them cost
        no services. It closes once the evaluator has been silent for
        :data:`LANE_KEPT_TIMEOUTS` heartbeat timeouts."""
        if not self.lanes.open(evaluator_id) and self.lanes.refused == 1:
            self.get_logger().warning(f"{len(self.lanes)} evaluators have lanes of their own, "
                                      f"the most one optimizer opens; the others share the "
                                      f"run-wide services")

    def on_submit_results(self, req: SubmitResults.Request, resp: SubmitResults.Response,
                          lane: str | None = None):
        unauthentic = self.signer.check(req) or _wrong_lane(req, lane)
        if unauthentic:
            self.refuse("results", req.evaluator_id, unauthentic)
            resp.accepted, resp.reason = False, f"results refused: {unauthentic}"
            return resp
        verdict = admit(self.config.run_id, self.current, convert.submission(req))
        resp.accepted, resp.reason = verdict.accepted, verdict.reason
        if verdict.accepted:
            self.pace.observe(req.evaluator_id, len(req.candidate_ids), req.eval_seconds)
        else:
            self.get_logger().warning(f"rejected results from {req.evaluator_id} (generation "
                                      f"{req.generation}, lease {req.lease_id}): {verdict.reason}")
        return resp

    # --- the generation cycle ------------------------------------------------------------

    def spin_for(self, seconds: float) -> None:
        spinning.spin_once(self, timeout_sec=seconds)

    def start_generation(self) -> GenerationInProgress:
        """Plan the next generation and hand it out (publish its Generation message)."""
        plan = self.evolution.plan()
        work = work_of(self.config, plan)
        current = GenerationInProgress(plan, work, self.evolution.new_results(plan),
                                       self.config.lease_timeout_s, time.monotonic())
        self.current = current
        self.publish(names.GENERATION, convert.generation_msg(work, time.time()))
        return current

    def evaluating(self, current: GenerationInProgress) -> bool:
        """Whether ``current`` still waits: for results, or (the first generation) for the
        run's own recorder to confirm it."""
        return not current.complete or (self.recorder is not None and
                                        self.recorder.holds_first_generation(current.generation))

    def _client(self, name: str) -> Any:
        if name not in self.evaluate_clients:
            self.evaluate_clients[name] = self.create_client(Evaluate, f"{name}/evaluate",
                                                              qos_profile=SERVICE)
        return self.evaluate_clients[name]

    def spread(self, conditions: EvalConditions, genome: Any) -> SpreadEvaluation:
        """One genome on the episodes of ``conditions``, to be split over the evaluators (a
        post-evaluation, the final test); :meth:`SpreadEvaluation.poll` moves it on."""
        return SpreadEvaluation(self, conditions, genome)

    def evaluate_spread(self, conditions: EvalConditions, genome: Any) -> EpisodeResults:
        """:meth:`spread`, waited for, on whichever evaluators are ready."""
        evaluation = self.spread(conditions, genome)
        while not evaluation.complete:
            evaluation.move_on(evaluation.schedule.busy)
            self.progress.waiting(bool(self.alive()), time.monotonic())
            self.spin_for(0.05)
        return evaluation.result()

    def take_evaluation(self, schedule: PostEvalSchedule, chunk: int, name: str,
                        response: Evaluate.Response, nonce: int) -> None:
        """File one ~/evaluate answer; an unauthentic or malformed one is asked again."""
        unauthentic = self.signer.check(response, nonce)
        if unauthentic:
            self.refuse("an evaluation", name, unauthentic)
            schedule.retry(chunk)
            return
        if not response.ok:
            raise RunAborted(f"evaluation of a policy failed on {name}: {response.error}")
        try:
            schedule.finished(chunk, convert.episode_results(response))
        except ValueError as exc:
            self.refuse("an evaluation", name, str(exc))
            schedule.retry(chunk)

    def ready_evaluators(self) -> list[str]:
        return [e for e in self.alive() if self._client(e).service_is_ready()]

    def post_eval_takers(self, busy: set[str]) -> list[str]:
        """Evaluators to send a post-evaluation chunk now. While a generation has candidates
        left to lease, only those holding a lease: the chunk waits in their queue and runs
        when they submit, which fills the gap at the next generation boundary instead of
        delaying this generation's candidates."""
        ready = self.unanswered.available(
            [e for e in self.ready_evaluators() if e not in busy], self.alive(),
            time.monotonic())
        current = self.current
        if current is None or not current.leases.free:
            return ready
        holders = current.leases.holders()
        return [e for e in ready if e in holders]

    # --- the pipelined generation cycle (es_optimizer.run.pipeline) -----------------------

    def evolve(self) -> None:
        """Every generation of the run: while g+1 is evaluated, g's post-evaluation runs on
        the evaluators and g's statistics, best policy and checkpoint follow its return."""
        self.pipeline = Pipeline(self.evolution, depth=self.config.pipeline_depth)
        self.posts: deque[SpreadEvaluation | None] = deque()  # one per generation in flight
        while True:
            decision = self.pipeline.may_plan_next()
            if decision is None:
                self.keep_going()
                continue
            if not decision:
                break
            current = self.start_generation()
            self.pipeline.started(current.plan, current.started)
            while self.evaluating(current):
                self.keep_going(current)
            self.current = None
            concluded = self.pipeline.conclude(current.plan, current.results)
            self.posts.append(self.post_evaluation(concluded))
        while self.posts:
            self.keep_going()

    def post_evaluation(self, concluded: Concluded) -> SpreadEvaluation | None:
        if self.config.post_eval_episodes <= 0:
            return None
        plan = concluded.plan
        conditions = post_eval_conditions(self.config, plan.generation, plan.normaliser)
        return self.spread(conditions, concluded.champion.genome)

    def keep_going(self, current: GenerationInProgress | None = None) -> None:
        """One turn of the node: callbacks, lease expiry, post-evaluation chunks, and the
        generations whose post-evaluation is complete."""
        self.spin_for(0.05)
        now = time.monotonic()
        if current is not None:
            current.tick(now, self.evaluators.dead(now))
        self.progress.waiting(bool(self.alive()), now)
        busy: set[str] = set()
        for evaluation in self.posts:
            if evaluation is not None:
                busy |= evaluation.schedule.busy
        for evaluation in self.posts:
            if evaluation is not None:
                evaluation.move_on(busy)
                busy |= evaluation.schedule.busy
        while self.posts and (self.posts[0] is None or self.posts[0].complete):
            evaluation = self.posts.popleft()
            self.finish_generation(None if evaluation is None else evaluation.result())

    def finish_generation(self, post: EpisodeResults | None) -> None:
        """Publish the oldest generation in flight: best policy, statistics, checkpoint."""
        concluded = self.pipeline.oldest
        finished = self.pipeline.finish(post, now=time.monotonic(),
                                        evaluators_alive=len(self.alive()), stamp=time.time())
        plan, results, row = concluded.plan, concluded.results, finished.row
        if finished.improved:  # before the stats: the recorder closes a bag piece on the stats
            self.publish(names.BEST, convert.policy_msg(self.evolution.best, time.time()))
            self.run_dir.save_best(self.evolution.best, self.task)
        lam = plan.batch.num_candidates
        self.publish(names.STATS, convert.stats_msg(
            row, results.fitness[:lam], results.behaviour[:lam].mean(axis=1),
            tuple(self.task.behaviour_names),
            post.mean_behaviour if post is not None else np.zeros(len(self.task.behaviour_names))))
        if self.recorder is not None:
            self.recorder.generation_done(plan.generation)
        self.run_dir.checkpoint_state(finished.state)
        self.get_logger().debug(f"generation {plan.generation}: champion "
                                f"{concluded.champion.source}, {row.generation_wall_s:.3f} s")
        self.progress.generation(row, time.monotonic())

    def final_test(self, best: BestPolicy) -> None:
        """Re-test the best policy on fresh episodes; publish and keep it as the run's result."""
        conditions = final_test_conditions(self.config, best.normaliser)
        result = self.evaluate_spread(conditions, best.genome)
        test = final_test_record(best, self.config.protocol, conditions, result, time.time())
        self.pub_final.publish(self.signer.sign(convert.final_test_msg(test)))
        self.run_dir.save_final_test(test)
        self.progress.final_test(test)

    def publish(self, topic: str, msg: Any) -> None:
        """Sign and publish one of the run's messages (and note it for the recorder link)."""
        self.signer.sign(msg)
        self.publishers_by_topic[topic][0].publish(msg)
        if self.recorder is not None:
            self.recorder.published(topic, msg)

    def run(self) -> None:
        if self.recorder is not None:
            resent = self.recorder.resend(self.evolution.generation)
            if resent:
                self.get_logger().info(f"re-sent {resent} checkpointed generations that the "
                                       f"recorder had not confirmed on disk")
        self.evolve()
        self.run_dir.writes.flush()  # the last checkpoint and best policy, before the test
        self.finished = True  # evaluators get no more leases, but still answer ~/evaluate
        self.progress.finished(self.evolution, self.run_dir.path, time.monotonic())
        best = self.evolution.best
        if best is not None and self.config.final_test_episodes > 0:
            self.final_test(best)
        if self.recorder is not None and self.evolution.generation > 0:
            self.recorder.wait_on_disk(self.evolution.generation - 1)
        end = time.monotonic() + 1.0  # let evaluators learn that the run is over
        while time.monotonic() < end:
            self.spin_for(0.05)


class SpreadEvaluation:
    """One genome's episodes split over evaluators' ~/evaluate services, moved on by
    :meth:`poll` from the node's loop (several may be out at once)."""

    def __init__(self, node: OptimizerNode, conditions: EvalConditions, genome: Any) -> None:
        self.node, self.genome = node, genome
        self.schedule = PostEvalSchedule(conditions, len(node.alive()),
                                         node.config.lease_timeout_s)
        self.futures: dict[int, tuple[Any, int]] = {}  # chunk -> (future, nonce)

    @property
    def complete(self) -> bool:
        return self.schedule.complete

    def result(self) -> EpisodeResults:
        return self.schedule.result()

    def move_on(self, busy: set[str]) -> None:
        """:meth:`poll` with the node's takers, looked for only while a chunk waits (they are
        every evaluator's readiness, asked one by one), none of them in ``busy``."""
        self.poll(self.node.post_eval_takers(busy) if self.schedule.waiting else [])

    def poll(self, takers: list[str]) -> None:
        """Send waiting chunks to ``takers``, file the answers that came, re-send the lost."""
        node, schedule, config = self.node, self.schedule, self.node.config
        for chunk, name in schedule.assign(takers, time.monotonic()):
            request = convert.evaluate_request(config.task, config.task_options, config.policy,
                                               self.genome, schedule.chunk_conditions(chunk))
            request.nonce = new_nonce()
            self.futures[chunk] = (node._client(name).call_async(node.signer.sign(request)),
                                   request.nonce)
        for chunk, (name, _) in list(schedule.running.items()):
            if self.futures[chunk][0].done():
                future, nonce = self.futures.pop(chunk)
                node.take_evaluation(schedule, chunk, name, future.result(), nonce)
        now = time.monotonic()
        for chunk, name in schedule.lost(now, node.alive()):
            node._client(name).remove_pending_request(self.futures.pop(chunk)[0])
            node.unanswered.note(name, now)
            node.get_logger().warning(
                f"{name} did not answer an evaluation request; re-sending its episodes (it "
                f"gets no other for {node.unanswered.hold_s:g} s while others are alive)")


def _wrong_lane(req: Any, lane: str | None) -> str:
    """Why a request on ``lane`` (its owner's id; None: the run-wide service) is refused: it
    names another evaluator. Empty when it is fine."""
    if lane is None or req.evaluator_id == lane:
        return ""
    return f"sent on the lane of {lane}"


def node_class() -> type[OptimizerNode]:
    """The optimizer node of the requested ``algorithm``: PPO's (``es_optimizer.ppo_node``,
    same node name, topics and services) for ``ppo``, else this one."""
    from es_optimizer.ppo_node import PPONode, requested_algorithm

    return PPONode if requested_algorithm() == PPONode.ALGORITHM else OptimizerNode


def main(argv: list[str] | None = None) -> int:
    node = None
    try:
        try:
            dds.init(args=argv if argv is not None else sys.argv)
        except RCLError as exc:  # e.g. a --params-file rcl cannot parse
            raise ConfigError(f"cannot start: {str(exc).splitlines()[0]}") from exc
        node = node_class()()
        try:
            node.run()
            node.run_dir.writes.close()
        except WriteError as exc:  # the run directory's disk: full, gone, read-only
            raise RunAborted(f"cannot write the run directory {node.run_dir.path}: "
                             f"{exc}") from exc
        return 0
    except (ParameterError, ConfigError, SecretError, KeyError) as exc:
        print(f"optimizer: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    except RunAborted as exc:
        print(f"optimizer: run aborted: {exc}", file=sys.stderr)
        return 3
    except spinning.STOP_EXCEPTIONS as exc:
        if not spinning.stopped_by_signal(exc):
            raise
        if node is not None:
            print(f"optimizer: interrupted; resume with resume:=true run_id:="
                  f"{node.config.run_id}", file=sys.stderr)
        return 130
    finally:
        if node is not None:
            node.run_dir.writes.close(raise_failure=False)  # SIGINT too: nothing queued lost
        spinning.tear_down(node)


if __name__ == "__main__":
    sys.exit(main())
