"""The action noise is the episode streams' (episode_stream) bit for bit, however it is drawn:
batch_streams' compiled seeding and shared Generator give the decisions and normals of one
numpy Generator per episode, and ActionNoise.chunk hands out, a block of steps at a time, the
numbers ActionNoise.row gives step by step (the compiled PyBullet loop fetches noise once per
chunk)."""

from __future__ import annotations

import numpy as np
import pytest

from es_tasks.action_noise import CHUNK, batch_streams
from es_tasks.base import episode_stream


def _noise(std: float, act_dim: int = 3):
    keys, seeds = np.array([4, 9]), np.array([[1, 2], [3, 2**40]])
    return batch_streams(keys, seeds, 0.5, std, act_dim)[1]


@pytest.mark.parametrize("std", [0.01, 0.0])
def test_chunks_are_the_rows_of_their_steps(std: float) -> None:
    by_row, by_chunk = _noise(std), _noise(std)
    steps = 3 * CHUNK + 5  # crosses three chunk boundaries
    for row in range(4):
        want = np.array([by_row.row(row, t) for t in range(steps)])
        got = np.concatenate([by_chunk.chunk(row, t) for t in range(0, steps, CHUNK)])[:steps]
        assert got.shape == (steps, 3)
        np.testing.assert_array_equal(got, want)
        assert got.dtype == want.dtype == np.float64


def test_chunks_interleaved_over_rows_keep_each_rows_stream() -> None:
    """Rows draw from their own streams whatever order the episodes run in."""
    by_row, by_chunk = _noise(0.05), _noise(0.05)
    want = {r: np.array([by_row.row(r, t) for t in range(2 * CHUNK)]) for r in (2, 0)}
    got = {r: [] for r in (0, 2)}
    for t in (0, CHUNK):
        for r in (0, 2):
            got[r].append(by_chunk.chunk(r, t))
    for r in (0, 2):
        np.testing.assert_array_equal(np.concatenate(got[r]), want[r])


def test_a_chunk_starts_at_a_multiple_of_chunk() -> None:
    with pytest.raises(ValueError, match=f"multiples of {CHUNK}, got step 5"):
        _noise(0.01).chunk(0, 5)


#: where numpy's SeedSequence changes the number of 32-bit words (0 is one word)
EDGES = [0, 1, 2**31, 2**32 - 1, 2**32, 2**32 + 1, 2**62, 2**63 - 1]


def _expected(keys, seeds, probability: float, std: float, act_dim: int, steps: int):
    """(sampled, noise [k·e, steps, act_dim]) from one numpy Generator per episode."""
    sampled, noise = [], []
    for key, row in zip(keys, seeds, strict=True):
        for seed in row:
            rng = episode_stream(key, seed)
            sampled.append(rng.random() < probability)
            chunks = [rng.standard_normal((CHUNK, act_dim)) for _ in range(-(-steps // CHUNK))]
            noise.append(std * np.concatenate(chunks)[:steps])
    return np.array(sampled).reshape(len(keys), -1), np.array(noise)


@pytest.mark.parametrize("shared", [True, False])
def test_batch_streams_are_one_generator_per_episode(shared: bool) -> None:
    rng = np.random.default_rng(15)
    keys = np.array(EDGES + rng.integers(0, 2**63 - 1, 4).tolist(), dtype=np.int64)
    seeds = np.array([*EDGES[::-1], 7, 2**40], dtype=np.int64)
    rows = np.broadcast_to(seeds, (len(keys), len(seeds))) if shared else \
        rng.permuted(np.tile(seeds, (len(keys), 1)), axis=1)  # fmt: skip
    steps, std = CHUNK + 3, 0.02
    want_sampled, want_noise = _expected(keys, rows, 0.5, std, 2, steps)
    sampled, noise = batch_streams(keys, seeds if shared else rows, 0.5, std, 2)
    np.testing.assert_array_equal(sampled, want_sampled)
    order = rng.permutation(len(want_noise))  # rows drawn in any order, chunks interleaved
    got = np.zeros_like(want_noise)
    for t in range(steps):
        for row in order.tolist():
            got[row, t] = noise.row(row, t)
    np.testing.assert_array_equal(got, want_noise)


def test_batch_streams_beyond_int64_keys_take_numpys_streams() -> None:
    """Keys that are not int64 (here uint64 beyond 2⁶³) still get episode_stream's numbers;
    a negative one fails as numpy's SeedSequence does."""
    keys, seeds = np.array([2**63 + 5, 3], dtype=np.uint64), np.array([[1], [2]])
    want_sampled, want_noise = _expected(keys.tolist(), seeds, 0.3, 0.1, 3, 5)
    sampled, noise = batch_streams(keys, seeds, 0.3, 0.1, 3)
    np.testing.assert_array_equal(sampled, want_sampled)
    got = np.array([[noise.row(r, t) for t in range(5)] for r in range(2)])
    np.testing.assert_array_equal(got, want_noise)
    with pytest.raises(ValueError, match="non-negative"):
        batch_streams(np.array([-1]), np.array([1]), 0.3, 0.1, 3)
