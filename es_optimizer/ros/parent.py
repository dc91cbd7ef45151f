"""A node started by es-evolve or es-experiment stops when they are gone, however they ended.

Their children get SIGINT from the kernel when the parent dies (PR_SET_PDEATHSIG, set in
``es_optimizer.evolve_cli``), but a signal that lands while the child is still starting —
before rclpy or the node has a handler that acts on it — can be lost: CI saw a SIGKILLed
study leave a run's recorder and optimizer running, the optimizer "waiting for evaluators"
for ever. So the launcher also names itself in ``ES_STOP_WITH_PARENT`` and every es node,
from :func:`es_optimizer.ros.dds.init` on, watches its parent: once it is another process (the
launcher died and the child was re-parented), the node sends itself SIGINT — the stop it
handles as Ctrl-C — and again every few seconds until it has stopped. A node started by hand
has no such variable and is left alone.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Mapping

VARIABLE = "ES_STOP_WITH_PARENT"
#: How often the parent is looked at, and the wait before a stop is asked for again.
POLL_S, REPEAT_S = 0.5, 5.0


_watching: list[threading.Thread] = []  # one watcher a process, however often init is called


def follow(environ: Mapping[str, str] = os.environ) -> threading.Thread | None:
    """Start watching the launcher ``ES_STOP_WITH_PARENT`` names (None: none named)."""
    text = environ.get(VARIABLE, "")
    if not text.isdigit():
        return None
    if not _watching:
        _watching.append(threading.Thread(target=_watch, args=(int(text),),
                                          name="es-parent-watch", daemon=True))
        _watching[0].start()
    return _watching[0]


def _watch(parent: int) -> None:
    stop = threading.Event()
    while not stop.wait(POLL_S):
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGINT)
            stop.wait(REPEAT_S)
