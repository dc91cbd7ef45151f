"""The shared noise table of Salimans et al. (2017): perturbations as slices of one big array.

Every process that knows ``(noise_seed, size)`` rebuilds the same float32 table, so a
perturbation is named by one integer offset: ε_i = table[index_i : index_i + n]. The
optimizer then sends a few integers per candidate instead of n floats, and sums
Σ w_i ε_i straight from the table without drawing anything.

Why a table and not a counter-based generator (Philox keyed by (seed, generation, pair)):
measured here on one core (benchmarks/bench_algorithms.py), drawing 250 × 166,673 fresh float32
normals with Philox takes ≈ 0.44 s (0.6 s with the weighted sum) per generation, three to four
times the whole ask+tell target of 0.15 s, and the optimizer would pay it every generation; the
weighted sum over 250 table slices takes ≈ 0.031–0.035 s. The table costs a one-off build
(≈ 0.45–0.50 s for the default size) and its memory in each process; an evaluator then rebuilds
a Humanoid genome in ≈ 0.4 ms.

Size: ``DEFAULT_SIZE`` = 25,000,000 float32 (100 MB). At Humanoid scale (n = 166,673) that
leaves 24.8 M distinct offsets, so two of a generation's 500 offsets coincide with probability
≈ 500² / (2 · 24.8 M) ≈ 0.5 %, and a coincidence only duplicates one perturbation. Overlapping
slices (offsets closer than n) are shifted copies, which are uncorrelated element by element.
Salimans et al. used 250 M entries (1 GB); 100 MB keeps an evaluator process small.

The table is drawn by numpy's PCG64 (seeded with ``SeedSequence([noise_seed, TABLE_TAG])``, a
stream distinct from an algorithm seeded with the same integer) and
``Generator.standard_normal(dtype=float32)``. That algorithm is part of the wire contract:
every process must use the same numpy major version; :func:`fingerprint` lets peers check.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence

import numpy as np

DEFAULT_SIZE = 25_000_000
TABLE_TAG = 0x6E6F697365  # "noise": keeps the table's stream apart from the algorithms' RNG


class NoiseTable:
    """A read-only float32 table of standard normals, built from ``(seed, size)``."""

    def __init__(self, seed: int, size: int) -> None:
        if size < 1:
            raise ValueError(f"noise table size must be >= 1, got {size}")
        self.seed = int(seed)
        self.size = int(size)
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, TABLE_TAG])))
        data = rng.standard_normal(self.size, dtype=np.float32)
        data.setflags(write=False)  # shared by every user in the process: nobody may edit it
        self.data = data

    def max_index(self, n: int) -> int:
        """Largest valid offset for a slice of length n."""
        if not 1 <= n <= self.size:
            raise ValueError(f"slice length {n} does not fit a noise table of {self.size}")
        return self.size - n

    def sample_indices(self, rng: np.random.Generator, count: int, n: int) -> np.ndarray:
        """``count`` offsets drawn uniformly from [0, size − n], as int64."""
        return rng.integers(0, self.max_index(n) + 1, size=count, dtype=np.int64)

    def slice(self, index: int, n: int) -> np.ndarray:
        """The read-only float32 view ε = table[index : index + n]."""
        if not 0 <= index <= self.max_index(n):
            raise ValueError(f"noise index {index} out of range [0, {self.size - n}] for n={n}")
        return self.data[index : index + n]

    def weighted_sums(
        self,
        indices: Sequence[int] | np.ndarray,
        weights: Sequence[float] | np.ndarray,
        n: int,
        squares: bool = False,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Σ w_i ε_i (and Σ w_i ε_i² when ``squares``) in float64, one slice at a time.

        This is the gradient of OpenAI-ES and sNES without ever forming the [λ, n] matrix:
        each slice is converted once into a float64 buffer and accumulated in a fixed order,
        so the result is reproducible bit for bit. Zero weights are skipped.
        """
        indices = np.asarray(indices, dtype=np.int64)
        weights = np.asarray(weights, dtype=np.float64)
        if indices.shape != weights.shape or indices.ndim != 1:
            raise ValueError(f"indices {indices.shape} and weights {weights.shape} differ")
        total = np.zeros(n)
        total_sq = np.zeros(n) if squares else None
        eps = np.empty(n)
        term = np.empty(n)
        for index, weight in zip(indices.tolist(), weights.tolist(), strict=True):
            if weight == 0.0:
                continue
            eps[:] = self.slice(index, n)
            np.multiply(eps, weight, out=term)
            total += term
            if total_sq is not None:
                np.multiply(term, eps, out=term)
                total_sq += term
        return total, total_sq


@functools.lru_cache(maxsize=2)
def get_table(seed: int, size: int = DEFAULT_SIZE) -> NoiseTable:
    """The process-wide table for ``(seed, size)``: built on first use, then reused.

    Two entries are kept so that an evaluator switching between two runs does not rebuild
    on every lease; more would hold another 100 MB each.
    """
    return NoiseTable(seed, size)


def fingerprint(seed: int, size: int) -> str:
    """Short hash of the table's head and tail, for peers to confirm they built the same one."""
    data = get_table(seed, size).data
    head, tail = data[:4096], data[-4096:]
    return hashlib.sha256(head.tobytes() + tail.tobytes()).hexdigest()[:16]
