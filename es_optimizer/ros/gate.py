"""The checks every message that reaches the optimizer passes first, in one place.

Anything on the DDS domain may call the run's services or publish heartbeats, so before a
message is served the gate checks its signature (:mod:`es_optimizer.ros.signing`; a no-op
without a shared secret), that a request on an evaluator's lane (:mod:`es_optimizer.ros.lanes`)
names that evaluator, that the sender does not ask for work too often
(:mod:`es_optimizer.dispatch.rate_limit`), and that a re-sent work request gets the answer its first
copy got (:mod:`es_optimizer.dispatch.replies`) instead of being served twice. Refusals are logged
once per sender and reason (:mod:`es_optimizer.ros.refusals`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from es_interfaces.srv import RequestWork
from es_optimizer.dispatch.rate_limit import RateLimit
from es_optimizer.dispatch.replies import Answered
from es_optimizer.ros.refusals import Refusals
from es_optimizer.ros.signing import Signer


def wrong_lane(req: Any, lane: str | None) -> str:
    """Why a request on ``lane`` (its owner's id; None: the run-wide service) is refused: it
    names another evaluator. Empty when it is fine."""
    if lane is None or req.evaluator_id == lane:
        return ""
    return f"sent on the lane of {lane}"


class RequestGate:
    """Signature, lane ownership, rate limit and replayed requests (see the module doc)."""

    def __init__(self, signer: Signer, warn: Callable[[str], None]) -> None:
        self.signer, self.warn = signer, warn
        self.refusals = Refusals()
        self.rate = RateLimit()
        self.answered = Answered()

    def refuse(self, what: str, sender: str, reason: str) -> None:
        line = self.refusals.note(what, sender, reason)
        if line:
            self.warn(line)

    def work_request(self, req: Any, resp: Any, lane: str | None, now: float,
                     serve: Callable[[Any, Any, str | None, float], Any]) -> Any:
        """``serve(req, resp, lane, now)``'s signed answer, or a signed "wait" with the reason
        of a refusal, or the answer already given to this very request."""
        unauthentic = self.signer.check(req) or wrong_lane(req, lane)
        if unauthentic or not self.rate.allow(req.evaluator_id, now):
            reason = unauthentic or "too many requests (over 50 a second)"
            self.refuse("a work request", req.evaluator_id, reason)
            resp.status = RequestWork.Response.STATUS_WAIT
            resp.reason = f"request refused: {reason}"
            return self.signer.sign(resp, req.nonce)
        again = self.answered.get(req.evaluator_id, req.nonce)
        if again is not None:  # a re-sent request: its first answer was late, not lost
            return again
        resp = serve(req, resp, lane, now)
        return self.answered.keep(req.evaluator_id, req.nonce, self.signer.sign(resp, req.nonce))

    def results(self, req: Any, resp: Any, lane: str | None,
                serve: Callable[[Any, Any], Any]) -> Any:
        """``serve(req, resp)``'s answer, or a refusal with its reason."""
        unauthentic = self.signer.check(req) or wrong_lane(req, lane)
        if unauthentic:
            self.refuse("results", req.evaluator_id, unauthentic)
            resp.accepted, resp.reason = False, f"results refused: {unauthentic}"
            return resp
        return serve(req, resp)

    def heartbeat(self, msg: Any) -> bool:
        """Whether an EvaluatorStatus may be believed."""
        unauthentic = self.signer.check(msg)
        if unauthentic:
            self.refuse("a heartbeat", msg.evaluator_id, unauthentic)
        return not unauthentic

    def acknowledgement(self, msg: Any) -> bool:
        """Whether a recorder's acknowledgement may be believed (a forged one would release the
        first generation before the bag has it, and drop kept generations from the outbox)."""
        unauthentic = self.signer.check(msg)
        if unauthentic:
            self.refuse("a recorder acknowledgement", msg.run_id, unauthentic)
        return not unauthentic

    def evaluation(self, response: Any, nonce: int, evaluator: str) -> bool:
        """Whether an ~/evaluate answer to the request of ``nonce`` is authentic."""
        unauthentic = self.signer.check(response, nonce)
        if unauthentic:
            self.refuse("an evaluation", evaluator, unauthentic)
        return not unauthentic

    def sign(self, msg: Any, nonce: int = 0) -> Any:
        return self.signer.sign(msg, nonce)
