"""A test peer without the shared secret that impersonates a run's recorder: it publishes
acknowledgements, with a made-up signature, that the first generations are on disk (which
would release the first generation before any bag has it), for the seconds given."""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.node import Node

from es_interfaces.msg import RecorderAck
from es_optimizer.ros import names, spinning
from es_optimizer.ros.qos import LATCHED


def main() -> None:
    run_id, seconds = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = Node("ack_forger")
    publisher = node.create_publisher(RecorderAck, names.recorded_topic(run_id), LATCHED)
    end = time.monotonic() + seconds
    generation = 0
    while time.monotonic() < end:
        publisher.publish(RecorderAck(run_id=run_id, generation=generation,
                                      completed=generation, signature=b"\x01" * 32))
        generation += 1
        spinning.spin_until(node, 0.1, lambda: False)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
