"""A bound on DDS start-up: a node whose participant is not made in time stops with one line.

Fast DDS makes a process's participant when its first node is created, and that can spin for
ever: a shared-memory port left half-made in /dev/shm by a process killed while it made it
(docs/toolchain.md, "Stale shared memory"). The spin is inside C++ and holds Python's GIL, so
no Python thread or signal handler of the stuck process ever runs. The bound is therefore kept
by a small watchdog *process*: it waits on a pipe that the node closes once its participant
exists, and if the pipe is still open after the bound, it prints what happened and what to do
and kills the node. :class:`BoundedNode` is the ``rclpy`` node every es node derives from.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

from rclpy.node import Node

#: Environment variable: seconds a node's DDS start-up may take (default :data:`DEFAULT_S`).
VARIABLE = "ES_DDS_STARTUP_S"
#: Participant creation takes ~0.3 s here and a few seconds on a loaded machine.
DEFAULT_S = 60.0

_WATCHDOG = """
import os, select, signal, sys
fd, parent, seconds, message = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
if not select.select([fd], [], [], seconds)[0]:
    os.write(2, message.encode() + b"\\n")
    os.kill(parent, signal.SIGKILL)
"""


def bound_s(environ: Mapping[str, str] = os.environ) -> float:
    """The start-up bound in seconds from :data:`VARIABLE`; a bad value is an error naming it."""
    text = environ.get(VARIABLE, "")
    if not text:
        return DEFAULT_S
    try:
        seconds = float(text)
    except ValueError:
        seconds = float("nan")
    if not 0 < seconds < float("inf"):
        raise ValueError(f"{VARIABLE}={text!r} is not a number of seconds > 0")
    return seconds


def stuck_message(program: str, seconds: float) -> str:
    """The one line a node stuck in DDS start-up ends with: the cause and the cure."""
    return (f"{program}: DDS start-up did not finish within {seconds:g} s; the usual cause is a "
            f"stale Fast DDS shared-memory file in /dev/shm left by a killed process: run "
            f"`python -m es_optimizer.ros.shm` to remove the unused ones (es-evolve and "
            f"es-experiment do it before they start), or set FASTDDS_BUILTIN_TRANSPORTS=UDPv4 "
            f"to keep DDS off shared memory; {VARIABLE} sets the bound")


@contextmanager
def bounded(program: str, seconds: float | None = None) -> Iterator[None]:
    """Kill this process with :func:`stuck_message` if the block takes over ``seconds``."""
    seconds = bound_s() if seconds is None else seconds
    read_end, write_end = os.pipe()
    watchdog = subprocess.Popen(
        [sys.executable, "-S", "-c", _WATCHDOG, str(read_end), str(os.getpid()), str(seconds),
         stuck_message(program, seconds)],
        pass_fds=(read_end,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    os.close(read_end)
    try:
        yield
    finally:
        os.close(write_end)  # end of file: the watchdog exits
        watchdog.wait()


class BoundedNode(Node):
    """An ``rclpy`` node whose creation (the process's DDS participant, for its first node) is
    bounded by :func:`bounded`."""

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        with bounded(node_name):
            super().__init__(node_name, **kwargs)
