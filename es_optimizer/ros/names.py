"""The names of the es graph: shared topics, and each run's own services.

Runs on one DDS domain share one evaluator pool. The topics are shared and every message on
them carries its run id (evaluators keep the latest Generation *per run*; a recorder keeps only
its run's messages); the two services that hand out and take back work are the run's own, under
``/es/run/<token>/``, so two optimizers never answer each other's evaluators. The token is the
run id made a valid ROS name, with a short hash that keeps ``a-b`` and ``a_b`` apart.

Every name is relative, so it resolves under the node's namespace: ``-r __ns:=/lab_a`` on the
optimizer, its evaluators and its recorder gives them ``/lab_a/es/...`` and keeps them apart
from the nodes of another namespace on the same domain (in the root namespace the names are
the ``/es/...`` of the bags). The evaluator's ``~/evaluate`` is private to it.

The two run services also come once per evaluator, in its own *lane*
``/es/run/<token>/lane/<evaluator token>/``: rmw_fastrtps sends every reply of a service to
every client of it (each client drops the others'), so with N evaluators on one pair of
services every evaluator process reads N times the replies it needs, and the pool's total
grows as N squared. A lane has one client. The run-wide pair stays for an evaluator's first
request, which opens its lane (``es_optimizer.ros.lanes``); docs/scaling.md has the
measurements.
"""

from __future__ import annotations

import hashlib
import re

GENERATION = "es/generation"
STATS = "es/stats"
BEST = "es/best"
FINAL_TEST = "es/final_test"
EVALUATOR_STATUS = "es/evaluator_status"


#: Characters of an evaluator id kept readable in its lane's token (DDS limits a topic name
#: to 255 characters, and a lane's names hold the run's token, the evaluator's and a suffix).
EVALUATOR_TOKEN_CHARS = 48


def _token(prefix: str, text: str, keep: int | None = None) -> str:
    """``text`` as one token of a ROS name (letters, digits, underscores; not digit-first),
    with a short hash that keeps ``a-b`` and ``a_b`` apart."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:8]
    return f"{prefix}_{re.sub(r'[^A-Za-z0-9]', '_', text[:keep])}_{digest}"


def run_token(run_id: str) -> str:
    return _token("r", run_id)


def lane(run_id: str, evaluator_id: str) -> str:
    """The namespace of evaluator ``evaluator_id``'s own pair of run ``run_id``'s services."""
    return (f"es/run/{run_token(run_id)}/lane/"
            f"{_token('e', evaluator_id.lstrip('/'), EVALUATOR_TOKEN_CHARS)}")


def _services_of(run_id: str, evaluator_id: str | None) -> str:
    return f"es/run/{run_token(run_id)}" if evaluator_id is None else lane(run_id, evaluator_id)


def request_work_service(run_id: str, evaluator_id: str | None = None) -> str:
    """The run-wide service, or (given ``evaluator_id``) that evaluator's lane's."""
    return f"{_services_of(run_id, evaluator_id)}/request_work"


def submit_results_service(run_id: str, evaluator_id: str | None = None) -> str:
    """The run-wide service, or (given ``evaluator_id``) that evaluator's lane's."""
    return f"{_services_of(run_id, evaluator_id)}/submit_results"


def recorded_topic(run_id: str) -> str:
    """Where the run's recorder acknowledges each Generation it has written (its number)."""
    return f"es/run/{run_token(run_id)}/recorded"
