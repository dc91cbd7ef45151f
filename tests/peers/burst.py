"""A test peer standing in for many evaluators that ask a run for work at the same moment:
``count`` clients of request_work, each under an evaluator id of its own, each sending one
request once (no re-send), all at once. Prints how many were answered within ``seconds``, as
JSON."""

from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.node import Node

from es_interfaces.srv import RequestWork
from es_optimizer.ros import dds, spinning
from es_optimizer.ros import names as es_names
from es_optimizer.ros.qos import SERVICE


def main(run_id: str, count: int, seconds: float) -> None:
    dds.init()
    node = Node("burst")
    clients = [node.create_client(RequestWork, es_names.request_work_service(run_id),
                                  qos_profile=SERVICE) for _ in range(count)]
    spinning.spin_until(node, 60.0, lambda: all(c.service_is_ready() for c in clients))
    time.sleep(1.0)  # discovery done both ways: the service's writer matched every client
    futures = [client.call_async(RequestWork.Request(evaluator_id=f"/burst_{i}",
                                                     families=["cartpole"], capacity=1))
               for i, client in enumerate(clients)]
    spinning.spin_until(node, seconds, lambda: all(f.done() for f in futures))
    print(json.dumps({"sent": count, "answered": sum(f.done() for f in futures)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]))
