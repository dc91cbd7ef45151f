"""``es_optimizer.ros.spinning``: what the nodes' mains take for a stop signal, and which
executor spins them."""

from __future__ import annotations

import pytest
from rclpy.executors import ExternalShutdownException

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
    assert spinning.executor_kind({}) == "single"
    assert spinning.executor_kind({"ES_EXECUTOR": "events"}) == "events"
    with pytest.raises(ValueError, match=r"ES_EXECUTOR='Events' is not an executor: expected "
                                         r"one of single, events"):
        spinning.executor_kind({"ES_EXECUTOR": "Events"})
