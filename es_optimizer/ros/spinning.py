"""``spin_once`` that really waits.

``rclpy.spin_once(node, timeout_sec=t)`` adds the node to the global executor and removes it
again on every call; adding a node triggers the executor's guard condition, so the wait wakes
at once and a "wait up to 0.1 s" loop does not wait at all (an idle evaluator would send about
a thousand lease requests a second). Each node here gets one executor of its own, added once.

Which executor is chosen by ``ES_EXECUTOR`` in the environment, read when a node's executor is
made, so that one variable set for es-evolve reaches every process it starts:

- ``events`` (the default): rclpy's EventsExecutor (``rclpy.experimental``, C++, woken by the
  middleware's callbacks, no wait set). It is marked experimental upstream; here every system,
  fault, es-evolve, study and ROS test passes with it in every node, and it spends a fraction
  of the other's CPU: an optimizer serving 32 Humanoid evaluators 0.34 s a generation instead
  of 1.06 s (docs/scaling.md), one serving two double-pole evaluators 3.2 s of CPU in its loop
  over 80 generations instead of 8.3 s (profiled; docs/speed.md).
- ``single``: rclpy's SingleThreadedExecutor, the fallback. It rebuilds its wait set in Python
  on every wake, O(entities), which dominates an optimizer with many evaluators (an
  ~/evaluate client and two lane services each) and a double-pole run's short generations.
"""

from __future__ import annotations

import faulthandler
import os
import sys
import time
from collections.abc import Callable, Mapping

import rclpy
from rclpy._rclpy_pybind11 import InvalidHandle, RCLError
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from es_optimizer.ros import dds
from es_optimizer.run.parameters import ParameterError

#: What a stop signal can raise out of a spin. rclpy's SIGINT handler shuts the context down:
#: a wait then raises ExternalShutdownException, or, where the context went between the loop's
#: ``rclpy.ok()`` and the executor building its wait set, an RCLError ("the given context is
#: not valid", e.g. the controller on Ctrl-C). Python's handler raises KeyboardInterrupt
#: wherever the main thread is; when that is Python code that rclpy's C++ runs (a message
#: field's getter while a request is taken), pybind11 turns it into a SystemError caused by
#: the KeyboardInterrupt. A service callback that answers after the shutdown began finds its
#: service's handle being destroyed: InvalidHandle ("cannot use Destroyable because
#: destruction was requested"; a full-budget study's optimizer, stopped mid-run, exited 1 on it
#: and the study counted the run failed). Catch these, then ask ``stopped_by_signal`` whether
#: it was the signal.
STOP_EXCEPTIONS = (KeyboardInterrupt, ExternalShutdownException, SystemError, RCLError,
                   InvalidHandle)

#: Longest single wait of spin_until, so that a condition no callback signals (the graph: a
#: subscriber appearing) is still seen promptly.
POLL_S = 0.1


#: Longest a node's teardown (destroy_node, rclpy shutdown) may take before the process ends
#: anyway: a normal one takes well under a second; es-evolve gives its children 15 s to stop.
TEARDOWN_S = 5.0
#: More per endpoint the node holds: each one destroyed is announced to every participant, and
#: an optimizer serving 48 evaluators (three endpoints each) took over 5 s under load.
TEARDOWN_PER_ENDPOINT_S = 0.05

#: The values of ``ES_EXECUTOR``, the first the default.
EXECUTORS = ("events", "single")


def executor_kind(environ: Mapping[str, str] = os.environ) -> str:
    """The executor ``ES_EXECUTOR`` asks for; a value that is none of :data:`EXECUTORS` is a
    ParameterError naming it."""
    kind = environ.get("ES_EXECUTOR", EXECUTORS[0])
    if kind not in EXECUTORS:
        raise ParameterError(f"ES_EXECUTOR={kind!r} is not an executor: expected one of "
                             f"{', '.join(EXECUTORS)}")
    return kind


