"""Service calls that wait by spinning the node, not by blocking on a future.

``spin_until_future_complete`` added ~7 ms per call here against ~0.5 ms for a ``spin_once``
loop (TOOLCHAIN.md), which matters when evaluators pull leases at a high rate.
"""

from __future__ import annotations

import time
from typing import Any

import rclpy
from rclpy.client import Client
from rclpy.node import Node


class ServiceUnavailableError(RuntimeError):
    """The server did not appear, or did not answer in time."""


def call(node: Node, client: Client, request: Any, timeout_s: float = 10.0) -> Any:
    """Send ``request`` and spin ``node`` until the response arrives or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            raise ServiceUnavailableError(f"service {client.srv_name} is not available")
        rclpy.spin_once(node, timeout_sec=0.05)
    future = client.call_async(request)
    while not future.done():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            client.remove_pending_request(future)
            raise ServiceUnavailableError(
                f"service {client.srv_name} did not answer in {timeout_s} s"
            )
        rclpy.spin_once(node, timeout_sec=min(remaining, 0.05))
    return future.result()
