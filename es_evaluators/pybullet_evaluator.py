"""`ros2 run es_evaluators pybullet_evaluator`: an evaluator node for the pybullet family."""

import sys

from es_evaluators.evaluator_node import run


def main() -> int:
    return run(["pybullet"])


if __name__ == "__main__":
    sys.exit(main())
