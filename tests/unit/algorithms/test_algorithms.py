"""es_optimizer.algorithms: the common interface, options, candidates, noise table, resume."""

from __future__ import annotations

import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from es_optimizer.algorithms import make, names
from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.candidates import build_candidates, perturbation
from es_optimizer.algorithms.noise import NoiseTable, get_table

ALGORITHMS = ["cma_es", "openai_es", "snes", "xnes"]
SMALL_TABLE = 1 << 16  # seeded algorithms in tests: a 256 KB table builds in ~1 ms


def small(name: str, num_params: int, **options) -> object:
    """An algorithm with a small noise table where it has one."""
    if name in ("openai_es", "snes"):
        options.setdefault("noise_table_size", SMALL_TABLE)
    return make(name, num_params, **options)


def sphere_fitness(batch: CandidateBatch) -> np.ndarray:
    """Evaluator-style fitness: rebuild the float32 genomes, score −‖x − 0.3‖²."""
    genomes = build_candidates(batch).astype(np.float64)
    return -np.sum((genomes - 0.3) ** 2, axis=1)


def test_registry_lists_the_four() -> None:
    assert names() == ALGORITHMS


@pytest.mark.parametrize("name", ALGORITHMS)
@pytest.mark.parametrize(
    ("options", "fragments"),
    [
        ({"popsize": 1}, ["'popsize'", ">= 2"]),
        ({"popsize": 2.5}, ["'popsize'", "integer"]),
        ({"sigma": 0.0}, ["'sigma'", "(0.0"]),
        ({"sigma": -1.0}, ["'sigma'", "(0.0"]),
        ({"sigma": float("nan")}, ["'sigma'", "finite"]),
        ({"seed": -1}, ["'seed'", "[0,"]),
        ({"x0": [0.0, 1.0]}, ["'x0'", "5 finite numbers"]),
        ({"sigmaa": 1.0}, ["unknown option", "sigmaa", "valid options", "popsize"]),
    ],
)
def test_bad_options_raise_clear_errors(name: str, options: dict, fragments: list[str]) -> None:
    with pytest.raises(ValueError) as error:
        make(name, 5, **options)
    for fragment in fragments:
        assert fragment in str(error.value)
    assert name in str(error.value)


@pytest.mark.parametrize(
    ("name", "options", "fragment"),
    [
        ("openai_es", {"popsize": 5}, "an even integer >= 2"),
        ("openai_es", {"ties": "dense"}, "'ties' must be one of 'ordinal', 'average'"),
        ("openai_es", {"beta1": 1.0}, "'beta1' must be in [0, 1)"),
        ("openai_es", {"noise_table_size": 4}, "'noise_table_size' must be >= num_params"),
        ("snes", {"authors_centre_step": 1}, "'authors_centre_step' must be true or false"),
        ("xnes", {"eta_A": 0.0}, "'eta_A' must be a finite number in (0.0"),
        ("cma_es", {"cma_options": {"popsize": 8}}, "may not set popsize"),
        ("cma_es", {"cma_options": {"no_such": 1}}, "unknown keys ['no_such']"),
    ],
)
def test_algorithm_specific_bad_options(name: str, options: dict, fragment: str) -> None:
    with pytest.raises(ValueError) as error:
        make(name, 5, **options)
    assert fragment in str(error.value)


@pytest.mark.parametrize("num_params", [0, -3, 2.0, True])
def test_bad_num_params(num_params: object) -> None:
    with pytest.raises(ValueError, match="num_params must be an integer >= 1"):
        make("snes", num_params)


@pytest.mark.parametrize("name", ["cma_es", "xnes"])
def test_full_covariance_refuses_humanoid_scale(name: str) -> None:
    with pytest.raises(ValueError, match="needs 222 GB per n × n matrix"):
        make(name, 166_673)


@pytest.mark.parametrize("name", ALGORITHMS)
def test_tell_validates_fitness(name: str) -> None:
    algo = small(name, 5, popsize=6)
    with pytest.raises(RuntimeError, match="without a pending ask"):
        algo.tell(np.zeros(6))
    algo.ask()
    with pytest.raises(ValueError, match="expected 6 fitness values"):
        algo.tell(np.zeros(5))
    with pytest.raises(ValueError, match=r"finite; candidates \[2, 4\]"):
        algo.tell([0, 0, np.nan, 0, np.inf, 0])
    algo.tell(np.arange(6.0))  # the pending batch survives rejected tells
    assert algo.generation == 1


