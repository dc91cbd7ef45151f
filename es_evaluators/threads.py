"""One numeric thread per evaluator process.

Evaluators get their parallelism from processes (one per core); a BLAS or OpenMP pool per
process on top of that oversubscribes the cores and leaves evaluators waiting for each other.
The limits must be set before numpy is first imported, hence a function the executables call
at the very top.
"""

import os

_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMBA_NUM_THREADS")


def single_threaded_numerics() -> None:
    """Limit numeric libraries to one thread unless the user set the variables already."""
    for name in _VARIABLES:
        os.environ.setdefault(name, "1")
