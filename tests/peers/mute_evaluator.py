"""A test peer that looks like a live cartpole evaluator and never answers: heartbeats every
0.2 s and an advertised ~/evaluate, but its node is never spun, so no request is ever taken.
It asks for no leases. Prints "mute evaluator heard" once a reader of the heartbeats (the
optimizer) has matched, and runs until killed."""

from __future__ import annotations

import os
import socket
import time

import rclpy
from rclpy.node import Node

from es_interfaces.msg import EvaluatorStatus
from es_interfaces.srv import Evaluate
from es_optimizer.ros import dds
from es_optimizer.ros import names as es_names
from es_optimizer.ros.qos import HEARTBEAT, SERVICE


def main() -> None:
    dds.init()
    node = Node("mute_evaluator")
    node.create_service(Evaluate, "~/evaluate", lambda req, resp: resp, qos_profile=SERVICE)
    beats = node.create_publisher(EvaluatorStatus, es_names.EVALUATOR_STATUS, HEARTBEAT)
    status = EvaluatorStatus(evaluator_id=node.get_fully_qualified_name(),
                             hostname=socket.gethostname(), pid=os.getpid(),
                             families=["cartpole"], capacity=1, state="idle")
    heard = False
    while rclpy.ok():
        beats.publish(status)
        if not heard and beats.get_subscription_count() > 0:
            heard = True
            print("mute evaluator heard", flush=True)
        time.sleep(0.2)


if __name__ == "__main__":
    main()
