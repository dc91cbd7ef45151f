"""Evaluator node: pulls leases of candidates, evaluates them as one batch, submits results.

One class serves every simulator family; ``mujoco_evaluator``, ``pybullet_evaluator``,
``cartpole_evaluator`` and ``swarm_evaluator`` differ only in the family they announce. The
node keeps the latest /es/generation (latched, so a late joiner gets it), asks
/es/request_work for as many candidates as its capacity allows, rebuilds them with the
algorithms' own ``build_candidates`` (through :func:`es_optimizer.evaluation.evaluate`) and
submits the task's results. It also serves ``~/evaluate`` for single explicit genomes
(post-evaluation, tools) and publishes a heartbeat from a side thread, so that a long batch
does not look like a dead evaluator.
"""

from __future__ import annotations

import os
import re
import socket
import sys
import threading
import time
from typing import Any

import numpy as np
import rclpy

from es_interfaces.msg import EvaluatorStatus, Generation
from es_interfaces.srv import Evaluate, RequestWork, SubmitResults
from es_optimizer.evaluation import GenerationWork, evaluate, prepare
from es_optimizer.ros import convert, dds, names, services, spinning
from es_optimizer.ros.params import ParamSpec, declare_parameters
from es_optimizer.ros.qos import HEARTBEAT, LATCHED_READER, SERVICE
from es_optimizer.ros.refusals import Refusals
from es_optimizer.ros.signing import Signer, new_nonce
from es_optimizer.ros.startup import BoundedNode
from es_tasks import policies, task_for

PARAMETERS = [
    ParamSpec("capacity", 0, "most candidates per lease (0: as many as the optimizer shares)"),
    ParamSpec("heartbeat_period_s", 1.0, "seconds between heartbeats on /es/evaluator_status"),
    ParamSpec("wait_s", 1.0, "longest wait between work requests when there is nothing to do "
              "(a new generation ends the wait at once)"),
]
UNLIMITED = 2**31 - 1


def published_later(msg: Generation, known: Generation) -> bool:
    """Whether ``msg`` was published after ``known``. A generation numbered below the one
    known is current when published later: an optimizer resumed from its checkpoint goes on
    from there, while generations after it (published before the crash, their post-evaluation
    still out) are gone. Re-sent old generations keep their first stamp."""
    return (msg.stamp.sec, msg.stamp.nanosec) > (known.stamp.sec, known.stamp.nanosec)


def default_node_name(family: str) -> str:
    """``<family>_evaluator_<host>_<pid>``: unique across processes and machines."""
    host = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname())
    return f"{family}_evaluator_{host}_{os.getpid()}"


