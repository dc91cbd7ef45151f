"""`ros2 run es_evaluators cartpole_evaluator`: an evaluator node for the cartpole family."""

import sys

from es_evaluators.threads import single_threaded_numerics

single_threaded_numerics()

from es_evaluators.evaluator_node import run  # noqa: E402  (after the thread limits)


def main() -> int:
    return run(["cartpole"])


if __name__ == "__main__":
    sys.exit(main())
