"""The last answer given to each evaluator's work request, to answer a re-sent one alike.

An evaluator re-sends a request that got no answer in time (``es_optimizer.ros.services``);
the same request arrives twice, with the same nonce. Handled as new, the second would release
the lease the first just granted (the rule for an evaluator that asks while holding a lease:
its answer was lost) and grant the same candidates again, so a late answer would become
duplicate work, plenty of it with many evaluators (docs/scaling.md). Bounded like the
evaluator registry.
"""

from __future__ import annotations

from typing import Any

from es_optimizer.dispatch.evaluators import MAX_EVALUATORS, remember


class Answered:
    """Per evaluator id: the nonce of its last request and the answer it was given."""

    def __init__(self, capacity: int = MAX_EVALUATORS) -> None:
        self.capacity = capacity
        self._last: dict[str, tuple[int, Any]] = {}

    def get(self, evaluator_id: str, nonce: int) -> Any:
        kept = self._last.get(evaluator_id)
        return kept[1] if kept is not None and kept[0] == nonce and nonce else None

    def keep(self, evaluator_id: str, nonce: int, response: Any) -> Any:
        remember(self._last, evaluator_id, (nonce, response), self.capacity)
        return response
