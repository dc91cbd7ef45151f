"""A test peer that speaks the evaluator protocol badly on purpose, then once correctly.

It takes one lease and submits, in turn: results for another run id, for another generation,
with the wrong candidate count, with NaN fitness, then the real results (evaluated with the
project's own evaluate function) and the same results again (a duplicate). Then it calls
the ~/evaluate of the first real cartpole evaluator that appears with a genome of the wrong
length. Each reply is printed as JSON.
"""

from __future__ import annotations

import json
import time

import numpy as np
import rclpy
from rclpy.node import Node

from es_interfaces.msg import Generation
from es_interfaces.srv import Evaluate, RequestWork, SubmitResults
from es_optimizer.evaluation import evaluate
from es_optimizer.ros import convert, services, spinning
from es_optimizer.ros import names as es_names
from es_optimizer.ros.qos import LATCHED
from es_optimizer.ros.signing import new_nonce
from es_tasks import task_for


def main() -> None:
    rclpy.init()
    node = Node("misbehaving_evaluator")
    inbox: list[Generation] = []
    node.create_subscription(Generation, es_names.GENERATION, inbox.append, LATCHED)
    end = time.monotonic() + 60
    while not inbox and time.monotonic() < end:
        spinning.spin_once(node, timeout_sec=0.1)
    work = convert.work_from_msg(inbox[-1])
    request_work = node.create_client(RequestWork, es_names.request_work_service(work.run_id))
    submit = node.create_client(SubmitResults, es_names.submit_results_service(work.run_id))
    lease = services.call(node, request_work, RequestWork.Request(
        evaluator_id="/misbehaving_evaluator", families=["cartpole"], capacity=2))
    assert lease.status == RequestWork.Response.STATUS_WORK, lease.reason
    result = evaluate(task_for(work.task, work.task_options), work, list(lease.candidate_ids))

    def send(label: str, **changes) -> None:
        req = SubmitResults.Request(run_id=work.run_id, generation=work.generation,
                                    evaluator_id="/misbehaving_evaluator",
                                    lease_id=lease.lease_id)
        req.candidate_ids = list(lease.candidate_ids)
        convert.fill_results(req, result)
        for key, value in changes.items():
            setattr(req, key, value)
        reply = services.call(node, submit, req)
        print(json.dumps({"case": label, "accepted": reply.accepted, "reason": reply.reason}),
              flush=True)

    send("wrong_run", run_id="someone-else")
    send("wrong_generation", generation=work.generation + 7)
    send("wrong_count", fitness=convert.packed(result.fitness[:1], np.float64))
    send("nan", fitness=convert.packed(np.full(len(result.fitness), np.nan), np.float64))
    # The NaN rejection released the lease; take the same ids again before answering right.
    again = RequestWork.Request(evaluator_id="/misbehaving_evaluator", families=["cartpole"],
                                capacity=2, nonce=new_nonce())
    lease = services.call(node, request_work, again)
    resent = services.call(node, request_work, again)  # as if the first answer were late
    print(json.dumps({"case": "resent_request", "accepted": resent.lease_id == lease.lease_id,
                      "reason": f"lease {lease.lease_id}, then {resent.lease_id}"}), flush=True)
    result = evaluate(task_for(work.task, work.task_options), work, list(lease.candidate_ids))
    steps = result.episode_steps.ravel().astype(np.uint64)
    steps[0] = 10**9  # a fake step count would use up the run's budget
    send("forged_lease", lease_id=lease.lease_id ^ 1)
    send("not_the_holder", evaluator_id="/someone_else")
    send("foreign_ids", candidate_ids=[c + 2 for c in lease.candidate_ids])
    send("fake_steps", episode_steps=convert.packed(steps, np.uint64))
    send("good")
    send("duplicate")

    evaluate_service = None
    while evaluate_service is None and time.monotonic() < end + 60:
        names = [n for n, _ in node.get_service_names_and_types()
                 if n.endswith("/evaluate") and "cartpole_evaluator" in n]
        evaluate_service = names[0] if names else None
        spinning.spin_once(node, timeout_sec=0.1)
    client = node.create_client(Evaluate, evaluate_service)
    req = Evaluate.Request(task=work.task, policy_spec_yaml=convert.to_yaml(work.policy),
                           episodes=1, max_steps=10)
    req.genome = convert.packed(np.zeros(3), np.float32)
    req.episode_seeds = convert.packed([1], np.int64)
    reply = services.call(node, client, req, timeout_s=30)
    print(json.dumps({"case": "evaluate_wrong_length", "accepted": reply.ok,
                      "reason": reply.error}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