def executor_of(node: Node) -> Executor:
    """The node's own executor (created and joined on first use)."""
    executor = getattr(node, "_es_executor", None)
    if executor is None:
        if executor_kind() == "events":
            executor = EventsExecutor(context=node.context)
        else:
            executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        node._es_executor = executor
    return executor


def stopped_by_signal(exc: BaseException) -> bool:
    """Whether ``exc``, or an exception it was raised from or while handling, is a stop
    signal's (seen once in 16 runs: es-evolve's SIGINT landed in ``service_take_request``).
    An RCLError or InvalidHandle is one when rclpy's context is shut down: a failure of its
    own, with the context up, is re-raised by the mains."""
    seen: BaseException | None = exc
    while seen is not None:
        if isinstance(seen, (KeyboardInterrupt, ExternalShutdownException)):
            return True
        if isinstance(seen, (RCLError, InvalidHandle)) and not rclpy.ok():
            return True
        seen = seen.__cause__ or seen.__context__
    return False


def spin_once(node: Node, timeout_sec: float) -> None:
    """Run at most one ready callback of ``node``, waiting up to ``timeout_sec`` for one."""
    executor_of(node).spin_once(timeout_sec=timeout_sec)


def spin_until(node: Node, seconds: float, done: Callable[[], bool] = lambda: False) -> bool:
    """Process ``node``'s callbacks until ``done()`` or ``seconds`` pass; True if ``done()``.

    A single ``spin_once`` is no way to wait: it also returns after running any pending
    executor task (a finished service future leaves one behind), so an idle loop built on it
    fires requests at ~1 kHz.
    """
    end = time.monotonic() + seconds
    while not done():
        remaining = end - time.monotonic()
        if remaining <= 0:
            return False
        spin_once(node, min(remaining, POLL_S))
    return True


def endpoints(node: Node) -> int:
    """The publishers, subscriptions, services and clients ``node`` holds."""
    return sum(len(list(kind)) for kind in (node.publishers, node.subscriptions,
                                            node.services, node.clients))


def tear_down(node: Node | None, seconds: float | None = None,
              shut_down: bool = True) -> None:
    """Destroy ``node`` (if any) and shut rclpy down; if that takes over ``seconds`` (default
    :data:`TEARDOWN_S` and :data:`TEARDOWN_PER_ENDPOINT_S` for each of its endpoints), print
    every thread's stack on stderr and end the process with exit code 1.

    Fast DDS 2.14 can hang for ever while it destroys a participant: seen once in 25
    SIGKILLed es-evolve runs, the evaluator spun in ``DomainParticipant::set_listener`` under
    ``rmw_destroy_node``, holding the GIL, so no Python timer could run. faulthandler's
    watchdog is a C thread that needs no GIL. Whatever a node must save is saved before this
    is called (the bag closed, the run directory's writes flushed). ``shut_down``: rclpy's
    context too (False: the process goes on with another node; the node's executor goes).
    """
    if seconds is None:
        seconds = TEARDOWN_S + TEARDOWN_PER_ENDPOINT_S * (0 if node is None else endpoints(node))
    faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        if node is not None:
            executor = getattr(node, "_es_executor", None)
            if executor is not None and not shut_down:
                executor.remove_node(node)
                executor.shutdown()
            node.destroy_node()
        if shut_down:
            rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()


def serve(make_node: Callable[[], Node], program: str, argv: list[str] | None = None) -> int:
    """Run a callback-driven node until shutdown: the ``main`` of the controller and the sim
    bridge. A bad parameter is one line on stderr and exit 2; Ctrl-C is a clean exit 0."""
    dds.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = make_node()
        while rclpy.ok():
            spin_once(node, 1.0)
        return 0
    except ParameterError as exc:
        print(f"{program}: {exc}", file=sys.stderr)
        return 2
    except STOP_EXCEPTIONS as exc:
        if not stopped_by_signal(exc):
            raise
        return 0
    finally:
        tear_down(node)
