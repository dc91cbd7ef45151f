"""Optimizer side of the smoke demo: publishes one Generation of explicit candidates, serves
/es/submit_results, and checks that the fitness an evaluator process computed over DDS equals
its own. It proves the installed interfaces, DDS and services work end to end; the real
optimizer is ``es_optimizer.optimizer_node``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node

from es_interfaces.msg import Generation
from es_interfaces.srv import SubmitResults
from es_optimizer.ros import spinning
from es_optimizer.ros.qos import LATCHED

NUM_CANDIDATES = 8
NUM_PARAMS = 1206  # one HalfCheetah-sized genome


def sphere(genomes: np.ndarray) -> np.ndarray:
    """The demo's fitness, computed by both sides: −Σx² per row."""
    return -np.sum(genomes.astype(np.float64) ** 2, axis=1)


class SmokeTalker(Node):
    def __init__(self) -> None:
        super().__init__("smoke_talker")
        rng = np.random.default_rng(0)
        self.genomes = rng.standard_normal((NUM_CANDIDATES, NUM_PARAMS)).astype(np.float32)
        self.received: dict[int, float] = {}
        self.pub = self.create_publisher(Generation, "/es/generation", LATCHED)
        self.create_service(SubmitResults, "/es/submit_results", self.on_submit)
        msg = Generation(run_id="smoke", generation=0, task="demo/sphere")
        msg.candidate_mode = Generation.MODE_EXPLICIT
        msg.num_candidates, msg.num_params = NUM_CANDIDATES, NUM_PARAMS
        msg.candidates = self.genomes.ravel()
        self.pub.publish(msg)
        self.get_logger().info(f"published generation 0: {NUM_CANDIDATES} x {NUM_PARAMS} genome")

    def on_submit(self, request: SubmitResults.Request, response: SubmitResults.Response):
        for cid, fit in zip(request.candidate_ids, request.fitness, strict=True):
            self.received[int(cid)] = float(fit)
        response.accepted = True
        self.get_logger().info(
            f"{request.evaluator_id} returned {len(request.candidate_ids)} results"
        )
        return response


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = SmokeTalker()
    deadline = time.monotonic() + 60.0
    try:
        while len(node.received) < NUM_CANDIDATES and time.monotonic() < deadline:
            spinning.spin_once(node, timeout_sec=0.1)
    finally:
        expected = sphere(node.genomes)
        got = np.array([node.received.get(i, np.nan) for i in range(NUM_CANDIDATES)])
        ok = bool(np.array_equal(expected, got))
        print(
            f"smoke demo: {len(node.received)}/{NUM_CANDIDATES} fitness values received; "
            f"{'identical to' if ok else 'DIFFERENT from'} the optimizer side's own",
            flush=True,
        )
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
