"""The tanh of evonet, shared by every network here.

evonet computes tanh as (1 − e^(−2f)) / (1 + e^(−2f)), saturated to ±1 beyond |f| > 10. It
is the authors' function, and one ``exp`` costs a third of libm's ``tanh`` here, which matters
in the fused simulators (11 per double-pole step). The absolute error is a few 1e-16.
"""

from __future__ import annotations

import math

from es_tasks._jit import jit


@jit(inline="always")
def tanh(f: float) -> float:
    if f > 10.0:
        return 1.0
    if f < -10.0:
        return -1.0
    e = math.exp(-2.0 * f)
    return (1.0 - e) / (1.0 + e)
