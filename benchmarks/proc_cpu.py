"""CPU time of a process from /proc, for the benchmarks that run nodes as processes.

The benchmarks print how much CPU the optimizer and the recorder need beside the evaluators
(on a machine without a core to spare that CPU comes out of the evaluators' time), so they
read it from the kernel instead of trusting a profiler's overhead-inflated figures.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np

HZ = os.sysconf("SC_CLK_TCK")


def read_stat(pid: int | str) -> tuple[int, float] | None:
    """(session id, user + system CPU seconds) of process ``pid``; None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    # after the command: state ppid pgrp session ... utime (14th field) stime (15th)
    return int(fields[3]), (int(fields[11]) + int(fields[12])) / HZ


class CpuTrace(threading.Thread):
    """(wall time, CPU seconds) of one process every ``period_s``, until it ends, so that the
    CPU spent between two moments of its run (e.g. two generations' stamps) can be read."""

    def __init__(self, pid: int, period_s: float = 0.1) -> None:
        super().__init__(daemon=True)
        self.pid, self.period_s = pid, period_s
        self.samples: list[tuple[float, float]] = []

    def run(self) -> None:
        while (stat := read_stat(self.pid)) is not None:
            self.samples.append((time.time(), stat[1]))
            time.sleep(self.period_s)

    def between(self, start: float, end: float) -> float:
        """CPU seconds the process spent from wall time ``start`` to ``end`` (interpolated
        between samples)."""
        if not self.samples:
            return float("nan")
        times, cpu = np.array(self.samples).T
        return float(np.interp(end, times, cpu) - np.interp(start, times, cpu))
