"""The optimizer node: one run's generations handed out to evaluators over ROS 2.

The run itself is a :class:`~es_optimizer.dispatch.driver.RunDriver` (an ES evolution, or PPO),
chosen from the parsed configuration by :func:`open_driver`; this node is its wiring. It
publishes each generation on /es/generation (latched), answers the run's own request_work and
submit_results services (:mod:`es_optimizer.ros.lease_service`, behind the checks of
:mod:`es_optimizer.ros.gate`), spreads each post-evaluation over the evaluators' ~/evaluate
services (:mod:`es_optimizer.ros.spread`), publishes /es/stats and /es/best and writes an atomic
checkpoint at most every ``checkpoint_interval_s`` (and after the last generation) so that
``resume: true`` continues exactly. The same cycle
without ROS, in 25 lines, is :func:`es_optimizer.run.local.evolve_locally`.

Run: ``ros2 run es_optimizer optimizer --ros-args --params-file params/ant.yaml``.
"""

from __future__ import annotations

import functools
import sys
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rclpy._rclpy_pybind11 import RCLError

from es_interfaces.msg import EvaluatorStatus
from es_interfaces.srv import RequestWork, SubmitResults
from es_optimizer.dispatch.driver import EvolutionDriver, PostEvaluation, RunDriver
from es_optimizer.dispatch.generation import RunAborted
from es_optimizer.dispatch.here import evaluate_generation, judge_here
from es_optimizer.ppo.options import ALGORITHM as PPO
from es_optimizer.ros import dds, names, spinning
from es_optimizer.ros.gate import RequestGate
from es_optimizer.ros.lanes import Lanes
from es_optimizer.ros.lease_service import LeaseService
from es_optimizer.ros.params import ParameterError, declare_parameters
from es_optimizer.ros.publications import Publications
from es_optimizer.ros.qos import HEARTBEAT, SERVICE
from es_optimizer.ros.roster import Roster
from es_optimizer.ros.signing import SecretError, Signer
from es_optimizer.ros.single_optimizer import refuse_a_second_optimizer
from es_optimizer.ros.spread import (
    EvaluateClients,
    Judgement,
    SpreadEvaluation,
    judge,
    takers,
)
from es_optimizer.ros.startup import BoundedNode
from es_optimizer.run.config import PARAMETERS, ConfigError, RunConfig, configure
from es_optimizer.run.post_eval import (
    EpisodeResults,
    Unanswered,
    final_test_conditions,
    final_test_here,
    final_test_record,
)
from es_optimizer.run.progress import ProgressLog
from es_optimizer.storage.run_dir import RunDirectory
from es_optimizer.storage.writes import WriteError, Writes
from es_tasks.base import Task

#: Lease timeouts an evaluator that let a post-evaluation chunk expire gets no other chunk.
UNANSWERED_HOLD = 10
#: A run evaluated here turns the executor (its services, a recorder's acknowledgements) at
#: most this often between generations.
SPIN_EVERY_S = 0.05


def open_driver(config: RunConfig, task: Task, run_dir: RunDirectory,
                log: Callable[[str], None]) -> RunDriver:
    """The run ``config`` asks for: PPO (a fresh run directory), or an ES evolution, fresh or
    resumed from the run directory's checkpoint."""
    if config.algorithm == PPO:
        from es_optimizer.ppo.driver import PPODriver
        from es_optimizer.ppo.run import PPORun

        run_dir.open_fresh(config, "PPO")
        return PPODriver(PPORun(config, task))
    return EvolutionDriver(run_dir.open(config, task, log))


