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

One copy per machine: the first process to need a table writes it to a file in
``ES_ROS2_NOISE_DIR`` (default ``/dev/shm``, memory that the kernel shares), renamed into
place only when complete; every process then maps that file read-only, so 16 evaluators on a
machine hold the 100 MB once, not 16 times. A file is used only if it has the exact size, is
owned by this user (or root) and writable by nobody else, and its first entries equal those
the seed draws; anything else, or ``ES_ROS2_NOISE_DIR=""``, falls back to a private copy.
At most ``KEEP_SHARED`` tables stay there (the least recently used are removed when a new one
is written; processes that map a removed file keep their mapping), so runs with many seeds do
not fill the machine's memory.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import stat
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

DEFAULT_SIZE = 25_000_000
TABLE_TAG = 0x6E6F697365  # "noise": keeps the table's stream apart from the algorithms' RNG
NOISE_DIR_ENV = "ES_ROS2_NOISE_DIR"
CHECKED_PREFIX = 65_536  # entries of a shared file compared with the seed's own draws
KEEP_SHARED = 4  # shared table files kept per machine


def _draw(seed: int, count: int) -> np.ndarray:
    """The first ``count`` entries of the table of ``seed`` (a prefix of any longer draw)."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, TABLE_TAG])))
    return rng.standard_normal(count, dtype=np.float32)


def _shared_path(seed: int, size: int) -> Path | None:
    folder = os.environ.get(NOISE_DIR_ENV, "/dev/shm")
    if not folder or not os.path.isdir(folder):
        return None
    major = np.__version__.split(".")[0]
    return Path(folder) / f"es_ros2_noise_{seed}_{size}_np{major}.f32"


def _trusted(path: Path, seed: int, size: int) -> bool:
    info = path.stat()
    if info.st_size != 4 * size or info.st_uid not in (os.getuid(), 0):
        return False
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return False
    head = np.fromfile(path, dtype=np.float32, count=min(size, CHECKED_PREFIX))
    return bool(np.array_equal(head, _draw(seed, head.size)))


def _prune(keep: Path) -> None:
    """Remove all but the ``KEEP_SHARED`` most recently used table files beside ``keep``."""
    mine = os.getuid()
    files = [f for f in keep.parent.glob("es_ros2_noise_*.f32") if f != keep]
    files = [f for f in files if f.stat().st_uid == mine]
    files.sort(key=lambda f: f.stat().st_mtime, reverse=True)
    for old in files[KEEP_SHARED - 1:]:
        old.unlink(missing_ok=True)


def _shared_table(seed: int, size: int) -> np.ndarray | None:
    """The machine's mapped copy of the table, written first if nobody has (None: unusable)."""
    path = _shared_path(seed, size)
    if path is None:
        return None
    try:
        if not path.exists():
            data = _draw(seed, size)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as out:
                    data.tofile(out)
                os.chmod(tmp, 0o444)
                os.replace(tmp, path)  # atomic: nobody maps a half-written table
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
            _prune(path)
        if not _trusted(path, seed, size):
            return None
        with contextlib.suppress(PermissionError):  # root's file: used, never pruned by us
            os.utime(path)  # recently used: kept by the next prune
        return np.memmap(path, dtype=np.float32, mode="r", shape=(size,))
    except OSError:
        return None


class NoiseTable:
    """A read-only float32 table of standard normals, built from ``(seed, size)``."""

    def __init__(self, seed: int, size: int) -> None:
        if size < 1:
            raise ValueError(f"noise table size must be >= 1, got {size}")
        self.seed = int(seed)
        self.size = int(size)
        shared = _shared_table(self.seed, self.size)
        data = shared if shared is not None else _draw(self.seed, self.size)
        data.setflags(write=False)  # shared by every user: nobody may edit it
        # a plain ndarray over the mapping (its base keeps the map): np.memmap's Python-level
        # __getitem__ and __array_finalize__ cost more than the copy of a double-pole slice,
        # and every candidate of every generation takes one
        self.data = data.view(np.ndarray)
        self.shared = shared is not None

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
