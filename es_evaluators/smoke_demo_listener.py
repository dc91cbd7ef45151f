"""Evaluator side of the smoke demo: waits for the latched Generation, evaluates the demo
fitness of its explicit candidates and submits it through /es/submit_results."""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node

from es_interfaces.msg import Generation
from es_interfaces.srv import SubmitResults
from es_optimizer.ros import services, spinning
from es_optimizer.ros.qos import LATCHED
from es_optimizer.smoke_demo_talker import sphere


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = Node("smoke_listener")
    inbox: list[Generation] = []
    node.create_subscription(Generation, "/es/generation", inbox.append, LATCHED)
    client = node.create_client(SubmitResults, "/es/submit_results")
    deadline = time.monotonic() + 60.0
    try:
        while not inbox and time.monotonic() < deadline:
            spinning.spin_once(node, timeout_sec=0.1)
        if not inbox:
            print("smoke listener: no generation arrived", file=sys.stderr)
            return 1
        gen = inbox[0]
        genomes = np.asarray(gen.candidates, dtype=np.float32).reshape(gen.num_candidates, -1)
        request = SubmitResults.Request(
            run_id=gen.run_id,
            generation=gen.generation,
            evaluator_id=node.get_fully_qualified_name(),
        )
        request.candidate_ids = list(range(gen.num_candidates))
        request.fitness = sphere(genomes).tolist()
        response = services.call(node, client, request, timeout_s=30.0)
        print(
            f"smoke listener: evaluated {gen.num_candidates} candidates, "
            f"accepted={response.accepted}"
        )
        return 0 if response.accepted else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
