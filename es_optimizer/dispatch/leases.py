"""Which candidate ids are handed out to whom, and until when.

Pull-based: an evaluator asks for work and gets a lease of ids with a deadline. An expired
lease (slow or dead evaluator) puts its ids back in the pool, so a lost evaluator costs time,
never a generation. Times are passed in, never read here, so the logic is testable.

Lease ids are random 63-bit numbers, not a counter: a node that did not receive a lease
cannot guess one to submit forged results under it. Every lease granted in the generation
is remembered, so the results of a lease that expired while its evaluator worked are still
admitted (from that evaluator, for those ids) when they arrive first.

A lease's deadline is ``lease_timeout_s`` plus twice the time its evaluator is expected to
need for it (:class:`LeasePace`, from its earlier results). A fixed timeout shorter than the
lease itself would re-issue ids their holder is still evaluating: the first evaluator to
finish takes the other's ids again and the generation waits for that duplicate
(docs/scaling.md, "Lease deadlines follow the evaluator's pace").
"""

from __future__ import annotations

import math
import secrets
from dataclasses import dataclass

from es_optimizer.dispatch.evaluators import MAX_EVALUATORS, remember

#: A lease outlives the timeout by at most this many timeouts, whatever pace its evaluator
#: claims (a hostile one could otherwise hold ids for ever).
MAX_EXTENSION = 10.0


@dataclass
class Lease:
    lease_id: int
    evaluator_id: str
    candidate_ids: list[int]
    deadline: float


class LeaseBook:
    """The ids of one generation that still need a result, and the open leases on them."""

    def __init__(self, candidate_ids: list[int], timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.pending: set[int] = set(candidate_ids)  # no result yet
        self.free: list[int] = sorted(candidate_ids)  # no result and not leased
        self.leases: dict[int, Lease] = {}  # open
        self.granted: dict[int, Lease] = {}  # every lease of the generation, open or not

    def expire(self, now: float, dead_evaluators: set[str] = frozenset()) -> list[Lease]:
        """Return to the pool the ids of leases past their deadline or held by the dead."""
        gone = [lease for lease in self.leases.values()
                if lease.deadline <= now or lease.evaluator_id in dead_evaluators]
        for lease in gone:
            del self.leases[lease.lease_id]
            self.free.extend(c for c in lease.candidate_ids if c in self.pending)
        self.free = sorted(set(self.free))
        return gone

    def release(self, lease_id: int) -> None:
        """Give a lease's ids back to the pool now (its results were rejected)."""
        lease = self.leases.pop(lease_id, None)
        if lease is not None:
            self.free = sorted(set(self.free) | (set(lease.candidate_ids) & self.pending))

    def release_holder(self, evaluator_id: str) -> list[Lease]:
        """Release every lease of ``evaluator_id``: it asks for work, so it is not working on
        them (evaluators take one lease at a time) — its earlier answer was lost."""
        held = [lease for lease in self.leases.values() if lease.evaluator_id == evaluator_id]
        for lease in held:
            self.release(lease.lease_id)
        return held

    def grant(self, evaluator_id: str, capacity: int, alive: int, now: float,
              seconds_per_id: float = 0.0) -> Lease | None:
        """Lease up to ``capacity`` ids, sharing the generation fairly among ``alive``
        evaluators (ceil(total / alive)), lowest ids first, until the timeout plus twice the
        time they take at ``seconds_per_id`` (the evaluator's pace; at most
        :data:`MAX_EXTENSION` timeouts more). None when nothing is free."""
        if not self.free:
            return None
        share = math.ceil((len(self.pending)) / max(1, alive))
        take = self.free[: max(1, min(capacity, share))]
        self.free = self.free[len(take):]
        expected = 2.0 * max(0.0, seconds_per_id) * len(take)
        deadline = now + self.timeout_s + min(expected, MAX_EXTENSION * self.timeout_s)
        lease = Lease(self._new_id(), evaluator_id, take, deadline)
        self.leases[lease.lease_id] = self.granted[lease.lease_id] = lease
        return lease

    def _new_id(self) -> int:
        while True:
            lease_id = secrets.randbits(63)
            if lease_id and lease_id not in self.granted:
                return lease_id

    def holders(self) -> set[str]:
        """The evaluators holding an open lease (busy with this generation)."""
        return {lease.evaluator_id for lease in self.leases.values()}

    def complete(self, lease_id: int, candidate_ids: list[int]) -> list[int]:
        """Mark results in; return the ids that were still pending (the others are duplicates)."""
        self.leases.pop(lease_id, None)
        fresh = [c for c in candidate_ids if c in self.pending]
        self.pending.difference_update(fresh)
        self.free = [c for c in self.free if c in self.pending]
        return fresh


class LeasePace:
    """Seconds per candidate id of each evaluator, from its last accepted results: how long
    its next lease will take. Bounded like the evaluator registry."""

    def __init__(self, capacity: int = MAX_EVALUATORS) -> None:
        self.capacity = capacity
        self._seconds: dict[str, float] = {}

    def observe(self, evaluator_id: str, ids: int, seconds: float) -> None:
        if ids > 0 and math.isfinite(seconds) and seconds >= 0.0:
            remember(self._seconds, evaluator_id, seconds / ids, self.capacity)

    def seconds_per_id(self, evaluator_id: str) -> float:
        """0 for an evaluator not measured yet (its lease gets the plain timeout)."""
        return self._seconds.get(evaluator_id, 0.0)