@pytest.mark.parametrize("name", ALGORITHMS)
def test_ask_is_idempotent_until_tell(name: str) -> None:
    algo = small(name, 5)
    first = algo.ask()
    assert algo.ask() is first
    algo.tell(sphere_fitness(first))
    second = algo.ask()
    assert second.generation == 1
    assert not np.array_equal(build_candidates(first), build_candidates(second))


@pytest.mark.parametrize("name", ALGORITHMS)
def test_x0_sigma_and_popsize_defaults(name: str) -> None:
    x0 = np.linspace(-1.0, 1.0, 7)
    algo = small(name, 7, x0=x0, sigma=0.25, popsize=8)
    batch = algo.ask()
    assert batch.num_candidates == 8 and batch.num_params == 7
    np.testing.assert_array_equal(algo.centre, x0)
    np.testing.assert_array_equal(batch.centre, x0)
    assert algo.centre.dtype == np.float64
    assert algo.sigma_mean == pytest.approx(0.25, rel=1e-4)  # cma: within its own rounding
    default = small(name, 1206)
    expected = 40 if name == "openai_es" else 4 + int(np.floor(3 * np.log(1206)))
    assert default.popsize == expected


@pytest.mark.parametrize("name", ALGORITHMS)
def test_best_ever_and_generation_best_are_the_evaluated_genomes(name: str) -> None:
    algo = small(name, 6, popsize=8, seed=3)
    assert algo.best_genome is None and algo.generation_best is None
    history = []
    for _ in range(5):
        batch = algo.ask()
        genomes = build_candidates(batch)
        fitness = sphere_fitness(batch)
        algo.tell(fitness)
        history.append((genomes, fitness))
        winner = int(np.argmax(fitness))
        np.testing.assert_array_equal(algo.generation_best.genome, genomes[winner])
        assert algo.generation_best.fitness == fitness[winner]
    overall = max((f.max(), g[int(np.argmax(f))]) for g, f in history)
    assert algo.best_fitness == overall[0]
    np.testing.assert_array_equal(algo.best_genome, overall[1])
    assert algo.best_genome.dtype == np.float32


# --- candidates ------------------------------------------------------------------------------


