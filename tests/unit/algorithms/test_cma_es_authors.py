"""cma_es with ``update: "authors"``: the authors' classic CMA-ES (algorithms/cma_authors.py).

The one-generation reference below is written out from the formulas in plain Python loops,
independently of the implementation. Constants for n = 3, λ = 6 were also checked by hand.
"""

from __future__ import annotations

import math
import pickle

import cma
import numpy as np
import pytest
from test_algorithms import _is_plain

from es_optimizer.algorithms import make
from es_optimizer.algorithms.candidates import build_candidates
from es_optimizer.algorithms.cma_authors import AuthorsCMA
from es_optimizer.algorithms.cma_es import _Randn

N, LAM, MU = 3, 6, 3
X0 = np.array([0.2, -0.1, 0.4])
Z_BASE = np.array(
    [
        [0.3, -1.2, 0.8],
        [1.1, 0.4, -0.5],
        [-0.7, 0.9, 1.3],
        [0.2, -0.3, -1.6],
        [-1.4, -0.6, 0.1],
        [0.9, 1.5, 0.6],
    ]
)
# Best first: 5, then the tie 1 and 3 (lower index first, as the authors' selection sort), 0, 4, 2.
FITNESS = np.array([0.5, 2.0, -1.0, 2.0, 0.0, 3.0])
TOP = [5, 1, 3]


class FixedNormals:
    """Stands in for the algorithm's generator: returns the given N(0, I) samples."""

    def __init__(self, z: np.ndarray) -> None:
        self.z = z

    def standard_normal(self, shape: tuple[int, ...]) -> np.ndarray:
        assert shape == self.z.shape
        return self.z.copy()


def authors(num_params: int, **options) -> object:
    return make("cma_es", num_params, update="authors", **options)


def sphere_fitness(batch) -> np.ndarray:
    genomes = build_candidates(batch).astype(np.float64)
    return -np.sum((genomes - 0.3) ** 2, axis=1)


def slope_fitness(batch) -> np.ndarray:
    return build_candidates(batch).astype(np.float64).sum(axis=1)


# --- (1) one generation against the formulas ---------------------------------------------------


def test_constants_for_n3_lambda6_match_hand_values() -> None:
    engine = authors(N, popsize=LAM).authors
    # ln 4 − ln i = 1.386294, 0.693147, 0.287682; sum 2.367124.
    np.testing.assert_allclose(engine.weights, [0.5856451, 0.2928226, 0.1215323], rtol=1e-6)
    assert engine.mu_eff == pytest.approx(2.2548151, rel=1e-7)
    assert engine.c_c == pytest.approx(4 / 7)
    assert engine.c_sigma == pytest.approx(0.5154343, rel=1e-6)  # 4.254815 / 8.254815
    assert engine.c_cov == pytest.approx(0.1120017, rel=1e-6)
    assert engine.d_sigma == pytest.approx(1.5154343, rel=1e-6)  # √(1.25/4) < 1: 1 + c_σ
    assert engine.chi_n == pytest.approx(1.5968775, rel=1e-7)
    assert engine.hsig_threshold == pytest.approx(1.9)


INITIAL = {
    "mean": X0,
    "sigma": 0.5,
    "p_c": np.zeros(N),
    "p_sigma": np.zeros(N),
    "C": np.eye(N),
    "B": np.eye(N),
    "d": np.ones(N),
}


