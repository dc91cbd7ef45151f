"""A node whose DDS start-up does not finish within the bound stops with one line that names
the cause and the cure, instead of hanging (es_optimizer.ros.startup)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO, isolated_ros_env
from es_optimizer.ros import startup

HANG_HOLDING_THE_GIL = """
import ctypes
from es_optimizer.ros.startup import bounded
with bounded("probe", 1.0):
    ctypes.PyDLL(None).sleep(60)  # a C call that keeps the GIL, as Fast DDS's spin does
"""


def test_a_start_up_stuck_in_c_holding_the_gil_is_stopped_with_its_cause_and_cure():
    began = time.monotonic()
    result = subprocess.run([sys.executable, "-c", HANG_HOLDING_THE_GIL], cwd=REPO,
                            capture_output=True, text=True, timeout=30)
    assert time.monotonic() - began < 20
    assert result.returncode == -9
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("probe: DDS start-up did not finish within 1 s")
    assert "python -m es_optimizer.ros.shm" in lines[0]
    assert "FASTDDS_BUILTIN_TRANSPORTS=UDPv4" in lines[0]


def cmdline(pid: str) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:  # it ended meanwhile
        return ""


def test_a_quick_start_up_leaves_no_watchdog_behind():
    with startup.bounded("probe", 5.0):
        pass
    children = subprocess.run(["pgrep", "-P", str(os.getpid())],
                              capture_output=True, text=True).stdout.split()
    assert not [pid for pid in children if "DDS start-up did not finish" in cmdline(pid)]


@pytest.mark.parametrize("module", ["es_evaluators.cartpole_evaluator",
                                    "es_optimizer.recorder_node"])
def test_an_es_node_over_its_bound_stops_with_one_line(module):
    """A bound shorter than any participant takes to make: the node itself must stop."""
    env = {**isolated_ros_env(), startup.VARIABLE: "0.001"}
    result = subprocess.run([sys.executable, "-m", module], cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == -9, result.stdout + result.stderr
    assert "DDS start-up did not finish within 0.001 s" in result.stderr


@pytest.mark.parametrize("value", ["soon", "0", "-3", "inf", "nan"])
def test_a_bad_bound_names_the_variable_and_the_value(value):
    with pytest.raises(ValueError, match=f"{startup.VARIABLE}={value!r} is not a number"):
        startup.bound_s({startup.VARIABLE: value})