class OptimizerNode(BoundedNode):
    """Publishers, services and the generation loop around one run driver."""

    def __init__(self, cli_args: list[str] | None = None) -> None:
        """``cli_args``: this node's own ROS arguments (``--params-file``, ``-p``), in place of
        the process's (a run host runs one optimizer node after another)."""
        super().__init__("optimizer", automatically_declare_parameters_from_overrides=True,
                         cli_args=cli_args, use_global_arguments=cli_args is None)
        self.config, self.task = configure(declare_parameters(self, PARAMETERS))
        config, run_id, log, warn = (self.config, self.config.run_id, self.get_logger().info,
                                     self.get_logger().warning)
        self._run_lock = refuse_a_second_optimizer(self, config)
        self.run_dir = RunDirectory(Path(config.runs_dir) / run_id,
                                    Writes(background=True))  # off the generation boundary
        self.driver = open_driver(config, self.task, self.run_dir, log)
        self.gate = RequestGate(Signer.from_environment(), warn)
        self.progress = ProgressLog(config, log)
        self.unanswered = Unanswered(UNANSWERED_HOLD * config.lease_timeout_s)
        self.evaluate_clients = EvaluateClients(self)
        self.posts: deque[Judgement | None] = deque()  # one per generation in flight
        self.out = Publications(self, config, self.task, self.run_dir, self.gate,
                                self.spin_for)
        lanes = Lanes(self, run_id, self.on_request_work, self.on_submit_results)
        self.roster = Roster(lanes, run_id, config.family, config.heartbeat_timeout_s, warn)
        self.leases = LeaseService(config, self.driver, self.roster, self.gate.refusals, log, warn)
        self.create_service(RequestWork, names.request_work_service(run_id),
                            self.on_request_work, qos_profile=SERVICE)
        self.create_service(SubmitResults, names.submit_results_service(run_id),
                            self.on_submit_results, qos_profile=SERVICE)
        log(self.progress.banner(self.driver.run.num_params, self.run_dir.path))
        if config.evaluate_in_process:  # evaluators that ask are told the run needs none
            self.leases.finished = True
            log("evaluating in this process (evaluate_in_process): no evaluator node is used")
        else:
            self.create_subscription(EvaluatorStatus, names.EVALUATOR_STATUS, self.on_status,
                                     HEARTBEAT)

    # --- callbacks: each message passes the gate once -------------------------------------

    def on_status(self, msg: EvaluatorStatus) -> None:
        if self.gate.heartbeat(msg):
            self.roster.heartbeat(msg.evaluator_id, list(msg.families), msg.run_id,
                                  time.monotonic())

    def on_request_work(self, req: Any, resp: Any, lane: str | None = None) -> Any:
        """A lease request, on the run-wide service or (``lane``: its owner) on a lane."""
        return self.gate.work_request(req, resp, lane, time.monotonic(),
                                      self.leases.request_work)

    def on_submit_results(self, req: Any, resp: Any, lane: str | None = None) -> Any:
        return self.gate.results(req, resp, lane, self.leases.submit_results)

    # --- the generation loop --------------------------------------------------------------

    def spin_for(self, seconds: float) -> None:
        self.roster.lanes.spin_once(seconds, self.get_logger().warning)

    def evolve(self) -> None:
        """Every generation: hand it out, wait for its results (the first also for the
        recorder), conclude it; its post-evaluation runs while the next one is evaluated."""
        driver = self.driver
        while not driver.over:
            work = driver.next_work(time.monotonic())
            if work is None:  # the post-evaluations in flight decide whether the run goes on
                self.keep_going()
                continue
            self.out.generation(work)
            while not driver.evaluated() or self.out.holds(work.generation):
                self.keep_going()
            driver.conclude(time.monotonic())
            post = driver.post_evaluation()
            self.posts.append(None if post is None else self.spread(post))
        while self.posts:
            self.keep_going()

    def evolve_here(self) -> None:
        """Every generation evaluated in this process (``evaluate_in_process``): publish it,
        evaluate it, conclude and judge it, publish what it leaves; between generations, the
        callbacks that came (the recorder's acknowledgements) without waiting, at most every
        ``SPIN_EVERY_S`` (a turn of the executor is ~0.1 ms, a double-pole generation 50 ms)."""
        driver, spun = self.driver, time.monotonic()
        while not driver.over:
            work = driver.next_work(time.monotonic())
            if work is None:
                raise RuntimeError("nothing is in flight, yet no generation was planned")
            self.out.generation(work)
            if driver.current is not None:  # PPO: its update runs in a worker of its own
                evaluate_generation(driver.current, self.task)
            while not driver.evaluated() or self.out.holds(work.generation):
                self.spin_for(0.05)
            driver.conclude(time.monotonic())
            post = driver.post_evaluation()
            self.finish_generation(None if post is None
                                   else judge_here(post, self.task, self.config.policy))
            if time.monotonic() - spun >= SPIN_EVERY_S:
                self.spin_for(0.0)
                spun = time.monotonic()

    def keep_going(self) -> None:
        """One turn: callbacks, lease expiry, post-evaluation chunks, and the generations
        whose post-evaluation is complete."""
        self.spin_for(0.05)
        now, current = time.monotonic(), self.driver.current
        self.roster.close_silent_lanes(now)
        if current is not None:
            current.tick(now, self.roster.registry.dead(now))
        if current is not None or self.posts:  # else nothing waits on an evaluator
            self.progress.waiting(bool(self.roster.alive()), now)
        busy: set[str] = set().union(*(e.schedule.busy for e in self.posts if e is not None))
        for evaluation in self.posts:
            if evaluation is not None:
                self.move_on(evaluation, busy)
                busy |= evaluation.schedule.busy
        while self.posts and (self.posts[0] is None or self.posts[0].complete):
            evaluation = self.posts.popleft()
            self.finish_generation(None if evaluation is None else evaluation.result())

    def spread(self, post: PostEvaluation) -> Judgement:
        return judge(post, functools.partial(
            SpreadEvaluation, config=self.config, evaluators=len(self.roster.alive()),
            clients=self.evaluate_clients, gate=self.gate, unanswered=self.unanswered,
            warn=self.get_logger().warning))

    def move_on(self, evaluation: Judgement, busy: set[str]) -> None:
        """Poll ``evaluation``; takers (each evaluator's readiness, asked one by one) are
        looked for only while a chunk waits, none of them in ``busy``."""
        alive = self.roster.alive()
        free = (takers(self.evaluate_clients, alive, self.unanswered, busy, self.driver.current)
                if evaluation.schedule.waiting else [])
        evaluation.poll(free, alive)

    def finish_generation(self, post: EpisodeResults | None) -> None:
        """Publish the oldest generation in flight: best policy, statistics, checkpoint."""
        done = self.driver.finish(post, now=time.monotonic(),
                                  evaluators_alive=len(self.roster.alive()), stamp=time.time())
        self.out.finished(done, post)
        self.get_logger().debug(f"generation {done.generation}: {done.note}, "
                                f"{done.row.generation_wall_s:.3f} s")
        self.progress.generation(done.row, time.monotonic())

    # --- start and end --------------------------------------------------------------------

    def run(self) -> None:
        """The whole run: re-send what the recorder lacks, evolve, then the final test."""
        state, recorder = self.driver.run, self.out.recorder
        if recorder is not None:
            resent = recorder.resend(state.generation)
            if resent:
                self.get_logger().info(f"re-sent {resent} checkpointed generations that the "
                                       f"recorder had not confirmed on disk")
        here = self.config.evaluate_in_process
        if here:
            self.evolve_here()
        else:
            self.evolve()
        self.run_dir.writes.flush()  # the last checkpoint and best policy, before the test
        self.leases.finished = True  # evaluators get no more leases, but still answer ~/evaluate
        self.progress.finished(state, self.run_dir.path, time.monotonic())
        if state.best is not None and self.config.final_test_episodes > 0:
            self.final_test()
        if recorder is not None and state.generation > 0:
            recorder.wait_on_disk(state.generation - 1)
        end = time.monotonic() + (0.0 if here else 1.0)  # let evaluators learn the run is over
        while time.monotonic() < end:
            self.spin_for(0.05)

    def final_test(self) -> None:
        """Re-test the best policy on fresh episodes; publish and keep it as the run's result."""
        best = self.driver.run.best
        if self.config.evaluate_in_process:
            test = final_test_here(self.config, self.task, best)
        else:
            conditions = final_test_conditions(self.config, best.normaliser)
            evaluation = self.spread(PostEvaluation(conditions, best.genome))
            while not evaluation.complete:
                self.move_on(evaluation, evaluation.schedule.busy)
                self.progress.waiting(bool(self.roster.alive()), time.monotonic())
                self.spin_for(0.05)
            test = final_test_record(best, self.config.protocol, conditions,
                                     evaluation.result(), time.time())
        self.out.final_test(test)
        self.progress.final_test(test)

    def destroy_node(self) -> None:
        """Release what the run holds (PPO: its env processes and worker) with the node."""
        if getattr(self, "driver", None) is not None:  # None: the constructor failed before
            self.driver.close()
        if getattr(self, "out", None) is not None and self.out.recorder is not None:
            self.out.recorder.close()  # a bag written here: its open piece finalised
        if getattr(self, "_run_lock", None) is not None:
            self._run_lock.close()  # the run is free for another optimizer (a run host's next)
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    try:
        dds.init(args=argv if argv is not None else sys.argv)
    except RCLError as exc:  # e.g. a --params-file rcl cannot parse
        print(f"optimizer: cannot start: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    return run_optimizer()


def run_optimizer(cli_args: list[str] | None = None, shut_down: bool = True) -> int:
    """One run's optimizer node from creation to teardown; its exit code: 0 finished, 2 a
    refused configuration, 3 aborted, 130 stopped by a signal. ``cli_args``: the node's own
    ROS arguments (default: the process's); ``shut_down``: rclpy with it (not in a run host,
    whose next run uses the same context)."""
    node = None
    try:
        try:
            node = OptimizerNode(cli_args)
        except RCLError as exc:  # e.g. a --params-file rcl cannot parse
            raise ConfigError(f"cannot start: {str(exc).splitlines()[0]}") from exc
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
        spinning.tear_down(node, shut_down=shut_down)


if __name__ == "__main__":
    sys.exit(main())