def reference_generation(state: dict, z: np.ndarray, fitness: np.ndarray) -> dict:
    """One generation from ``state`` (m, σ, p_c, p_σ, C, B, d): the formulas, step by step."""
    m, sigma, C_old, B, d = state["mean"], state["sigma"], state["C"], state["B"], state["d"]
    n, lam = len(m), len(fitness)
    mu = lam // 2
    raw = [math.log(mu + 1) - math.log(i) for i in range(1, mu + 1)]
    w = [r / sum(raw) for r in raw]
    mu_eff = 1.0 / sum(wi * wi for wi in w)
    c_c = 4.0 / (n + 4)
    c_s = (mu_eff + 2) / (n + mu_eff + 3)
    c_cov = (1 / mu_eff) * 2 / (n + 1.4) ** 2 + (1 - 1 / mu_eff) * (2 * mu_eff - 1) / (
        (n + 2) ** 2 + 2 * mu_eff
    )
    d_s = 1 + 2 * max(0.0, math.sqrt((mu_eff - 1) / (n + 1)) - 1) + c_s
    chi = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
    # x_k = m + σ B D z_k
    x = [
        [m[a] + sigma * sum(B[a][j] * d[j] * z[k][j] for j in range(n)) for a in range(n)]
        for k in range(lam)
    ]
    order = sorted(range(lam), key=lambda k: -fitness[k])  # stable: ties keep index order
    z_w = [sum(w[i] * z[order[i]][j] for i in range(mu)) for j in range(n)]
    mean = [sum(w[i] * x[order[i]][a] for i in range(mu)) for a in range(n)]
    g_s = math.sqrt(c_s * (2 - c_s) * mu_eff)
    p_s = [
        (1 - c_s) * state["p_sigma"][a] + g_s * sum(B[a][j] * z_w[j] for j in range(n))
        for a in range(n)
    ]
    ps_norm = math.sqrt(sum(v * v for v in p_s))
    h = 1.0 if ps_norm / chi < 1.4 + 2 / (n + 1) else 0.0
    g_c = math.sqrt(c_c * (2 - c_c) * mu_eff)
    p_c = [
        (1 - c_c) * state["p_c"][a] + h * g_c * sum(B[a][j] * d[j] * z_w[j] for j in range(n))
        for a in range(n)
    ]
    C = [[0.0] * n for _ in range(n)]
    C_textbook = [[0.0] * n for _ in range(n)]
    for a in range(n):
        for b in range(n):
            rank_one = p_c[a] * p_c[b] + (1 - h) * c_c * (2 - c_c) * C_old[a][b]
            # The quirk: x_i − m_old, not (x_i − m_old)/σ.
            rank_mu = sum(
                w[i] * (x[order[i]][a] - m[a]) * (x[order[i]][b] - m[b]) for i in range(mu)
            )
            C[a][b] = (1 - c_cov) * C_old[a][b] + c_cov / mu_eff * rank_one
            C_textbook[a][b] = C[a][b] + c_cov * (1 - 1 / mu_eff) * rank_mu / sigma**2
            C[a][b] += c_cov * (1 - 1 / mu_eff) * rank_mu
    root = math.sqrt(1 - (1 - c_s) ** 2)  # the textbook's normalisation in generation 1
    return {
        "x": np.array(x),
        "mean": np.array(mean),
        "p_sigma": np.array(p_s),
        "p_c": np.array(p_c),
        "hsig": bool(h),
        "hsig_textbook_gen1": ps_norm / root / chi < 1.4 + 2 / (n + 1),
        "C": np.array(C),
        "C_textbook": np.array(C_textbook),
        "sigma": sigma * math.exp(c_s / d_s * (ps_norm / chi - 1)),
    }


