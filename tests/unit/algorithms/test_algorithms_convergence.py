"""Convergence on the shifted sphere (n = 50) and progress on Rosenbrock (n = 10).

Fitness is computed the evaluators' way, on the float32 genomes from build_candidates.
"""

from __future__ import annotations

import numpy as np
import pytest

from es_optimizer.algorithms import make
from es_optimizer.algorithms.candidates import build_candidates

N_SPHERE = 50
OPTIMUM = np.random.default_rng(42).uniform(-1.0, 1.0, N_SPHERE)  # ‖x*‖ ≈ 4.1


def sphere(genomes: np.ndarray) -> np.ndarray:
    return -np.sum((genomes - OPTIMUM) ** 2, axis=1)


def rosenbrock(genomes: np.ndarray) -> np.ndarray:
    x = genomes
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)


def generation(algo, fitness) -> int:
    batch = algo.ask()
    algo.tell(fitness(build_candidates(batch).astype(np.float64)))
    return batch.num_candidates


# Budgets (default popsizes, 4 + ⌊3 ln 50⌋ = 15): measured needs were 7.8–8.0 k evaluations for
# CMA-ES, 18–20 k for sNES and 181–186 k for xNES (η_A = 0.01 makes its σ shrink slowly).
@pytest.mark.parametrize(
    ("name", "budget", "options"),
    [
        ("cma_es", 10_000, {}),
        ("snes", 25_000, {"noise_table_size": 1 << 20}),
        ("xnes", 200_000, {}),
    ],
)
def test_sphere_within_1e_6_of_the_optimum(name: str, budget: int, options: dict) -> None:
    algo = make(name, N_SPHERE, seed=7, **options)
    spent = 0
    while spent < budget and np.linalg.norm(algo.centre - OPTIMUM) > 1e-6:
        spent += generation(algo, sphere)
    assert np.linalg.norm(algo.centre - OPTIMUM) <= 1e-6, (name, spent)


def test_openai_es_sphere_reaches_its_stepsize_floor() -> None:
    """Bound: ‖θ − x*‖ ≤ α √n, i.e. a per-coordinate RMS error of at most the Adam stepsize α.

    Why this floor: σ and α are fixed. Adam moves every coordinate by α m̂/(√v̂ + ε) with
    |m̂/√v̂| ≲ 1 whatever the gradient's size, and near x* the rank-based gradient estimate is
    dominated by sampling noise, so θ keeps jittering by O(α) per coordinate instead of
    converging (measured: 0.4–0.8 α RMS, drifting, after ≈ 200 generations). The test averages
    the distance over the last 100 of 600 generations (24,000 evaluations) so that one
    excursion does not decide it; weight decay is off because it moves the fixed point.
    """
    alpha = 0.01
    algo = make("openai_es", N_SPHERE, seed=7, weight_decay=0.0, noise_table_size=1 << 20)
    start = np.linalg.norm(algo.centre - OPTIMUM)
    distances = []
    for _ in range(600):
        generation(algo, sphere)
        distances.append(np.linalg.norm(algo.centre - OPTIMUM))
    assert np.mean(distances[-100:]) <= alpha * np.sqrt(N_SPHERE) < start / 50


@pytest.mark.parametrize("name", ["cma_es", "openai_es", "snes", "xnes"])
def test_rosenbrock_improves(name: str) -> None:
    x0 = -np.ones(10)  # f(x0) = 3636
    options = {"noise_table_size": 1 << 16} if name in ("openai_es", "snes") else {}
    algo = make(name, 10, seed=1, x0=x0, **options)
    spent = 0
    while spent < 10_000:
        spent += generation(algo, lambda g: -rosenbrock(g))
    start = rosenbrock(x0[None])[0]
    assert rosenbrock(algo.centre[None])[0] < 0.01 * start
    assert -algo.best_fitness < 0.01 * start


def test_authors_snes_centre_step_does_not_converge() -> None:
    """The authors' sNES moves μ by Σ w ε without σ: documented deviation, kept switchable."""
    results = {}
    for authors in (False, True):
        algo = make("snes", N_SPHERE, seed=7, noise_table_size=1 << 20, authors_centre_step=authors)
        for _ in range(1_000):
            generation(algo, sphere)
        results[authors] = np.linalg.norm(algo.centre - OPTIMUM)
    assert results[False] < 1e-4 and results[True] > 0.1


def test_xnes_resets_a_diverging_covariance() -> None:
    """On a slope σ grows without bound; like the authors, M is reset at Σ|M|/n ≥ threshold."""
    algo = make("xnes", 5, seed=2, reset_threshold=2.0)
    sigmas = []
    for _ in range(400):
        generation(algo, lambda g: g.sum(axis=1))
        sigmas.append(algo.sigma_mean)
    assert algo.resets >= 1
    assert max(sigmas) > np.e
    assert 1.0 in sigmas  # right after a reset: A = expm(0) = I exactly
    never = make("xnes", 5, seed=2, reset_threshold=0.0)
    for _ in range(400):
        generation(never, lambda g: g.sum(axis=1))
    assert never.resets == 0 and never.sigma_mean > 10 * max(sigmas)
