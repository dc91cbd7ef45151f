"""Which evaluators are alive, from their heartbeats, with the time passed in.

An evaluator announces itself on /es/evaluator_status every second or so (and implicitly by
asking for work). One silent for longer than the heartbeat timeout counts as gone: its leases
are re-issued and the post-evaluation stops waiting for it.
"""

from __future__ import annotations

from typing import Any

#: Most evaluators remembered: past this, those silent longest are forgotten (a node inventing
#: a new id per heartbeat must not grow the table, and every scan of it, without bound).
MAX_EVALUATORS = 4096


def remember(table: dict, key: Any, value: Any, capacity: int) -> int:
    """Put ``key`` last in ``table`` (insertion order = recency) and forget the oldest keys
    beyond ``capacity``; how many were forgotten."""
    table.pop(key, None)
    table[key] = value
    forgotten = 0
    while len(table) > capacity:
        del table[next(iter(table))]
        forgotten += 1
    return forgotten


class EvaluatorRegistry:
    """Last heartbeat and families of every evaluator heard of."""

    def __init__(self, heartbeat_timeout_s: float, capacity: int = MAX_EVALUATORS) -> None:
        self.timeout_s = heartbeat_timeout_s
        self.capacity = capacity
        self.forgotten = 0
        self._last: dict[str, tuple[float, tuple[str, ...]]] = {}

    def heard(self, evaluator_id: str, families: list[str] | tuple[str, ...], now: float) -> None:
        """``evaluator_id`` (serving ``families``) was heard from at ``now``."""
        # the dict stays in hearing order: those forgotten are those silent longest
        self.forgotten += remember(self._last, evaluator_id, (now, tuple(families)),
                                   self.capacity)

    def known(self, evaluator_id: str) -> bool:
        return evaluator_id in self._last

    def is_alive(self, evaluator_id: str, now: float) -> bool:
        """Whether ``evaluator_id`` was heard of within the timeout."""
        last = self._last.get(evaluator_id)
        return last is not None and last[0] >= now - self.timeout_s

    def heard_since(self, horizon: float) -> set[str]:
        """Evaluators heard of at ``horizon`` or later."""
        return {e for e, (seen, _) in self._last.items() if seen >= horizon}

    @property
    def seen(self) -> set[str]:
        """Every evaluator ever heard of, alive or not."""
        return set(self._last)

    def alive(self, now: float, family: str | None = None) -> list[str]:
        """Evaluators heard of within the timeout (serving ``family``, if given), sorted."""
        horizon = now - self.timeout_s
        return sorted(e for e, (seen, families) in self._last.items()
                      if seen >= horizon and (family is None or family in families))

    def dead(self, now: float) -> set[str]:
        """Evaluators silent for longer than the timeout."""
        horizon = now - self.timeout_s
        return {e for e, (seen, _) in self._last.items() if seen < horizon}
