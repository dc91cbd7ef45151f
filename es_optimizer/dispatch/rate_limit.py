"""How often one evaluator may ask for work before it is told to wait without a lease.

A real evaluator asks after each lease and, when there is nothing to do, every ``wait_s``
(1 s) or when a new generation arrives: a few requests a second. A node asking a thousand
times a second would otherwise spend the optimizer's one thread on lease bookkeeping (each
request releases and re-grants the leases it holds). A token bucket per evaluator id answers
the excess with "wait" before any of that; the table of buckets is bounded like the evaluator
registry.
"""

from __future__ import annotations

from collections import OrderedDict

MAX_SENDERS = 4096


class RateLimit:
    """Token buckets: ``rate`` requests a second per sender, bursts of ``burst``."""

    def __init__(self, rate: float = 50.0, burst: float = 100.0,
                 max_senders: int = MAX_SENDERS) -> None:
        self.rate, self.burst, self.max_senders = rate, burst, max_senders
        self._buckets: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self.refused = 0

    def allow(self, sender: str, now: float) -> bool:
        """Whether ``sender`` may be served at ``now`` (seconds, monotonic)."""
        tokens, last = self._buckets.pop(sender, (self.burst, now))
        tokens = min(self.burst, tokens + (now - last) * self.rate)
        allowed = tokens >= 1.0
        self._buckets[sender] = (tokens - 1.0 if allowed else tokens, now)
        while len(self._buckets) > self.max_senders:
            self._buckets.popitem(last=False)
        self.refused += not allowed
        return allowed
