"""NumPy's pairwise float64 sum, bit for bit, compiled: the one implementation the PyBullet
step uses for every mean and sum of its reward and position terms, compiled or in Python, so
that both paths give the float64 results ``ndarray.sum`` would (checked against NumPy in
tests/unit/tasks/test_locomotion_speedups.py).

NumPy sums a 1-D reduction pairwise: fewer than 8 values left to right from 0.0, else 8
interleaved partial sums combined as a tree, the remainder added last; blocks beyond 128
values are split in halves.
"""

from __future__ import annotations

import numpy as np

from es_tasks._jit import jit


@jit()
def _pairwise_block(values: np.ndarray, start: int, stop: int) -> float:
    """NumPy's pairwise sum of at most 128 values (its innermost block)."""
    n = stop - start
    if n < 8:
        total = 0.0
        for i in range(start, stop):
            total += values[i]
        return total
    r0, r1, r2, r3 = values[start], values[start + 1], values[start + 2], values[start + 3]
    r4, r5, r6, r7 = values[start + 4], values[start + 5], values[start + 6], values[start + 7]
    i, end = start + 8, start + n - n % 8
    while i < end:
        r0 += values[i]
        r1 += values[i + 1]
        r2 += values[i + 2]
        r3 += values[i + 3]
        r4 += values[i + 4]
        r5 += values[i + 5]
        r6 += values[i + 6]
        r7 += values[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for j in range(end, stop):
        total += values[j]
    return total


@jit()
def numpy_sum_array(values: np.ndarray, start: int, stop: int) -> float:
    """``world.numpy_sum(values[start:stop])``: NumPy's pairwise float64 reduction.

    Beyond 128 values NumPy halves the range (the half a multiple of 8) and adds the two
    sums; the halving runs on an explicit stack here (numba cannot cache a recursive
    function reliably)."""
    if stop - start <= 128:
        return 0.0 + _pairwise_block(values, start, stop)
    lo = np.empty(64, dtype=np.int64)
    hi = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int64)
    left = np.empty(64)
    lo[0], hi[0], stage[0] = start, stop, 0
    top, result = 0, 0.0
    while top >= 0:
        n = hi[top] - lo[top]
        if n <= 128:
            result = _pairwise_block(values, lo[top], hi[top])
            top -= 1
            continue
        half = n // 2
        half -= half % 8
        if stage[top] == 0:  # sum the left half first
            stage[top] = 1
            lo[top + 1], hi[top + 1], stage[top + 1] = lo[top], lo[top] + half, 0
            top += 1
        elif stage[top] == 1:  # the left half's sum is in result: now the right half
            left[top], stage[top] = result, 2
            lo[top + 1], hi[top + 1], stage[top + 1] = lo[top] + half, hi[top], 0
            top += 1
        else:
            result = left[top] + result
            top -= 1
    return 0.0 + result
