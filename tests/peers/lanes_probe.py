"""A test peer that watches the lanes of a run (es_optimizer.ros.lanes) in the ROS graph.

``python tests/peers/lanes_probe.py <run_id> <seconds> <evaluator node name>...`` prints a JSON
line each time what it sees changes: which evaluators have a lane service on the optimizer,
and which of the run's request_work services each evaluator is a client of. Once every
evaluator named has moved to its lane, it also asks the first one's lane for work in another
evaluator's name once and prints the answer's reason.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time

import rclpy
from rclpy._rclpy_pybind11 import NodeNameNonExistentError
from rclpy.node import Node

from es_interfaces.srv import RequestWork
from es_optimizer.ros import names, services, spinning


def _names(lookup, node_name: str) -> set[str]:
    """The names ``lookup`` lists for ``node_name`` (none while discovery has not found it,
    or once it is gone)."""
    try:
        return {name for name, _ in lookup(node_name, "/")}
    except NodeNameNonExistentError:
        return set()


def seen(node: Node, run_id: str, evaluators: list[str]) -> dict:
    served = _names(node.get_service_names_and_types_by_node, "optimizer")
    state: dict = {"lanes": [], "clients": {}}
    for evaluator in evaluators:
        lane = "/" + names.request_work_service(run_id, f"/{evaluator}")
        if lane in served:
            state["lanes"].append(evaluator)
        called = _names(node.get_client_names_and_types_by_node, evaluator)
        state["clients"][evaluator] = sorted(
            where for where, name in (("lane", lane),
                                      ("run-wide", "/" + names.request_work_service(run_id)))
            if name in called)
    return state


def main(run_id: str, seconds: float, evaluators: list[str]) -> None:
    rclpy.init()
    node = Node("lanes_probe")
    last, asked = None, False
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        state = seen(node, run_id, evaluators)
        if state != last:
            print(json.dumps(state), flush=True)
            last = state
        on_lanes = all(state["clients"][e] == ["lane"] for e in evaluators)
        if on_lanes and len(state["lanes"]) == len(evaluators) and not asked:
            asked = True
            client = node.create_client(
                RequestWork, names.request_work_service(run_id, f"/{evaluators[0]}"))
            reply = services.call(node, client, RequestWork.Request(
                evaluator_id="/intruder", families=["cartpole"], capacity=1), timeout_s=20.0,
                attempt_s=2.0)
            print(json.dumps({"intruder": reply.reason, "status": reply.status}), flush=True)
            node.destroy_client(client)
        spinning.spin_until(node, 0.2)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):  # the test stops every process at its end
        main(sys.argv[1], float(sys.argv[2]), sys.argv[3:])
