"""``es_optimizer.ros.spinning``: what the nodes' mains take for a stop signal, which executor
spins them, and that their teardown cannot hang."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import rclpy
from rclpy._rclpy_pybind11 import InvalidHandle, RCLError
from rclpy.executors import ExternalShutdownException

from conftest import REPO, isolated_ros_env
from es_optimizer.ros import spinning


def _raised(make):
    try:
        make()
    except BaseException as exc:  # whatever was raised
        return exc
    raise AssertionError("nothing was raised")


def _interrupted_inside_a_c_call():
    """The shape pybind11 gives a KeyboardInterrupt raised in Python code that C++ ran."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as exc:
        raise SystemError("service_take_request returned a result with an exception set") \
            from exc


def _error_while_handling_an_interrupt():
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt:
        raise SystemError("while stopping")  # noqa: B904 - its implicit context is the point


@pytest.mark.parametrize("make", [
    lambda: (_ for _ in ()).throw(KeyboardInterrupt),
    lambda: (_ for _ in ()).throw(ExternalShutdownException),
    _interrupted_inside_a_c_call,
    _error_while_handling_an_interrupt,
])
def test_a_signal_however_it_surfaces_is_a_stop(make):
    exc = _raised(make)
    assert isinstance(exc, spinning.STOP_EXCEPTIONS)
    assert spinning.stopped_by_signal(exc)


def test_a_system_error_of_its_own_is_no_stop():
    exc = _raised(lambda: (_ for _ in ()).throw(SystemError("a real bug")))
    assert isinstance(exc, spinning.STOP_EXCEPTIONS)
    assert not spinning.stopped_by_signal(exc)  # the mains re-raise it: a traceback, exit 1


def test_es_executor_picks_the_executor_and_names_a_bad_value():
    assert spinning.executor_kind({}) == "events"
    assert spinning.executor_kind({"ES_EXECUTOR": "single"}) == "single"
    with pytest.raises(ValueError, match=r"ES_EXECUTOR='Events' is not an executor: expected "
                                         r"one of events, single"):
        spinning.executor_kind({"ES_EXECUTOR": "Events"})


_HANGING_TEARDOWN = """
import time
import rclpy
from rclpy.node import Node
from es_optimizer.ros import spinning

class Stuck(Node):
    def destroy_node(self):  # what Fast DDS 2.14 sometimes does in rmw_destroy_node
        time.sleep(60)

rclpy.init()
spinning.tear_down(Stuck("stuck"), seconds=1.0)
print("tear_down returned")
"""


def test_a_teardown_that_hangs_ends_the_process_with_every_stack_printed():
    started = time.monotonic()
    result = subprocess.run([sys.executable, "-c", _HANGING_TEARDOWN], cwd=REPO,
                            env=isolated_ros_env(), capture_output=True, text=True, timeout=30)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "tear_down returned" not in result.stdout
    assert "Timeout" in result.stderr and "in destroy_node" in result.stderr, result.stderr
    assert time.monotonic() - started < 20  # the 60 s sleep was cut short


def test_a_teardown_that_returns_leaves_the_process_running():
    script = _HANGING_TEARDOWN.replace("time.sleep(60)", "super().destroy_node()")
    result = subprocess.run([sys.executable, "-c", script + "time.sleep(1.5)\n"], cwd=REPO,
                            env=isolated_ros_env(), capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "tear_down returned" in result.stdout and "Timeout" not in result.stderr


def test_an_rcl_error_is_a_stop_only_once_the_context_is_shut_down():
    """A SIGINT between the loop's ``rclpy.ok()`` and the wait set: the executor's RCLError
    "the given context is not valid" (CI, the controller on Ctrl-C) is a clean stop; the same
    error with the context up is a failure."""
    rclpy.init()
    try:
        assert not spinning.stopped_by_signal(RCLError("failed to create a client"))
    finally:
        rclpy.shutdown()
    exc = RCLError("failed to initialize wait set: the given context is not valid")
    assert isinstance(exc, spinning.STOP_EXCEPTIONS)
    assert spinning.stopped_by_signal(exc)


def test_an_invalid_handle_is_a_stop_only_once_the_context_is_shut_down():
    """A service callback answering after the shutdown began: rclpy's ``send_response`` finds
    the service being destroyed (a study's optimizer, stopped mid-run, exited 1 on it)."""
    message = "cannot use Destroyable because destruction was requested"
    rclpy.init()
    try:
        assert not spinning.stopped_by_signal(InvalidHandle(message))
    finally:
        rclpy.shutdown()
    exc = InvalidHandle(message)
    assert isinstance(exc, spinning.STOP_EXCEPTIONS)
    assert spinning.stopped_by_signal(exc)
