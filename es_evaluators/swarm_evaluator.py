"""`ros2 run es_evaluators swarm_evaluator`: an evaluator node for the swarm family."""

import sys

from es_evaluators.threads import single_threaded_numerics

single_threaded_numerics()

from es_evaluators.evaluator_node import run  # noqa: E402  (after the thread limits)


def main() -> int:
    return run(["swarm"])


if __name__ == "__main__":
    sys.exit(main())
