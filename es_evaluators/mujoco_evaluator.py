"""`ros2 run es_evaluators mujoco_evaluator`: an evaluator node for the mujoco family."""

import sys

from es_evaluators.evaluator_node import run


def main() -> int:
    return run(["mujoco"])


if __name__ == "__main__":
    sys.exit(main())