class EvaluatorNode(BoundedNode):
    def __init__(self, families: list[str], node_name: str | None = None,
                 **node_options: Any) -> None:
        """``node_name`` defaults to :func:`default_node_name`, unique per process; several
        evaluators in one process need names of their own. ``node_options`` go to rclpy's
        Node (e.g. ``start_parameter_services=False`` where hundreds share a machine)."""
        super().__init__(node_name or default_node_name(families[0]),
                         automatically_declare_parameters_from_overrides=True, **node_options)
        params = declare_parameters(self, PARAMETERS)
        self.families = families
        self.capacity = params["capacity"] or UNLIMITED
        self.wait_s = params["wait_s"]
        self.evaluator_id = self.get_fully_qualified_name()
        self.signer = Signer.from_environment()
        self.refusals = Refusals()
        self.latest: dict[str, Generation] = {}  # run id -> its latest generation
        self.works: dict[str, GenerationWork] = {}  # run id -> that generation as values
        self.run_clients: dict[str, tuple[Any, Any]] = {}  # run id -> its two services
        self.on_lane: set[str] = set()  # runs whose services are this evaluator's lane
        self.arrivals = 0  # Generation messages received
        self._turn = 0  # rotates which run is asked first
        self.finished_runs: set[str] = set()
        self.refused_runs: set[str] = set()
        self.status = EvaluatorStatus(evaluator_id=self.evaluator_id,
                                      hostname=socket.gethostname(), pid=os.getpid(),
                                      families=families, capacity=min(self.capacity, 2**32 - 1),
                                      state="idle")
        self._status_lock = threading.Lock()
        self._busy_steps, self._busy_seconds = 0, 0.0
        self.create_subscription(Generation, names.GENERATION, self.on_generation,
                                 LATCHED_READER)
        self.create_service(Evaluate, "~/evaluate", self.on_evaluate, qos_profile=SERVICE)
        self.status_pub = self.create_publisher(EvaluatorStatus, names.EVALUATOR_STATUS,
                                                HEARTBEAT)
        self._stop = threading.Event()
        self._heartbeat = threading.Thread(target=self._beat, args=(params["heartbeat_period_s"],),
                                           daemon=True)
        self._heartbeat.start()
        spinning.executor_of(self)  # now: a SIGINT right after the line below finds it whole
        self.get_logger().info(f"{self.evaluator_id} serves {families}")

    # --- heartbeat -----------------------------------------------------------------------

    def _beat(self, period: float) -> None:
        while not self._stop.wait(period):
            with self._status_lock:
                self.status.stamp = convert.stamp(time.time())
                self.status.steps_per_s = (self._busy_steps / self._busy_seconds
                                           if self._busy_seconds else 0.0)
                try:  # signed and sent under the lock: no field changes in between
                    self.status_pub.publish(self.signer.sign(self.status))
                except Exception:  # context shut down while we slept
                    return

    def _set_state(self, **fields) -> None:
        with self._status_lock:
            for key, value in fields.items():
                setattr(self.status, key, value)

    def stop(self) -> None:
        self._stop.set()
        self._heartbeat.join(timeout=2.0)

    # --- generations and leases ----------------------------------------------------------

    def refuse(self, what: str, source: str, reason: str) -> None:
        line = self.refusals.note(what, source, reason)
        if line:
            self.get_logger().warning(line)

    def on_generation(self, msg: Generation) -> None:
        if msg.run_id in self.finished_runs:
            return
        unauthentic = self.signer.check(msg)
        if unauthentic:
            self.refuse("a generation", msg.run_id, unauthentic)
            return
        known = self.latest.get(msg.run_id)
        if known is not None and msg.generation < known.generation and not published_later(
                msg, known):
            return  # a resumed optimizer re-sending old generations for its recorder
        self.latest[msg.run_id] = msg
        self.works.pop(msg.run_id, None)  # converted lazily, once per generation
        self.arrivals += 1

    def idle(self, seconds: float) -> None:
        """Wait ``seconds``, or less if a new generation arrives (the moment work appears)."""
        before = self.arrivals
        spinning.spin_until(self, seconds, lambda: self.arrivals != before)

    def work_of(self, run_id: str) -> GenerationWork | None:
        """The current generation of run ``run_id`` as values (None: none known)."""
        msg = self.latest.get(run_id)
        if msg is None or run_id in self.finished_runs:
            return None
        if run_id not in self.works:
            work = convert.work_from_msg(msg)
            prepare(work)  # the noise table now, not inside the first lease
            self.works[run_id] = work
        return self.works[run_id]

    def runs_to_ask(self) -> list[str]:
        """Runs with a generation out, in turn: every run of the pool gets asked first in its
        turn, so that runs sharing the evaluators share them fairly."""
        runs = sorted(r for r in self.latest if r not in self.finished_runs
                      and r not in self.refused_runs)
        if not runs:
            return []
        start = self._turn % len(runs)
        return runs[start:] + runs[:start]

    def services_of(self, run_id: str) -> tuple[Any, Any]:
        """Run ``run_id``'s two services as clients: this evaluator's lane once the optimizer
        has opened it (``es_optimizer.ros.lanes``: no other client hears its replies), else
        the run-wide pair. A restarted optimizer opens the same lane when it hears the
        evaluator's heartbeat (which names the run it last worked for); an evaluator whose
        lane stays gone while the run-wide pair is there goes back to that pair at its next
        request."""
        if run_id in self.on_lane:
            if not self.lane_gone(run_id):
                return self.run_clients[run_id]
            self.drop_services(run_id)
        if self._serves(names.request_work_service(run_id, self.evaluator_id)):
            self.drop_services(run_id)
            self.run_clients[run_id] = self._client_pair(
                names.request_work_service(run_id, self.evaluator_id),
                names.submit_results_service(run_id, self.evaluator_id))
            self.on_lane.add(run_id)
        elif run_id not in self.run_clients:
            self.run_clients[run_id] = self._client_pair(names.request_work_service(run_id),
                                                     names.submit_results_service(run_id))
        return self.run_clients[run_id]

    def _serves(self, service: str) -> bool:
        """Whether a server of ``service`` is in the graph (a few µs: a graph-cache look)."""
        return self.count_services(self.resolve_service_name(service)) > 0

    def lane_gone(self, run_id: str) -> bool:
        """Whether this evaluator is on run ``run_id``'s lane while the lane is gone and the
        run-wide pair is there (an optimizer that opened no lane for it: past its cap)."""
        return (run_id in self.on_lane
                and not self._serves(names.request_work_service(run_id, self.evaluator_id))
                and self._serves(names.request_work_service(run_id)))

    def drop_services(self, run_id: str) -> None:
        """Destroy run ``run_id``'s clients: the next :meth:`services_of` chooses again (after
        an unanswered call, a lane the new optimizer did not open is left for the run-wide
        pair)."""
        self.on_lane.discard(run_id)
        for client in self.run_clients.pop(run_id, ()):
            services.forget(client)
            self.destroy_client(client)

    def _client_pair(self, request_work: str, submit_results: str) -> tuple[Any, Any]:
        return (self.create_client(RequestWork, request_work, qos_profile=SERVICE),
                self.create_client(SubmitResults, submit_results, qos_profile=SERVICE))

    def pull_once(self) -> bool:
        """Ask the runs in turn for a lease and evaluate the first one granted; True when work
        was done."""
        runs = self.runs_to_ask()
        for run_id in runs:
            try:
                if self.ask(run_id):
                    self._turn += 1
                    return True
            except services.ServiceUnavailableError:
                self.drop_services(run_id)
                if len(runs) == 1:
                    raise
                self.get_logger().warning(f"run {run_id} does not answer; asking the others "
                                          f"until it publishes a new generation")
                self.latest.pop(run_id, None)
        self.idle(self.wait_s)
        return False

    def ask(self, run_id: str) -> bool:
        """Ask run ``run_id`` for a lease and evaluate it; True when work was done."""
        if self.work_of(run_id) is None:
            return False
        request = RequestWork.Request(evaluator_id=self.evaluator_id, families=self.families,
                                      capacity=self.capacity, nonce=new_nonce())
        request_client, _ = self.services_of(run_id)
        reply = services.call(self, request_client, self.signer.sign(request), timeout_s=30.0,
                              attempt_s=2.0)
        unauthentic = self.signer.check(reply, request.nonce)
        if unauthentic:
            self.refuse("a work offer", run_id, unauthentic)
            return False
        self.get_logger().debug(f"request_work {run_id}: status {reply.status} lease "
                                f"{reply.lease_id} {len(reply.candidate_ids)} candidates "
                                f"{reply.reason}")
        if reply.status == RequestWork.Response.STATUS_DONE:
            self.finished_runs.add(run_id)
            self.latest.pop(run_id, None)
            self.works.pop(run_id, None)
            self.get_logger().info(f"run {run_id} is over")
            return False
        if reply.status == RequestWork.Response.STATUS_WRONG_FAMILY:
            if run_id not in self.refused_runs:
                self.refused_runs.add(run_id)
                self.get_logger().error(f"cannot serve run {run_id}: {reply.reason}")
                self._set_state(state="error", last_error=reply.reason)
            return False
        if reply.status != RequestWork.Response.STATUS_WORK:
            return False
        if reply.run_id != run_id:
            self.get_logger().warning(f"run {run_id}'s service answered for {reply.run_id!r}; "
                                      f"ignoring the lease")
            return False
        work = self.wait_for_generation(run_id, reply.generation)
        if work is None:
            self.get_logger().warning(f"lease {reply.lease_id} is for generation "
                                      f"{reply.generation} of {run_id}, which never "
                                      f"arrived; it will expire and be re-issued")
            return False
        self.evaluate_lease(work, reply)
        return True

    def wait_for_generation(self, run_id: str, generation: int,
                            timeout_s: float = 10.0) -> GenerationWork | None:
        """The work of (run_id, generation), waiting for its message if the lease came first.

        The lease (a service reply) and the Generation (a topic sample) travel separately, so
        right after a new generation starts the lease can overtake it.
        """
        def arrived() -> bool:
            work = self.work_of(run_id)
            return work is not None and work.generation == generation

        return self.work_of(run_id) if spinning.spin_until(self, timeout_s, arrived) else None

    def evaluate_lease(self, work: GenerationWork, lease: RequestWork.Response) -> None:
        self._set_state(state="evaluating", run_id=work.run_id, generation=work.generation)
        submit = SubmitResults.Request(run_id=work.run_id, generation=work.generation,
                                       evaluator_id=self.evaluator_id, lease_id=lease.lease_id)
        submit.candidate_ids = list(lease.candidate_ids)
        t0, cpu0 = time.monotonic(), time.process_time()
        try:
            task = task_for(work.task, work.task_options)
            result = evaluate(task, work, list(lease.candidate_ids))
            convert.fill_results(submit, result)
            steps = int(result.steps.sum())
        except Exception as exc:  # report, don't die: the optimizer logs and re-issues
            submit.error = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"evaluation failed: {submit.error}")
            steps = 0
        submit.eval_seconds = time.monotonic() - t0
        self.get_logger().debug(f"lease {lease.lease_id}: {len(lease.candidate_ids)} candidates "
                                f"in {submit.eval_seconds:.3f} s wall, "
                                f"{time.process_time() - cpu0:.3f} s CPU")
        with self._status_lock:
            self._busy_steps += steps
            self._busy_seconds += submit.eval_seconds
            self.status.candidates_done += len(lease.candidate_ids) if not submit.error else 0
            self.status.steps_done += steps
            self.status.state = "idle" if not submit.error else "error"
            self.status.last_error = submit.error
        _, submit_client = self.services_of(work.run_id)
        reply = services.call(self, submit_client, self.signer.sign(submit), timeout_s=60.0,
                              attempt_s=5.0)
        if not reply.accepted:
            self.get_logger().warning(f"results for lease {lease.lease_id} not accepted: "
                                      f"{reply.reason}")

    # --- direct evaluation ---------------------------------------------------------------

    def on_evaluate(self, req: Evaluate.Request, resp: Evaluate.Response) -> Evaluate.Response:
        t0 = time.monotonic()
        unauthentic = self.signer.check(req)
        if unauthentic:
            self.refuse("an evaluation request", "~/evaluate", unauthentic)
            resp.ok, resp.error = False, f"request refused: {unauthentic}"
            return self.signer.sign(resp, req.nonce)
        try:
            task = task_for(req.task, convert.from_yaml(req.task_options_yaml))
            if task.family not in self.families:
                raise ValueError(f"task {req.task} is a {task.family!r} task; this evaluator "
                                 f"serves {self.families}")
            spec = convert.from_yaml(req.policy_spec_yaml)
            expected = policies.num_params(spec, task.obs_dim, task.act_dim)
            genome = convert.unpacked(req.genome, np.float32)
            if genome.size != expected:
                raise ValueError(f"wrong genome length: got {genome.size}, expected {expected} "
                                 f"for {req.task} with policy {req.policy_spec_yaml}")
            result = task.evaluate(genome[None, :], spec, convert.evaluate_conditions(req))
            convert.fill_evaluate_response(resp, result)
            resp.ok = True
        except Exception as exc:  # a bad request must not kill the evaluator
            resp.ok, resp.error = False, f"{type(exc).__name__}: {exc}"
        resp.eval_seconds = time.monotonic() - t0
        return self.signer.sign(resp, req.nonce)


def run(families: list[str], argv: list[str] | None = None) -> int:
    """Entry point of every evaluator executable."""
    dds.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = EvaluatorNode(families)
        last_warning = -1e9
        while rclpy.ok():
            try:
                node.pull_once()
            except services.ServiceUnavailableError as exc:
                if time.monotonic() - last_warning > 10.0:
                    last_warning = time.monotonic()
                    node.get_logger().warning(f"waiting for the optimizer: {exc}")
                node.idle(node.wait_s)
        return 0
    except spinning.STOP_EXCEPTIONS as exc:
        if not spinning.stopped_by_signal(exc):
            raise
        return 0
    except ValueError as exc:  # SecretError included
        print(f"evaluator: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.stop()
        spinning.tear_down(node)
