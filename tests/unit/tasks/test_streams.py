"""The fast first draws of es_tasks.streams equal numpy's Generators bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from es_tasks.base import episode_stream
from es_tasks.streams import first_uniforms, seeded_uniforms

#: Where numpy's SeedSequence changes the number of 32-bit entropy words (0 is one word).
EDGES = np.array([0, 1, 2**31, 2**32 - 1, 2**32, 2**32 + 1, 2**62, 2**63 - 1], np.int64)


def _values(rng: np.random.Generator) -> np.ndarray:
    return np.concatenate([EDGES, rng.integers(0, 2**63 - 1, 40), rng.integers(0, 2**32, 20),
                           rng.integers(0, 100, 5)])


def test_first_uniforms_are_the_episode_streams_first_draws():
    rng = np.random.default_rng(20261215)
    keys, seeds = _values(rng), _values(rng)
    want = np.array([[episode_stream(k, s).random() for s in seeds] for k in keys])
    assert np.array_equal(first_uniforms(keys, seeds), want)


def test_first_uniforms_take_one_row_of_seeds_per_key():
    rng = np.random.default_rng(7)
    keys = rng.integers(0, 2**63 - 1, 6)
    seeds = rng.integers(0, 2**63 - 1, (6, 9))
    want = np.array([[episode_stream(k, s).random() for s in row]
                     for k, row in zip(keys, seeds, strict=True)])
    assert np.array_equal(first_uniforms(keys, seeds), want)


def test_seeded_uniforms_are_default_rng_uniform():
    rng = np.random.default_rng(3)
    seeds = _values(rng)
    low, high = np.array([-2.4, -1.0, -0.2, 0.5]), np.array([2.4, 1.0, 0.2, 3.5])
    want = np.array([np.random.default_rng(int(s)).uniform(low, high) for s in seeds])
    assert np.array_equal(seeded_uniforms(seeds, low, high), want)


def test_negative_seeds_are_refused_as_numpy_does():
    with pytest.raises(ValueError, match="non-negative"):
        first_uniforms(np.array([1]), np.array([-5]))
    with pytest.raises(ValueError):
        np.random.default_rng([1, -5])
