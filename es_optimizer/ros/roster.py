"""The evaluators one optimizer hears from: who is alive, and who has a lane of its own.

Every request and every turn of the node's loop asks who is alive; the answer is read from
the registry (:class:`~es_optimizer.dispatch.evaluators.EvaluatorRegistry`, a scan) at most every
:data:`ALIVE_EVERY_S`. Lanes (:mod:`es_optimizer.ros.lanes`) open on an evaluator's first
request on the run-wide services or on a heartbeat naming this run as its last, and close
after :data:`LANE_KEPT_TIMEOUTS` heartbeat timeouts of silence — closed from the node's loop
between callbacks (:meth:`Roster.close_silent_lanes`), never inside one: a lane closed while
it serves a request cannot send its reply (rclpy raises InvalidHandle out of the spin). That
happened to two full-budget study runs resumed from a pause of their process group: the first
callback after the pause was an evaluator's queued request on its lane, which found the
evaluator silent for minutes (its queued heartbeats not yet read) and closed its lane.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from es_optimizer.dispatch.evaluators import EvaluatorRegistry
from es_optimizer.ros.lanes import Lanes

#: How stale the list of evaluators alive may be (heartbeats come about once a second).
ALIVE_EVERY_S = 0.05
#: Heartbeat timeouts an evaluator may be silent before its lane closes. An evaluator on a
#: closed lane waits out its call's timeout (30 s) before it goes back to the run-wide pair,
#: so a slow machine's late heartbeats must not close it; a dead one's lane costs only two
#: services in the wait set meanwhile.
LANE_KEPT_TIMEOUTS = 10


class Roster:
    """The registry of one run's evaluators, its list of those alive, and their lanes."""

    def __init__(self, lanes: Lanes, run_id: str, family: str, heartbeat_timeout_s: float,
                 warn: Callable[[str], None]) -> None:
        self.registry = EvaluatorRegistry(heartbeat_timeout_s)
        self.lanes, self.run_id, self.family, self.warn = lanes, run_id, family, warn
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self._alive: list[str] = []
        self._alive_at = self._lanes_at = -float("inf")

    def alive(self) -> list[str]:
        """The evaluators of the run's family alive (at most :data:`ALIVE_EVERY_S` old)."""
        now = time.monotonic()
        if now - self._alive_at > ALIVE_EVERY_S:
            self._alive, self._alive_at = self.registry.alive(now, self.family), now
        return self._alive

    def close_silent_lanes(self, now: float) -> None:
        """Close the lanes of evaluators silent for :data:`LANE_KEPT_TIMEOUTS` heartbeat
        timeouts (at most every :data:`ALIVE_EVERY_S`: the registry is scanned). Only between
        callbacks (see the module doc)."""
        if now - self._lanes_at > ALIVE_EVERY_S:
            self._lanes_at = now
            self.lanes.keep_only(self.registry.heard_since(
                now - LANE_KEPT_TIMEOUTS * self.heartbeat_timeout_s))

    def heartbeat(self, evaluator_id: str, families: list[str], last_run_id: str,
                  now: float) -> None:
        """A heartbeat of ``evaluator_id``, which last worked for run ``last_run_id``: if that
        is this run, it calls its lane (this optimizer restarted, or the lane was lost)."""
        self.registry.heard(evaluator_id, families, now)
        if last_run_id == self.run_id and self.family in families:
            self.open_lane(evaluator_id)

    def first_request(self, evaluator_id: str, families: list[str], now: float) -> None:
        """A request from an evaluator not heard yet: alive from now on, before its beat."""
        self.registry.heard(evaluator_id, families, now)
        self._alive_at = -float("inf")

    def open_lane(self, evaluator_id: str) -> None:
        """Open ``evaluator_id``'s lane unless it is open (heartbeats of other runs' or of
        none open nothing, so ids made up in them cost no services)."""
        if not self.lanes.open(evaluator_id) and self.lanes.refused == 1:
            self.warn(f"{len(self.lanes)} evaluators have lanes of their own, the most one "
                      f"optimizer opens; the others share the run-wide services")
