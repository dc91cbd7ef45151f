"""A process that runs one optimizer node after another: es-experiment ``--in-process``'s worker.

A composed run (``evaluate_in_process``, ``record_in_process``) is one process, and most of
that process's start-up is the same for every run of a study: the imports (~1 s), the task's
compiled kernels loaded from their cache (~0.6 s for the double pole), rclpy's context and its
DDS participant. Against a 2e7-step double-pole run (~12 s of one core) that is a sixth of
the study. A run host pays it once: es-experiment keeps one host per core and hands each the
next run when it is free.

The protocol is one JSON object per line on stdin, ``{"ros_args": [...], "log": path}``: the
run's ROS arguments (``--params-file`` and ``-p`` overrides, what ``python -m
es_optimizer.optimizer_node --ros-args`` would get) and the file its output goes to (the
host's stdout and stderr are pointed at it for the run). For each, the host runs the node as
the optimizer's own ``main`` does (:func:`es_optimizer.optimizer_node.run_optimizer`, with the
same exit codes) and writes the exit code as one line to the file descriptor named by
``ES_RUN_HOST_REPORT_FD``. A stop signal stops the run in progress (130, as an optimizer
process) and then the host; end of input ends it. What one run leaves in the process — the
noise tables, the compiled kernels, the task cache — is what every run computes the same way
from its seeds, so a run's results do not depend on the runs before it in its host
(``tests/system/test_experiment.py`` compares them with runs made alone).
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any

import rclpy

from es_optimizer.optimizer_node import run_optimizer
from es_optimizer.ros import dds
from es_optimizer.study.run_hosts import REPORT_FD_ENV


def read_job(line: str) -> tuple[list[str], str]:
    """(ROS arguments, log path) of one line of input; ValueError naming what is wrong."""
    try:
        job: Any = json.loads(line)
    except json.JSONDecodeError as exc:
        raise ValueError(f"a job is one JSON object per line, got {line[:80]!r}: {exc}") from exc
    if not isinstance(job, dict) or set(job) != {"ros_args", "log"}:
        raise ValueError(f"a job has exactly the keys 'ros_args' and 'log', got {line[:80]!r}")
    args, log = job["ros_args"], job["log"]
    if not (isinstance(args, list) and all(isinstance(a, str) for a in args)
            and isinstance(log, str) and log):
        raise ValueError(f"'ros_args' must be a list of strings and 'log' a path, got "
                         f"{line[:80]!r}")
    return args, log


def point_output_at(log: str) -> None:
    """The process's stdout and stderr (rclpy's log lines, Python's prints) go to ``log``."""
    sys.stdout.flush()
    sys.stderr.flush()
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 1)
        os.dup2(fd, 2)
    finally:
        os.close(fd)


def main() -> int:
    try:
        report = os.fdopen(int(os.environ[REPORT_FD_ENV]), "w", buffering=1)
    except (KeyError, ValueError, OSError) as exc:
        print(f"run_host: {REPORT_FD_ENV} must name a file descriptor open for writing "
              f"({exc})", file=sys.stderr)
        return 2
    dds.init(args=["run_host"])
    try:
        for line in sys.stdin:
            try:
                ros_args, log = read_job(line)
            except ValueError as exc:
                print(f"run_host: {exc}", file=sys.stderr, flush=True)
                report.write("2\n")
                continue
            point_output_at(log)
            rc = run_optimizer(["--ros-args", *ros_args], shut_down=False)
            sys.stdout.flush()
            sys.stderr.flush()
            report.write(f"{rc}\n")
            if not rclpy.ok():  # a stop signal: rclpy's handler shut the context down
                break
    except KeyboardInterrupt:  # a stop signal between runs
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
