"""OpenAI-ES against hand computation, and the rank shaping shared by the algorithms."""

from __future__ import annotations

import numpy as np
import pytest

from es_optimizer.algorithms import make
from es_optimizer.algorithms.noise import NoiseTable
from es_optimizer.algorithms.ranking import (
    centred_ranks,
    linear_rank_weights,
    log_rank_weights,
    ranks,
)


def test_centred_ranks_match_the_formula() -> None:
    fitness = np.array([3.0, -1.0, 2.0, 5.0, 0.0])
    # ascending ranks 3, 0, 2, 4, 1 → rank / (λ − 1) − 0.5
    np.testing.assert_array_equal(centred_ranks(fitness), np.array([3, 0, 2, 4, 1]) / 4 - 0.5)


def test_centred_ranks_on_ties() -> None:
    fitness = np.array([1.0, 1.0, 0.0, 1.0, 7.0, 0.0])
    # ordinal (the authors' stable sort): equal values ranked by index
    np.testing.assert_array_equal(ranks(fitness), [2, 3, 0, 4, 5, 1])
    np.testing.assert_array_equal(centred_ranks(fitness), np.array([2, 3, 0, 4, 5, 1]) / 5 - 0.5)
    # average: the three 1.0 span ranks 2..4, the two 0.0 span 0..1
    np.testing.assert_array_equal(ranks(fitness, "average"), [3, 3, 0.5, 3, 5, 0.5])
    np.testing.assert_array_equal(
        centred_ranks(fitness, "average"), np.array([3, 3, 0.5, 3, 5, 0.5]) / 5 - 0.5
    )
    flat = np.zeros(4)
    np.testing.assert_array_equal(centred_ranks(flat, "average"), np.zeros(4))
    np.testing.assert_array_equal(centred_ranks(flat), np.array([0, 1, 2, 3]) / 3 - 0.5)


def test_rank_weights_of_xnes_and_snes() -> None:
    raw = np.log(4.0) - np.log([1.0, 2.0, 3.0])  # λ = 7 → μ = 3
    np.testing.assert_allclose(log_rank_weights(7), raw / raw.sum(), rtol=1e-15)
    np.testing.assert_allclose(linear_rank_weights(7), [3 / 6, 2 / 6, 1 / 6], rtol=1e-15)


def test_update_equals_hand_computation_on_three_parameters() -> None:
    theta0 = np.array([0.1, -0.2, 0.3])
    es = make("openai_es", 3, popsize=4, x0=theta0, noise_table_size=8, noise_seed=4, seed=1)
    table = NoiseTable(4, 8).data.astype(np.float64)
    m = v = np.zeros(3)
    theta = theta0
    for t, fitness in ((1, [1.0, 3.0, 2.0, 0.5]), (2, [0.0, -1.0, 4.0, 2.0])):
        batch = es.ask()
        eps = [table[i : i + 3] for i in batch.noise_indices]
        if t == 1:  # ranks 1, 3, 2, 0 → u = r/3 − 1/2; pair weights u⁺ − u⁻
            w = [(1 / 3 - 0.5) - (3 / 3 - 0.5), (2 / 3 - 0.5) - (0 / 3 - 0.5)]
        else:  # ranks 1, 0, 3, 2
            w = [(1 / 3 - 0.5) - (0 / 3 - 0.5), (3 / 3 - 0.5) - (2 / 3 - 0.5)]
        g = (w[0] * eps[0] + w[1] * eps[1]) / 4
        adam_in = -g + 0.005 * theta
        m = 0.9 * m + 0.1 * adam_in
        v = 0.999 * v + 0.001 * adam_in**2
        step = 0.01 * np.sqrt(1 - 0.999**t) / (1 - 0.9**t)
        theta = theta - step * m / (np.sqrt(v) + 1e-8)
        es.tell(fitness)
        np.testing.assert_allclose(es.gradient, g, rtol=1e-14)
        np.testing.assert_allclose(es.centre, theta, rtol=1e-14)
    assert not np.allclose(theta, theta0)


def test_weight_decay_changes_the_adam_input_by_exactly_the_decay_term() -> None:
    x0 = np.linspace(-2.0, 2.0, 20)
    runs = {}
    for decay in (0.005, 0.0):
        es = make("openai_es", 20, popsize=10, x0=x0, weight_decay=decay, noise_table_size=4096)
        es.ask()
        es.tell(np.arange(10.0))
        runs[decay] = es
    on, off = runs[0.005], runs[0.0]
    np.testing.assert_array_equal(on.gradient, off.gradient)
    np.testing.assert_array_equal(on.adam_input, off.adam_input + 0.005 * x0)
    assert not np.array_equal(on.centre, off.centre)


def test_tied_fitness_ordinal_walks_average_stays() -> None:
    """On a plateau the authors' ordinal ranks still step; averaged ranks give g = 0."""
    steps = {}
    for ties in ("ordinal", "average"):
        es = make("openai_es", 6, popsize=8, ties=ties, weight_decay=0.0, noise_table_size=512)
        es.ask()
        es.tell(np.ones(8))
        steps[ties] = es.gradient
    np.testing.assert_array_equal(steps["average"], np.zeros(6))
    assert np.linalg.norm(steps["ordinal"]) > 0


@pytest.mark.parametrize("bad", [0, 3, 1])
def test_popsize_must_be_even_pairs(bad: int) -> None:
    with pytest.raises(ValueError, match="'popsize' must be an even integer >= 2"):
        make("openai_es", 3, popsize=bad)
