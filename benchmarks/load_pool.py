"""Many load evaluator nodes in one process: the evaluator side of ``bench_scale.py``.

A load generator, not an evaluator to run work on: every node serves the ``load`` family
(:mod:`es_tasks.load`, whose evaluation is a sleep), so a few processes can stand in for
hundreds of evaluators. Each node is a real :class:`~es_evaluators.evaluator_node.EvaluatorNode`
with its own executor (:func:`es_optimizer.ros.spinning.executor_of`) and its own thread
running the evaluators' own loop, ``pull_once``; the process shares one DDS participant.

An ``EvaluatorNode`` names itself ``<family>_evaluator_<host>_<pid>`` by default, the same for
every node of a process, which would make them one evaluator to the optimizer; this runner
numbers them.

With ``--participants`` every node gets an rclpy Context of its own, hence a DDS participant
of its own, as evaluators in processes of their own have: what the discovery test needs
(several dozen participants on one machine, tests/system/test_discovery.py).

Each node notes when it asked for work and whether it got a lease; on SIGINT or SIGTERM the
process stops its nodes and writes those events to ``--events`` (``.npz``: ``time`` in
``time.time()`` seconds, ``leased``, 1 for a lease — one RequestWork and one SubmitResults
call — and 0 for a request answered without one, and ``node``, the index of the node that
asked), so that the benchmark can count the calls the optimizer served in any time window.

    .venv/bin/python benchmarks/load_pool.py --nodes 16 --events /tmp/pool0.npz \
        [--participants] [--ros-args -p wait_s:=0.1 ...]   # the evaluators' parameters
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from es_evaluators.threads import single_threaded_numerics  # noqa: E402

single_threaded_numerics()

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from es_evaluators import evaluator_node  # noqa: E402
from es_evaluators.evaluator_node import EvaluatorNode  # noqa: E402
from es_optimizer.ros import dds, services  # noqa: E402

FAMILY = "load"


def numbered_nodes(count: int, contexts: list[Context | None]) -> list[EvaluatorNode]:
    """``count`` evaluator nodes named ``…_<pid>_<i>``, node i in ``contexts[i]`` (None: the
    default one), without the endpoints a load generator does not need: rclpy's six parameter
    services and the /rosout publisher per node are a dozen endpoints that every participant
    of the domain must discover (at 128 nodes, more than 1,500), which a real evaluator, one
    per process and core, can afford."""
    return [EvaluatorNode(
        [FAMILY], f"{evaluator_node.default_node_name(FAMILY)}_{index}",
        start_parameter_services=False, enable_rosout=False, context=context)
        for index, context in zip(range(count), contexts, strict=True)]


def serve(node: EvaluatorNode, stop: threading.Event,
          events: list[tuple[float, int]]) -> None:
    """The evaluator's own loop (``evaluator_node.run``), noting every request for work."""
    while not stop.is_set():
        asked = bool(node.runs_to_ask())
        t = time.time()
        try:
            leased = node.pull_once()
        except services.ServiceUnavailableError:
            node.idle(node.wait_s)
            continue
        except Exception:  # the context shut down under a waiting call
            if stop.is_set():
                return
            raise
        if asked:
            events.append((t, int(leased)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", type=int, required=True, help="evaluator nodes to start")
    parser.add_argument("--events", type=Path, required=True, help=".npz file for the events")
    parser.add_argument("--participants", action="store_true",
                        help="a DDS participant (rclpy Context) per node instead of one in all")
    args, ros_args = parser.parse_known_args()  # e.g. --ros-args -p wait_s:=1.0
    if args.nodes < 1:
        print(f"load_pool: --nodes must be >= 1, got {args.nodes}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    contexts: list[Context | None] = [None] * args.nodes
    if args.participants:
        contexts = [Context() for _ in range(args.nodes)]
    for context in dict.fromkeys(contexts):  # each context once, the default one as None
        dds.init(args=[sys.argv[0], *ros_args], context=context,
                 signal_handler_options=SignalHandlerOptions.NO)
    nodes = numbered_nodes(args.nodes, contexts)
    events: list[list[tuple[float, int]]] = [[] for _ in nodes]
    threads = [threading.Thread(target=serve, args=(node, stop, mine), daemon=True)
               for node, mine in zip(nodes, events, strict=True)]
    for thread in threads:
        thread.start()
    print(f"load_pool {os.getpid()}: {len(nodes)} nodes up", flush=True)
    while not stop.wait(0.5):
        pass
    for thread in threads:
        thread.join(timeout=5.0)
    every = sorted((t, k, i) for i, mine in enumerate(events) for t, k in mine)
    np.savez(args.events, time=np.array([t for t, _, _ in every], dtype=np.float64),
             leased=np.array([k for _, k, _ in every], dtype=np.int8),
             node=np.array([i for _, _, i in every], dtype=np.int32))
    for node in nodes:
        node.stop()
        node.destroy_node()
    for context in dict.fromkeys(contexts):
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
