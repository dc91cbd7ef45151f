"""Each evaluator's own pair of the run's services: its *lane* (``names.lane``).

rmw_fastrtps answers a service call by publishing the reply on the service's one reply topic,
which every client of the service reads; each client takes every reply and drops those that
are not its own. With N evaluators on one pair of services, every lease and every result
acknowledgement reaches all N, so the pool reads N² replies where N would do (docs/scaling.md,
"Lanes"). A lane's services have one client, its evaluator.

The optimizer opens an evaluator's lane when the evaluator, alive, asks for work on the
run-wide pair, or heartbeats that it last worked for this run (a restarted optimizer: its
evaluators call their lanes); made-up ids in other heartbeats open none. It closes a lane when
its evaluator has long been silent. The evaluator moves to its lane as soon as it sees it and
drops its clients of the run-wide pair, which stays for first contact and for evaluators
beyond :data:`MAX_LANES`. Both pairs are answered by the same callbacks, so a lane
changes who hears a reply, never what it says; the callbacks get the lane's owner as ``lane``
(None on the run-wide pair) and refuse a request on it in another evaluator's name.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from functools import partial
from typing import Any

from rclpy._rclpy_pybind11 import InvalidHandle
from rclpy.node import Node

from es_interfaces.srv import RequestWork, SubmitResults
from es_optimizer.ros import names, spinning
from es_optimizer.ros.qos import SERVICE

#: Most lanes one optimizer keeps open. Every lane is two services in the optimizer's wait
#: set, rebuilt on each spin; a flood of invented evaluator ids must not grow it without end
#: (the registry itself remembers up to 4,096). Evaluators beyond it use the run-wide pair.
MAX_LANES = 1024


class Lanes:
    """The open lanes of one run's optimizer node, by evaluator id."""

    def __init__(self, node: Node, run_id: str, on_request_work: Callable[..., Any],
                 on_submit_results: Callable[..., Any], capacity: int = MAX_LANES) -> None:
        self.node, self.run_id, self.capacity = node, run_id, capacity
        self._callbacks = (on_request_work, on_submit_results)
        self._open: dict[str, tuple[Any, Any]] = {}
        self.refused = 0  # lanes not opened because the cap was reached
        self.closed = 0  # lanes closed so far

    def __contains__(self, evaluator_id: str) -> bool:
        return evaluator_id in self._open

    def __len__(self) -> int:
        return len(self._open)

    def open(self, evaluator_id: str) -> bool:
        """Open ``evaluator_id``'s lane unless it is open; False when the cap refuses it."""
        if evaluator_id in self._open:
            return True
        if len(self._open) >= self.capacity:
            self.refused += 1
            return False
        on_request_work, on_submit_results = self._callbacks
        self._open[evaluator_id] = (
            self.node.create_service(
                RequestWork, names.request_work_service(self.run_id, evaluator_id),
                partial(on_request_work, lane=evaluator_id), qos_profile=SERVICE),
            self.node.create_service(
                SubmitResults, names.submit_results_service(self.run_id, evaluator_id),
                partial(on_submit_results, lane=evaluator_id), qos_profile=SERVICE))
        return True

    def keep_only(self, evaluator_ids: Collection[str]) -> None:
        """Close the lanes of every evaluator not in ``evaluator_ids``."""
        keep = set(evaluator_ids)
        for evaluator_id in [e for e in self._open if e not in keep]:
            for service in self._open.pop(evaluator_id):
                self.node.destroy_service(service)
            self.closed += 1

    def spin_once(self, timeout_sec: float, warn: Callable[[str], None]) -> None:
        """The node's :func:`~es_optimizer.ros.spinning.spin_once`, where a request that was
        queued on a lane closed since is dropped. The events executor keeps a ready request's
        event after its service is destroyed and still runs it: the reply then raises
        InvalidHandle out of the spin (a full-budget study run, resumed from a two-hour pause
        of its process group, closed its evaluators' lanes with their requests queued). The
        evaluator's call times out and it asks again on the run-wide pair."""
        try:
            spinning.spin_once(self.node, timeout_sec)
        except InvalidHandle:
            if not self.closed or not self.node.context.ok():  # a stop, or not a lane's
                raise
            warn("dropped a request that was queued on a lane closed since; its evaluator "
                 "asks again")