def assert_matches(algo, expected: dict) -> None:
    engine = algo.authors
    assert engine.hsig is expected["hsig"]
    np.testing.assert_allclose(algo.centre, expected["mean"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(engine.p_sigma, expected["p_sigma"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(engine.p_c, expected["p_c"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(engine.C, expected["C"], rtol=1e-12, atol=1e-14)
    assert engine.sigma == pytest.approx(expected["sigma"], rel=1e-12)


@pytest.mark.parametrize(
    ("scale", "hsig", "hsig_textbook"),
    [
        (1.0, True, True),  # ‖z_w‖ = 1.30
        (1.7, True, False),  # ‖z_w‖ = 2.21: only the root the authors' step count removes says 0
        (2.5, False, False),  # ‖z_w‖ = 3.24: h = 0, so no p_c increment and the (1 − h) term
    ],
)
def test_two_generations_match_the_formulas(scale: float, hsig: bool, hsig_textbook: bool) -> None:
    z = scale * Z_BASE
    algo = authors(N, popsize=LAM, x0=X0)
    algo.rng = FixedNormals(z)
    batch = algo.ask()
    expected = reference_generation(INITIAL, z, FITNESS)
    np.testing.assert_array_equal(batch.explicit, expected["x"].astype(np.float32))
    np.testing.assert_array_equal(batch.centre, X0)
    algo.tell(FITNESS)
    assert expected["hsig"] is hsig and expected["hsig_textbook_gen1"] is hsig_textbook
    assert_matches(algo, expected)
    engine = algo.authors
    # With σ = 0.5 the σ² quirk shrinks the rank-μ term fourfold: far from the textbook C.
    assert np.abs(engine.C - expected["C_textbook"]).max() > 1e-3
    # B and D decompose that C; generation 2 starts from non-zero paths and B D ≠ I.
    np.testing.assert_allclose(engine.C @ engine.B, engine.B * engine.d**2, atol=1e-12)
    assert np.abs(engine.B * engine.d - np.eye(N)).max() > 0.01
    state = {key: np.array(value).tolist() for key, value in engine.get_state().items()}
    second = algo.ask()
    fitness = FITNESS[::-1].copy()
    expected = reference_generation(state, z, fitness)
    np.testing.assert_allclose(second.explicit, expected["x"].astype(np.float32), rtol=2e-7)
    algo.tell(fitness)
    assert_matches(algo, expected)


def test_update_uses_the_float64_samples_not_the_float32_candidates() -> None:
    algo = authors(N, popsize=LAM, x0=X0)
    algo.rng = FixedNormals(Z_BASE / 3)  # 0.5 z / 3 is not a float32 value
    batch = algo.ask()
    algo.tell(FITNESS)
    expected = reference_generation(INITIAL, Z_BASE / 3, FITNESS)["mean"]
    np.testing.assert_allclose(algo.centre, expected, rtol=0, atol=1e-15)
    from_float32 = algo.authors.weights @ batch.explicit[TOP].astype(np.float64)
    assert np.abs(algo.centre - from_float32).max() > 1e-9


# --- (2) the reset ----------------------------------------------------------------------------


def diverged_engine(sigma: float, C: np.ndarray) -> AuthorsCMA:
    engine = AuthorsCMA(N, LAM, X0, 0.5)
    engine.mean = np.array([1.5, -2.0, 0.25])
    engine.p_c = np.array([0.1, 0.2, -0.3])
    engine.p_sigma = np.array([1.0, -1.0, 2.0])
    engine.B = np.eye(N)[[1, 0, 2]]
    engine.d = np.array([2.0, 3.0, 4.0])
    engine.sigma, engine.C = sigma, C
    return engine


def full(value: float) -> np.ndarray:
    return np.full((N, N), value)


@pytest.mark.parametrize(
    ("sigma", "C", "fires"),
    [
        (10.0, np.eye(N), True),  # σ ≥ 10
        (9.99, np.eye(N), False),
        (0.5, 100.0 * np.eye(N), True),  # S = 300 / 3 = 100
        (0.5, 99.9 * np.eye(N), False),
        (0.5, full(33.34), True),  # S = 9 · 33.34 / 3 = 100.02: all n² entries, over n
        (0.5, full(-33.34), True),  # absolute values
        (0.5, full(33.3), False),  # S = 99.9 (the mean over n² entries would be 33.3)
        (5.0, 20.0 * np.eye(N), True),  # σ ≥ 5 and S ≥ 20
        (5.0, 19.99 * np.eye(N), False),
        (4.99, 20.0 * np.eye(N), False),
        (4.99, 99.0 * np.eye(N), False),
        (7.0, full(6.67), True),  # S = 20.01
    ],
)
def test_reset_fires_exactly_under_the_three_conditions(
    sigma: float, C: np.ndarray, fires: bool
) -> None:
    engine = diverged_engine(sigma, C)
    before = engine.get_state()
    assert engine.reset_if_diverged() is fires
    after = engine.get_state()
    np.testing.assert_array_equal(after["mean"], before["mean"])  # the mean is never reset
    if not fires:
        assert engine.resets == 0
        for key in ("C", "B", "d", "p_c", "p_sigma"):
            np.testing.assert_array_equal(after[key], before[key])
        assert engine.sigma == sigma
        return
    assert engine.resets == 1
    np.testing.assert_array_equal(engine.p_c, np.zeros(N))
    np.testing.assert_array_equal(engine.p_sigma, np.zeros(N))
    for matrix in (engine.C, engine.B, np.diag(engine.d)):
        np.testing.assert_array_equal(matrix, np.eye(N))
    assert engine.sigma == 0.5


def test_a_run_resets_and_keeps_its_mean() -> None:
    """On a slope σ and C grow (C through the σ² quirk) until the authors' reset fires."""
    algo = authors(5, popsize=8, seed=2)
    for _ in range(400):
        batch = algo.ask()
        z, solutions = algo._pending[1]["z"], algo._pending[1]["solutions"]
        fitness = slope_fitness(batch)
        algo.tell(fitness)
        if algo.authors.resets:
            break
    engine = algo.authors
    assert engine.resets == 1
    top = np.argsort(-fitness, kind="stable")[: len(engine.weights)]
    np.testing.assert_allclose(algo.centre, engine.weights @ solutions[top], rtol=1e-14)
    assert engine.sigma == 0.5 and algo.sigma_mean == 0.5
    np.testing.assert_array_equal(engine.C, np.eye(5))
    np.testing.assert_array_equal(engine.p_c, np.zeros(5))
    np.testing.assert_array_equal(engine.p_sigma, np.zeros(5))
    nxt = algo.ask()  # B = D = I again: x = m + 0.5 z exactly
    z = algo._pending[1]["z"]
    np.testing.assert_array_equal(nxt.explicit, (algo.centre + 0.5 * z).astype(np.float32))


def test_reset_returns_sigma_to_the_sigma_option() -> None:
    engine = AuthorsCMA(N, LAM, X0, 0.2)
    engine.sigma = 10.0
    assert engine.reset_if_diverged() and engine.sigma == 0.2


# --- (3) positive weights only ------------------------------------------------------------------


@pytest.mark.parametrize("popsize", [2, 3, 6, 7, 20, 41])
def test_weights_are_mu_positive_log_weights(popsize: int) -> None:
    weights = authors(4, popsize=popsize).authors.weights
    mu = popsize // 2
    expected = np.log(mu + 1) - np.log(np.arange(1, mu + 1))
    assert weights.shape == (mu,)
    assert np.all(weights > 0) and np.all(np.diff(weights) < 0)
    assert weights.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(weights, expected / expected.sum(), rtol=1e-15)


def _state_after_one_tell(update: str, fitness: np.ndarray) -> np.ndarray:
    algo = make("cma_es", 6, popsize=10, seed=5, update=update)
    algo.ask()
    algo.tell(fitness)
    if update == "authors":
        return np.concatenate([algo.authors.C.ravel(), [algo.authors.sigma], algo.centre])
    return np.concatenate([np.asarray(algo.es.sm.C).ravel(), [algo.es.sigma], algo.centre])


def test_the_worst_half_never_enters_the_update() -> None:
    """Reorder the λ − μ worst: nothing changes (cma's active CMA, by contrast, reacts)."""
    fitness = np.array([5.0, 1.0, 9.0, 2.0, 8.0, 3.0, 7.0, 4.0, 6.0, 0.0])
    shuffled = fitness.copy()
    worst = np.argsort(fitness)[:5]  # values 0-4
    shuffled[worst] = fitness[worst][::-1]  # the worst become the fifth-worst, and so on
    np.testing.assert_array_equal(
        _state_after_one_tell("authors", fitness), _state_after_one_tell("authors", shuffled)
    )
    cma_state = _state_after_one_tell("cma", fitness)
    assert not np.array_equal(cma_state, _state_after_one_tell("cma", shuffled))


# --- (4) checkpoints ----------------------------------------------------------------------------


@pytest.mark.parametrize("mid_generation", [False, True])
@pytest.mark.parametrize("eigensolver", ["eig", "eigh"])
def test_state_round_trip_continues_bit_identically(mid_generation: bool, eigensolver: str) -> None:
    def run(algo, generations: int) -> list:
        history = []
        for _ in range(generations):
            np.random.seed(np.random.randint(1 << 30))  # someone else using np.random
            batch = algo.ask()
            algo.tell(slope_fitness(batch) if algo.generation < 40 else sphere_fitness(batch))
            history.append((batch.explicit, algo.centre, algo.sigma_mean, algo.authors.C))
        return history

    algo = authors(7, popsize=8, seed=11, x0=np.full(7, -0.2), eigensolver=eigensolver)
    run(algo, 45)  # slope first: the checkpoint comes after resets
    assert algo.authors.resets >= 1
    if mid_generation:
        algo.ask()
    state = pickle.loads(pickle.dumps(algo.state_dict()))
    assert _is_plain(state)
    resumed = make("cma_es", 7)  # options come back from the state
    resumed.load_state_dict(state)
    assert resumed.options["update"] == "authors" and resumed.authors.resets == algo.authors.resets
    expected, got = run(algo, 12), run(resumed, 12)
    for (x1, m1, s1, c1), (x2, m2, s2, c2) in zip(expected, got, strict=True):
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(m1, m2)
        np.testing.assert_array_equal(c1, c2)
        assert s1 == s2
    assert resumed.best_fitness == algo.best_fitness
    np.testing.assert_array_equal(resumed.best_genome, algo.best_genome)


def test_runs_depend_on_the_seed_option_only() -> None:
    def centres(seed: int) -> np.ndarray:
        algo = authors(5, popsize=6, seed=seed)
        for _ in range(5):
            np.random.seed(np.random.randint(1 << 30))
            algo.tell(sphere_fitness(algo.ask()))
        return algo.centre

    np.testing.assert_array_equal(centres(9), centres(9))
    assert not np.array_equal(centres(9), centres(10))


# --- (5) it optimises -----------------------------------------------------------------------------


N_SPHERE = 50
OPTIMUM = np.random.default_rng(42).uniform(-1.0, 1.0, N_SPHERE)


def test_sphere_within_1e_6_of_the_optimum() -> None:
    """The problem and budget of cma_es in test_algorithms_convergence (needs 7.6 k; cma 7.7 k)."""
    algo = authors(N_SPHERE, seed=7)
    spent = 0
    while spent < 10_000 and np.linalg.norm(algo.centre - OPTIMUM) > 1e-6:
        batch = algo.ask()
        genomes = build_candidates(batch).astype(np.float64)
        algo.tell(-np.sum((genomes - OPTIMUM) ** 2, axis=1))
        spent += batch.num_candidates
    assert np.linalg.norm(algo.centre - OPTIMUM) <= 1e-6, spent
    assert algo.authors.resets == 0


def test_rosenbrock_improves() -> None:
    def rosenbrock(x: np.ndarray) -> np.ndarray:
        return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)

    x0 = -np.ones(10)  # f(x0) = 3636
    algo = authors(10, seed=1, x0=x0)
    spent = 0
    while spent < 10_000:
        batch = algo.ask()
        algo.tell(-rosenbrock(build_candidates(batch).astype(np.float64)))
        spent += batch.num_candidates
    assert rosenbrock(algo.centre[None])[0] < 0.01 * rosenbrock(x0[None])[0]


# --- eigensolvers -------------------------------------------------------------------------------


def test_eigensolvers_both_decompose_c() -> None:
    """'eig' (the authors'): C B = B D². 'eigh': also orthonormal B, so B D² Bᵀ = C."""
    for eigensolver in ("eig", "eigh"):
        algo = authors(20, popsize=6, seed=3, eigensolver=eigensolver)
        for _ in range(3):
            algo.tell(sphere_fitness(algo.ask()))
        engine = algo.authors
        np.testing.assert_allclose(engine.C @ engine.B, engine.B * engine.d**2, atol=1e-12)
        assert engine.eigensolver == eigensolver
    np.testing.assert_allclose(engine.B.T @ engine.B, np.eye(20), atol=1e-12)
    np.testing.assert_allclose((engine.B * engine.d**2) @ engine.B.T, engine.C, atol=1e-12)


# --- (6) defaults and options -------------------------------------------------------------------


def test_sigma_x0_and_popsize_are_honoured() -> None:
    x0 = np.linspace(-1.0, 1.0, 7)
    algo = authors(7, x0=x0, sigma=0.25, popsize=8)
    batch = algo.ask()
    assert batch.explicit.shape == (8, 7) and batch.explicit.dtype == np.float32
    np.testing.assert_array_equal(algo.centre, x0)
    assert algo.sigma_mean == 0.25
    assert authors(1206).popsize == 4 + int(np.floor(3 * np.log(1206)))
    assert authors(4).sigma_mean == 0.5  # the authors' σ0


def test_update_cma_is_the_default_and_unchanged() -> None:
    default, explicit = make("cma_es", 5, seed=4), make("cma_es", 5, seed=4, update="cma")
    assert default.options["update"] == "cma" and default.authors is None
    assert default.options["eigensolver"] is None
    assert isinstance(default.es, cma.CMAEvolutionStrategy)
    settings = {
        "popsize": default.popsize,
        "seed": np.nan,
        "randn": _Randn(4),
        "verbose": -9,
        "verb_log": 0,
    }
    direct = cma.CMAEvolutionStrategy(np.zeros(5), 0.5, {**settings, "verb_disp": 0})
    for _ in range(4):
        solutions = np.array(direct.ask())
        for algo in (default, explicit):
            batch = algo.ask()
            np.testing.assert_array_equal(batch.explicit, solutions.astype(np.float32))
            algo.tell(sphere_fitness(batch))
        direct.tell(list(solutions), (-sphere_fitness(batch)).tolist())
        np.testing.assert_array_equal(default.centre, direct.mean)
        np.testing.assert_array_equal(explicit.centre, direct.mean)


@pytest.mark.parametrize(
    ("options", "fragments"),
    [
        ({"update": "Authors"}, ["'update'", "one of 'cma', 'authors'", "'Authors'"]),
        ({"update": 1}, ["'update'", "one of 'cma', 'authors'"]),
        ({"update": "authors", "eigensolver": "qr"}, ["'eigensolver'", "one of 'eig', 'eigh'"]),
        ({"eigensolver": "eigh"}, ["'eigensolver' applies to update 'authors' only"]),
        (
            {"update": "authors", "cma_options": {"CMA_active": False}},
            ["'cma_options' applies to update 'cma' only", "CMA_active"],
        ),
        ({"update": "authors", "popsize": 1}, ["'popsize'", ">= 2"]),
        ({"update": "authors", "sigma": 0.0}, ["'sigma'", "(0.0"]),
    ],
)
def test_bad_options_name_the_option(options: dict, fragments: list[str]) -> None:
    with pytest.raises(ValueError) as error:
        make("cma_es", 5, **options)
    message = str(error.value)
    assert message.startswith("cma_es: ")
    for fragment in fragments:
        assert fragment in message


def test_authors_update_refuses_humanoid_scale() -> None:
    with pytest.raises(ValueError, match="needs 222 GB per n × n matrix"):
        authors(166_673)
