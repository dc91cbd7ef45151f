"""Shared fixtures: an isolated DDS domain per test, and helpers to run real processes."""

from __future__ import annotations

import itertools
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# Successive tests of one session get successive domains (no two alike within 200 tests); the
# random start keeps concurrent sessions on this machine apart.
_DOMAINS = itertools.count(random.SystemRandom().randrange(200))


def isolated_ros_env(**extra: str) -> dict[str, str]:
    """Environment for child processes on a private DDS domain, discovery on localhost only.

    A domain id of its own keeps tests (and concurrent test runs on this machine) from
    seeing each other's traffic; LOCALHOST keeps anything on the network out. UDP only, no
    shared memory: the fault tests SIGKILL nodes, and a participant killed while it made a
    Fast DDS shared-memory segment leaves it half-made in /dev/shm, where a later
    participant opening it spins forever (seen in CI: docs/toolchain.md, "Stale shared
    memory"). The benchmarks keep Fast DDS's default transports.
    """
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(1 + next(_DOMAINS) % 200)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


@pytest.fixture
def ros_env() -> dict[str, str]:
    return isolated_ros_env()


def python_process(args: list[str], env: dict[str, str], **kwargs) -> subprocess.Popen:
    """Start ``python <args>`` with the test interpreter, capturing text output."""
    return subprocess.Popen(
        [sys.executable, *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=kwargs.pop("cwd", REPO),
        **kwargs,
    )


def finish(proc: subprocess.Popen, timeout: float = 60.0) -> tuple[int, str]:
    """Wait for ``proc`` (killing it after ``timeout``) and return (returncode, output)."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return -9, out
    return proc.returncode, out


def ros_peer_path() -> str:
    """The test peer script (tests/peers/ros_peer.py) the DDS tests start as processes."""
    return str(REPO / "tests/peers/ros_peer.py")
