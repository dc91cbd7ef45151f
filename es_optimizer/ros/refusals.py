"""Which refused messages are worth a log line: a hostile or confused node may send thousands a
second, and one line per message would bury the log (and cost more than the refusal itself).

Each (kind, reason) is logged for its first few senders, once per sender; after that one line
says that further senders go unlogged. The counts stay available for summaries.
"""

from __future__ import annotations

from collections import Counter

SENDERS_LOGGED = 5


class Refusals:
    """Counts refusals and says which deserve a line."""

    def __init__(self, senders_logged: int = SENDERS_LOGGED) -> None:
        self.limit = senders_logged
        self.counts: Counter[tuple[str, str]] = Counter()
        self._senders: dict[tuple[str, str], set[str]] = {}

    def note(self, kind: str, sender: str, reason: str) -> str | None:
        """Count one refusal; the line to log, or None when it would be a repeat."""
        key = (kind, reason)
        self.counts[key] += 1
        senders = self._senders.setdefault(key, set())
        if sender in senders or len(senders) > self.limit:
            return None
        senders.add(sender)
        if len(senders) > self.limit:
            return (f"refused {kind} from more than {self.limit} senders ({reason}); "
                    f"further senders are not logged")
        return f"refused {kind} from {sender!r}: {reason} (repeats are not logged)"
