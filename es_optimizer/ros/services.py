"""Service calls that wait by spinning the node, not by blocking on a future.

``spin_until_future_complete`` costs far more per call than a ``spin_once`` loop
(docs/toolchain.md), which matters when evaluators pull leases at a high rate.

A request or its response can be lost right after a client discovers a server: the client
sees the server's request reader before the server has matched the client's response reader
(rmw_fastrtps), so the first answer may go nowhere. Calls therefore wait a moment after a
client first sees its server, and re-send a request that got no answer in ``attempt_s``;
every es service is safe to call again (a repeated lease request releases the caller's
unanswered lease, a repeated result submission is dropped as a duplicate).
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.client import Client
from rclpy.node import Node

from es_optimizer.ros import spinning

#: Pause after a client first sees its server, so the server can match the response path.
SETTLE_S = 0.25


class ServiceUnavailableError(RuntimeError):
    """The server did not appear, or did not answer in time."""


_settled: set[int] = set()


def wait_ready(node: Node, client: Client, deadline: float) -> None:
    """Spin ``node`` until ``client``'s server is there (and, the first time, settled)."""
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            raise ServiceUnavailableError(f"service {client.srv_name} is not available")
        spinning.spin_once(node, timeout_sec=0.05)
    if id(client) not in _settled:
        settle_end = time.monotonic() + SETTLE_S
        while time.monotonic() < settle_end:
            spinning.spin_once(node, timeout_sec=0.05)
        _settled.add(id(client))


def forget(client: Client) -> None:
    """Drop ``client`` from the settled ones before it is destroyed (a later client may get
    its ``id``)."""
    _settled.discard(id(client))


def call(node: Node, client: Client, request: Any, timeout_s: float = 10.0,
         attempt_s: float | None = None) -> Any:
    """Send ``request`` and spin ``node`` until the response arrives or ``timeout_s`` passes,
    re-sending it every ``attempt_s`` seconds without an answer (default: never)."""
    deadline = time.monotonic() + timeout_s
    wait_ready(node, client, deadline)
    while True:
        future = client.call_async(request)
        attempt_end = min(deadline, time.monotonic() + (attempt_s or timeout_s))
        while not future.done() and time.monotonic() < attempt_end:
            spinning.spin_once(node, timeout_sec=min(max(attempt_end - time.monotonic(), 0), 0.05))
        if future.done():
            return future.result()
        client.remove_pending_request(future)
        if time.monotonic() >= deadline:
            raise ServiceUnavailableError(f"service {client.srv_name} did not answer in "
                                          f"{timeout_s} s")
