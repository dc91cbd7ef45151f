"""`python -m es_evaluators.load_evaluator`: an evaluator node for the load family, which
sleeps instead of simulating (es_tasks.load: a load generator for benchmarking the optimizer)."""

import sys

from es_evaluators.threads import single_threaded_numerics

single_threaded_numerics()

from es_evaluators.evaluator_node import run  # noqa: E402  (after the thread limits)


def main() -> int:
    return run(["load"])


if __name__ == "__main__":
    sys.exit(main())
