"""The run's request_work and submit_results services, once a request has passed the gate
(:class:`~es_optimizer.ros.gate.RequestGate`).

A work request gets a lease of the generation being evaluated (or why not: wait, done, wrong
family), by the rules of :func:`es_optimizer.dispatch.generation.offer_work`; results get the
driver's verdict (:meth:`es_optimizer.dispatch.driver.RunDriver.admit`). Both answer on the
run-wide pair and on every lane alike.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from es_interfaces.srv import RequestWork
from es_optimizer.dispatch.driver import RunDriver
from es_optimizer.dispatch.generation import offer_work
from es_optimizer.dispatch.leases import LeasePace
from es_optimizer.ros import convert
from es_optimizer.ros.refusals import Refusals
from es_optimizer.ros.roster import Roster
from es_optimizer.run.config import RunConfig

_STATUS = {"work": RequestWork.Response.STATUS_WORK, "wait": RequestWork.Response.STATUS_WAIT,
           "done": RequestWork.Response.STATUS_DONE,
           "wrong_family": RequestWork.Response.STATUS_WRONG_FAMILY}


class LeaseService:
    """Answers work requests and result submissions of one run (see the module doc)."""

    def __init__(self, config: RunConfig, driver: RunDriver, roster: Roster,
                 refusals: Refusals, info: Callable[[str], None],
                 warn: Callable[[str], None]) -> None:
        self.config, self.driver, self.roster = config, driver, roster
        self.refusals, self.info, self.warn = refusals, info, warn
        self.pace = LeasePace()
        self.finished = False  # the run is over: evaluators are told "done"

    def request_work(self, req: Any, resp: Any, lane: str | None, now: float) -> Any:
        """Fill ``resp`` with the offer for ``req`` (``lane``: the lane it came on, or None)."""
        config, current, evaluator_id = self.config, self.driver.current, req.evaluator_id
        registry = self.roster.registry
        if current is not None and not registry.known(evaluator_id):
            self.roster.first_request(evaluator_id, list(req.families), now)
        if (lane is None and config.family in req.families
                and registry.is_alive(evaluator_id, now)):
            self.roster.open_lane(evaluator_id)
        offer, lost = offer_work(config.run_id, config.family, config.task, self.finished,
                                 current, evaluator_id, list(req.families), req.capacity,
                                 len(self.roster.alive()), now,
                                 self.pace.seconds_per_id(evaluator_id))
        if lost:  # logged once per evaluator: a flood of requests must not flood the log
            line = self.refusals.note("a held lease", evaluator_id, "it asked for work while "
                                      "holding one (its reply was lost?); re-issued")
            if line:
                self.info(line)
        resp.run_id, resp.status, resp.reason = config.run_id, _STATUS[offer.status], \
            offer.reason
        if offer.lease is not None:
            resp.generation, resp.lease_id = offer.generation, offer.lease.lease_id
            resp.candidate_ids = offer.lease.candidate_ids
            resp.lease_timeout_s = config.lease_timeout_s
        return resp

    def submit_results(self, req: Any, resp: Any) -> Any:
        """Fill ``resp`` with the verdict on the results of ``req``."""
        verdict = self.driver.admit(convert.submission(req))
        resp.accepted, resp.reason = verdict.accepted, verdict.reason
        if verdict.accepted:
            self.pace.observe(req.evaluator_id, len(req.candidate_ids), req.eval_seconds)
        else:
            self.warn(f"rejected results from {req.evaluator_id} (generation "
                      f"{req.generation}, lease {req.lease_id}): {verdict.reason}")
        return resp