def test_seeded_candidates_are_centre_plus_sigma_times_table_slices() -> None:
    for name, mirrored in (("openai_es", True), ("snes", False)):
        algo = small(name, 9, popsize=6, seed=5, x0=np.linspace(0.0, 2.0, 9))
        algo.tell(sphere_fitness(algo.ask()))  # sNES: a per-parameter sigma by now
        batch = algo.ask()
        assert batch.seeded and batch.mirrored == mirrored and batch.explicit is None
        assert batch.noise_indices.dtype == np.int64
        assert batch.noise_indices.shape == ((3,) if mirrored else (6,))
        table = NoiseTable(batch.noise_seed, batch.noise_table_size).data  # built afresh
        expected = []
        for k in range(6):
            pair, sign = (k // 2, (-1.0) ** k) if mirrored else (k, 1.0)
            eps = table[batch.noise_indices[pair] : batch.noise_indices[pair] + 9]
            expected.append(batch.centre + sign * (batch.sigma * eps.astype(np.float64)))
        np.testing.assert_array_equal(build_candidates(batch), np.float32(expected))
        np.testing.assert_array_equal(build_candidates(batch, [6]), np.float32([batch.centre]))
        np.testing.assert_array_equal(build_candidates(batch, [4, 1]), np.float32(expected)[[4, 1]])


@pytest.mark.parametrize("name", ["cma_es", "xnes"])
def test_explicit_candidates_are_the_rows(name: str) -> None:
    algo = make(name, 4, popsize=5, seed=2)
    batch = algo.ask()
    assert not batch.seeded and batch.sigma is None and batch.noise_indices is None
    assert batch.explicit.shape == (5, 4) and batch.explicit.dtype == np.float32
    np.testing.assert_array_equal(build_candidates(batch), batch.explicit)
    np.testing.assert_array_equal(build_candidates(batch, [5]), np.float32([batch.centre]))


def test_build_candidates_rejects_bad_ids() -> None:
    batch = small("openai_es", 3, popsize=4).ask()
    for bad in (-1, 5):
        with pytest.raises(ValueError, match=r"out of range \[0, 4\]"):
            build_candidates(batch, [bad])


def test_mirrored_pairs_are_exact_negatives() -> None:
    at_zero = small("openai_es", 50, popsize=10).ask()
    genomes = build_candidates(at_zero)
    np.testing.assert_array_equal(genomes[0::2], -genomes[1::2])
    shifted = small("openai_es", 50, popsize=10, x0=np.full(50, 0.7)).ask()
    for i in range(5):
        plus, minus = perturbation(shifted, 2 * i), perturbation(shifted, 2 * i + 1)
        np.testing.assert_array_equal(plus, -minus)
        assert np.any(plus != 0)


def test_update_uses_the_perturbations_evaluators_rebuild() -> None:
    """Recover ε from build_candidates' genomes and predict each algorithm's centre step."""
    n, fitness_weights = 8, np.linspace(-1.0, 1.0, 8)

    def linear(batch: CandidateBatch) -> np.ndarray:
        return build_candidates(batch).astype(np.float64) @ fitness_weights

    # OpenAI-ES at θ = 0 with no decay: candidates are exactly ±float32(σ ε_i).
    es = small("openai_es", n, popsize=6, seed=1, weight_decay=0.0)
    batch = es.ask()
    genomes = build_candidates(batch).astype(np.float64)
    fitness = linear(batch)
    es.tell(fitness)
    ranks = np.argsort(np.argsort(fitness)) / 5.0 - 0.5
    eps = (genomes[0::2] - genomes[1::2]) / (2 * 0.02)
    expected_g = (ranks[0::2] - ranks[1::2]) @ eps / 6
    np.testing.assert_allclose(es.gradient, expected_g, rtol=1e-6, atol=1e-9)

    # sNES: μ ← μ + σ Σ w_k ε_k over the 4 best of 8, linear ranks 4, 3, 2, 1 over 10.
    snes = small("snes", n, popsize=8, seed=2, x0=np.full(n, 0.5), sigma=0.1)
    batch = snes.ask()
    genomes = build_candidates(batch).astype(np.float64)
    fitness = linear(batch)
    snes.tell(fitness)
    top = np.argsort(-fitness)[:4]
    step = np.array([4, 3, 2, 1]) / 10 @ (genomes[top] - 0.5)
    np.testing.assert_allclose(snes.centre - 0.5, step, rtol=1e-5, atol=1e-8)

    # xNES: μ ← μ + A Σ u_k s_k = μ + Σ u_k (x_k − μ), log-rank u on the 3 best of 6.
    xnes = make("xnes", n, popsize=6, seed=3, x0=np.full(n, -0.5))
    batch = xnes.ask()
    genomes = build_candidates(batch).astype(np.float64)
    fitness = linear(batch)
    xnes.tell(fitness)
    weights = np.log(4) - np.log([1, 2, 3])
    step = (weights / weights.sum()) @ (genomes[np.argsort(-fitness)[:3]] + 0.5)
    np.testing.assert_allclose(xnes.centre + 0.5, step, rtol=1e-5, atol=1e-6)

    # CMA-ES: the new mean is a weighted mean of the evaluated genomes (μ = 3 of 6).
    cmaes = make("cma_es", n, popsize=6, seed=4)
    batch = cmaes.ask()
    genomes = build_candidates(batch).astype(np.float64)
    cmaes.tell(linear(batch))
    top = genomes[np.argsort(-linear(batch))[:3]]
    coefficients, *_ = np.linalg.lstsq(top.T, cmaes.centre, rcond=None)
    np.testing.assert_allclose(top.T @ coefficients, cmaes.centre, atol=1e-6)
    assert np.all(np.diff(coefficients) < 0) and coefficients.sum() == pytest.approx(1, abs=1e-5)


# --- noise table --------------------------------------------------------------------------------


def test_noise_table_is_deterministic_float32_and_cached() -> None:
    a, b = NoiseTable(7, 10_000), NoiseTable(7, 10_000)
    assert a.data.dtype == np.float32 and a.data.shape == (10_000,)
    np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(a.data, NoiseTable(8, 10_000).data)
    assert abs(a.data.mean()) < 0.05 and abs(a.data.std() - 1) < 0.05
    # Its own stream: not the normals an algorithm seeded with the same integer would draw.
    same_seed = np.random.default_rng(7).standard_normal(100, dtype=np.float32)
    assert not np.array_equal(a.data[:100], same_seed)
    assert get_table(7, 10_000) is get_table(7, 10_000)
    with pytest.raises(ValueError, match="read-only"):
        a.data[0] = 1.0


def test_noise_table_indices_slices_and_weighted_sums() -> None:
    table = NoiseTable(3, 1_000)
    rng = np.random.default_rng(0)
    indices = table.sample_indices(rng, 5_000, 100)
    assert indices.dtype == np.int64 and indices.min() == 0 and indices.max() == 900
    with pytest.raises(ValueError, match="out of range"):
        table.slice(901, 100)
    with pytest.raises(ValueError, match="does not fit"):
        table.sample_indices(rng, 1, 1_001)
    picks, weights = indices[:7], np.array([0.5, -1.0, 0.0, 2.0, 0.25, -0.125, 3.0])
    dense = np.stack([table.slice(i, 100) for i in picks]).astype(np.float64)
    total, squares = table.weighted_sums(picks, weights, 100, squares=True)
    np.testing.assert_allclose(total, weights @ dense, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(squares, weights @ dense**2, rtol=1e-12, atol=1e-12)


# --- checkpoints ----------------------------------------------------------------------------


def _is_plain(value: object) -> bool:
    if isinstance(value, dict):
        return all(isinstance(k, str) and _is_plain(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_is_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float, str, bytes, np.ndarray))


RESUME_SCRIPT = textwrap.dedent(
    """
    import pickle, sys
    import numpy as np
    from es_optimizer.algorithms import make
    from es_optimizer.algorithms.candidates import build_candidates

    np.random.seed(12345)  # a different global stream must not matter
    jobs = pickle.load(open(sys.argv[1], "rb"))
    out = {}
    for key, (name, state, generations) in jobs.items():
        algo = make(name, state["num_params"])  # options come back from the state
        algo.load_state_dict(state)
        centres = []
        for _ in range(generations):
            batch = algo.ask()
            genomes = build_candidates(batch).astype(np.float64)
            algo.tell(-np.sum((genomes - 0.3) ** 2, axis=1))
            centres.append(algo.centre)
        out[key] = (np.array(centres), algo.best_genome, algo.best_fitness, algo.sigma_mean)
    pickle.dump(out, open(sys.argv[2], "wb"))
    """
)


def test_resume_in_a_fresh_process_is_bit_identical(tmp_path: Path) -> None:
    """Stop after k generations (and once mid-generation), pickle, continue in a new process."""
    k, more = 3, 4
    jobs, expected = {}, {}
    for name in ALGORITHMS:
        for mid_generation in (False, True):
            algo = small(name, 12, popsize=8, seed=11, x0=np.full(12, -0.2))
            for _ in range(k):
                algo.tell(sphere_fitness(algo.ask()))
            if mid_generation:
                algo.ask()  # checkpoint with a generation in flight
            state = algo.state_dict()
            assert _is_plain(state), name
            jobs[(name, mid_generation)] = (name, pickle.loads(pickle.dumps(state)), more)
            centres = []
            for _ in range(more):
                algo.tell(sphere_fitness(algo.ask()))
                centres.append(algo.centre)
            expected[(name, mid_generation)] = (
                np.array(centres),
                algo.best_genome,
                algo.best_fitness,
                algo.sigma_mean,
            )
    jobs_file, out_file = tmp_path / "jobs.pkl", tmp_path / "out.pkl"
    jobs_file.write_bytes(pickle.dumps(jobs))
    subprocess.run(
        [sys.executable, "-c", RESUME_SCRIPT, str(jobs_file), str(out_file)],
        cwd=REPO,
        check=True,
        timeout=120,
    )
    resumed = pickle.loads(out_file.read_bytes())
    for key, (centres, best_genome, best_fitness, sigma_mean) in expected.items():
        got = resumed[key]
        np.testing.assert_array_equal(got[0], centres, err_msg=str(key))
        np.testing.assert_array_equal(got[1], best_genome, err_msg=str(key))
        assert (got[2], got[3]) == (best_fitness, sigma_mean), key
        assert not np.array_equal(centres[0], centres[-1]), key  # it did move


@pytest.mark.parametrize("name", ALGORITHMS)
def test_load_state_dict_rejects_foreign_state(name: str) -> None:
    other = "snes" if name != "snes" else "xnes"
    state = small(other, 4).state_dict()
    with pytest.raises(ValueError, match="cannot load state"):
        small(name, 4).load_state_dict(state)
    with pytest.raises(ValueError, match="num_params 4, not 5"):
        small(name, 5).load_state_dict(small(name, 4).state_dict())


def test_cma_es_does_not_touch_the_global_numpy_stream() -> None:
    def run() -> np.ndarray:
        algo = make("cma_es", 5, popsize=6, seed=9)
        for _ in range(3):
            np.random.seed(np.random.randint(1 << 30))  # someone else using np.random
            algo.tell(sphere_fitness(algo.ask()))
        return algo.centre

    np.testing.assert_array_equal(run(), run())
