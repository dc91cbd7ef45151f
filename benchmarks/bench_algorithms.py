"""Optimizer-side cost of the four algorithms, without any evaluation (prints, never asserts).

    .venv/bin/python benchmarks/bench_algorithms.py [--generations 10] [--no-convergence]

Measures, on one core (BLAS and torch threads pinned to 1 before numpy and torch load):
- ask+tell per generation for OpenAI-ES and sNES at Humanoid scale (n = 166,673, λ = 500) and
  for CMA-ES and xNES at n = 1,206, λ = 40, beside EvoTorch's counterparts measured in the
  same process on the same sizes when it is installed (`pip install .[benchmark]`): PGPE with
  Adam, a fixed σ and centred ranks for OpenAI-ES, SNES, XNES and CMAES;
- with EvoTorch, a convergence check on a shifted sphere (n = 200): each pair with the same
  λ, start and initial σ for the same number of evaluations, each with its own defaults;
- the noise table (one-off build, per-generation weighted sum) against a counter-based
  generator (numpy Philox keyed by (seed, generation, pair)) drawing 250 × 166,673 normals;
- bytes per generation an evaluator must receive: seed transport vs explicit genomes.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402 - the thread pinning must precede numpy
import time  # noqa: E402

import numpy as np  # noqa: E402

from es_optimizer.algorithms import make  # noqa: E402
from es_optimizer.algorithms.base import CandidateBatch  # noqa: E402
from es_optimizer.algorithms.candidates import build_candidates  # noqa: E402
from es_optimizer.algorithms.noise import DEFAULT_SIZE, get_table  # noqa: E402

HUMANOID_N, HUMANOID_POP = 166_673, 500
SMALL_N, SMALL_POP = 1_206, 40
TARGET_S = 0.15  # OpenAI-ES and sNES at Humanoid scale
SPHERE_N, SPHERE_EVALUATIONS = 200, 20_000
SPHERE_SIGMA = 0.1  # initial σ at most this: xNES's η_A ≈ 1/(2n) keeps σ = 1 for the budget
OPTIMUM = np.random.default_rng(42).uniform(-1.0, 1.0, SPHERE_N)

def time_generations(name: str, n: int, popsize: int, generations: int) -> float:
    """Mean seconds of ask() + tell(random fitness) after one warm-up generation."""
    algo = make(name, n, popsize=popsize, seed=1)
    rng = np.random.default_rng(0)
    algo.ask()  # warm-up: table build, first eigendecomposition
    algo.tell(rng.standard_normal(popsize))
    start = time.perf_counter()
    for _ in range(generations):
        algo.ask()
        algo.tell(rng.standard_normal(popsize))
    return (time.perf_counter() - start) / generations


# Candidate fields of a Generation message besides the arrays: mode (1), num_candidates and
# num_params (4 + 4), mirrored (1), noise_seed and noise_table_size (8 + 8), and a 4-byte
# length for each of the four arrays (centre, sigma, noise_indices, candidates).
FIXED_BYTES = 1 + 4 + 4 + 1 + 8 + 8 + 4 * 4


def wire_bytes(batch: CandidateBatch) -> int:
    """Bytes of the candidate fields of the Generation message carrying ``batch``."""
    arrays = [batch.centre, batch.sigma, batch.noise_indices, batch.explicit]
    return FIXED_BYTES + sum(a.nbytes for a in arrays if a is not None)


def load_evotorch():
    """EvoTorch's Problem and algorithm classes, torch on one thread; None when not installed."""
    try:
        import torch
        from evotorch import Problem
        from evotorch import algorithms as evotorch_algorithms
    except ImportError:
        print("evotorch not installed: pip install .[benchmark]")
        return None
    import logging
    import warnings

    torch.set_num_threads(1)  # one core, like ours (OMP_NUM_THREADS=1 was set before import)
    logging.getLogger("evotorch").setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", module="evotorch")
    return torch, Problem, evotorch_algorithms


def evotorch_peer(evotorch, name: str, problem, popsize: int, sigma: float):
    """EvoTorch's counterpart of our algorithm ``name`` with the same λ and initial σ.

    OpenAI-ES is PGPE with Adam (stepsize 0.01), a fixed σ (stdev learning rate 0),
    mirrored sampling and centred ranks; the others are EvoTorch's algorithms of that name.
    """
    torch, _problem, algorithms = evotorch
    start = torch.zeros(problem.solution_length)  # ours start at 0 too (no x0)
    if name == "openai_es":
        return algorithms.PGPE(
            problem, popsize=popsize, center_learning_rate=0.01, stdev_learning_rate=0.0,
            stdev_init=sigma, optimizer="adam", ranking_method="centered", symmetric=True,
            center_init=start,
        )
    peer = {"snes": algorithms.SNES, "xnes": algorithms.XNES, "cma_es": algorithms.CMAES}[name]
    return peer(problem, popsize=popsize, stdev_init=sigma, center_init=start)


def time_evotorch(evotorch, name: str, n: int, popsize: int, generations: int) -> float:
    """Mean seconds of one EvoTorch step minus its objective's own time, after one warm-up.

    The objective returns random fitness, as in :func:`time_generations`; what is left of a
    step is sampling the population, ranking and the update (EvoTorch materialises the λ × n
    population in every step, ours hands out seeds and the evaluators build the genomes).
    """
    torch, problem_class, _algorithms = evotorch
    spent_evaluating = [0.0]

    def random_fitness(population):
        start = time.perf_counter()
        fitness = torch.randn(population.shape[0])
        spent_evaluating[0] += time.perf_counter() - start
        return fitness

    problem = problem_class(
        "max", random_fitness, solution_length=n, initial_bounds=(-1.0, 1.0), vectorized=True,
        dtype=torch.float32, device="cpu",
    )
    searcher = evotorch_peer(evotorch, name, problem, popsize, make(name, n).options["sigma"])
    searcher.step()
    spent_evaluating[0] = 0.0
    start = time.perf_counter()
    for _ in range(generations):
        searcher.step()
    return (time.perf_counter() - start - spent_evaluating[0]) / generations


def time_with_genomes(name: str, n: int, popsize: int, generations: int) -> float:
    """Like :func:`time_generations`, plus building every genome on this core (seeded
    algorithms: what the evaluators do between them), the work EvoTorch's step includes."""
    algo = make(name, n, popsize=popsize, seed=1)
    rng = np.random.default_rng(0)
    build_candidates(algo.ask())
    algo.tell(rng.standard_normal(popsize))
    start = time.perf_counter()
    for _ in range(generations):
        build_candidates(algo.ask())
        algo.tell(rng.standard_normal(popsize))
    return (time.perf_counter() - start) / generations


def bench_ask_tell(generations: int, evotorch) -> None:
    print("ask+tell per generation, no evaluation, one core (EvoTorch: torch.set_num_threads(1))")
    print(f"  {'algorithm':<10} {'n':>8} {'λ':>4} {'ours':>9} {'EvoTorch':>9} {'ours/ET':>8}")
    cases = [
        ("openai_es", HUMANOID_N, HUMANOID_POP, "PGPE"),
        ("snes", HUMANOID_N, HUMANOID_POP, "SNES"),
        ("cma_es", SMALL_N, SMALL_POP, "CMAES"),
        ("xnes", SMALL_N, SMALL_POP, "XNES"),
    ]
    for name, n, popsize, peer in cases:
        # cma decomposes C lazily (every ~6 generations at n = 1,206): average over several.
        count = 6 * generations if name == "cma_es" else generations
        ours = time_generations(name, n, popsize, count)
        row = f"  {name:<10} {n:>8} {popsize:>4} {ours * 1e3:>7.1f}ms"
        if evotorch is None:
            print(row)
        else:
            theirs = time_evotorch(evotorch, name, n, popsize, count)
            print(f"{row} {theirs * 1e3:>7.1f}ms {ours / theirs:>8.3f}  (EvoTorch {peer})")
            if n == HUMANOID_N:
                built = time_with_genomes(name, n, popsize, generations)
                print(
                    f"  {'':<10} {'':>8} {'':>4} {built * 1e3:>7.1f}ms {theirs * 1e3:>7.1f}ms "
                    f"{built / theirs:>8.3f}  ours + building all λ genomes on this core"
                )
        if n == HUMANOID_N:
            verdict = "meets" if ours <= TARGET_S else "MISSES"
            print(f"  {'':<10} target ≤ {TARGET_S * 1e3:.0f} ms: {verdict}")


def sphere(genomes: np.ndarray) -> np.ndarray:
    return -np.sum((genomes - OPTIMUM) ** 2, axis=1)


def bench_convergence(evotorch) -> None:
    """Distance to the optimum of a shifted sphere after the same number of evaluations."""
    torch, problem_class, _algorithms = evotorch
    optimum = torch.as_tensor(OPTIMUM, dtype=torch.float32)
    print(
        f"\nconvergence: shifted sphere, n = {SPHERE_N}, {SPHERE_EVALUATIONS:,} evaluations, "
        f"start 0 (‖x*‖ = {np.linalg.norm(OPTIMUM):.2f}), σ0 ≤ {SPHERE_SIGMA}; "
        "‖centre − x*‖ at the end"
    )
    print(f"  {'algorithm':<10} {'λ':>4} {'σ0':>5} {'ours':>10} {'EvoTorch':>10}  peer")
    for name, peer in (("openai_es", "PGPE"), ("snes", "SNES"), ("cma_es", "CMAES"),
                       ("xnes", "XNES")):
        options = {"weight_decay": 0.0} if name == "openai_es" else {}  # decay moves x*
        if name in ("openai_es", "snes"):
            options["noise_table_size"] = 1 << 20
        sigma = min(make(name, SPHERE_N).options["sigma"], SPHERE_SIGMA)
        algo = make(name, SPHERE_N, seed=7, sigma=sigma, **options)
        generations = SPHERE_EVALUATIONS // algo.popsize
        for _ in range(generations):
            batch = algo.ask()
            algo.tell(sphere(build_candidates(batch).astype(np.float64)))
        ours = np.linalg.norm(algo.centre - OPTIMUM)
        torch.manual_seed(7)
        problem = problem_class(
            "max", lambda x: -((x - optimum) ** 2).sum(dim=-1), solution_length=SPHERE_N,
            initial_bounds=(-1.0, 1.0), vectorized=True, dtype=torch.float32, device="cpu",
        )
        searcher = evotorch_peer(evotorch, name, problem, algo.popsize, sigma)
        for _ in range(generations):
            searcher.step()
        theirs = np.linalg.norm(searcher.status["center"].numpy() - OPTIMUM)
        print(f"  {name:<10} {algo.popsize:>4} {sigma:>5.2f} {ours:>10.2e} {theirs:>10.2e}  {peer}")


def bench_noise(pairs: int = 250) -> None:
    print(f"\nnoise: table vs counter-based generator, {pairs} × {HUMANOID_N:,} normals")
    start = time.perf_counter()
    table = get_table(123, DEFAULT_SIZE)
    build = time.perf_counter() - start
    print(
        f"  table build, {DEFAULT_SIZE:,} float32 ({table.data.nbytes / 1e6:.0f} MB), once per "
        f"process: {build:.3f} s"
    )
    rng = np.random.default_rng(0)
    indices = table.sample_indices(rng, pairs, HUMANOID_N)
    weights = rng.standard_normal(pairs)
    start = time.perf_counter()
    table.weighted_sums(indices, weights, HUMANOID_N)
    print(
        f"  table: Σ w_i ε_i over {pairs} slices, per generation: "
        f"{time.perf_counter() - start:.3f} s"
    )
    start = time.perf_counter()
    total = np.zeros(HUMANOID_N)
    for pair in range(pairs):
        key = np.array([7, (3 << 32) | pair], dtype=np.uint64)  # (seed, generation << 32 | pair)
        eps = np.random.Generator(np.random.Philox(key=key)).standard_normal(
            HUMANOID_N, dtype=np.float32
        )
        total += weights[pair] * eps
    print(
        f"  Philox: draw + sum {pairs} fresh perturbations, per generation: "
        f"{time.perf_counter() - start:.3f} s"
    )
    batch = CandidateBatch(
        generation=3,
        num_candidates=2 * pairs,
        num_params=HUMANOID_N,
        centre=np.zeros(HUMANOID_N),
        sigma=np.array([0.02]),
        mirrored=True,
        noise_seed=123,
        noise_table_size=DEFAULT_SIZE,
        noise_indices=indices,
    )
    start = time.perf_counter()
    build_candidates(batch, [7])
    print(
        f"  evaluator: build_candidates of one genome (table built): "
        f"{(time.perf_counter() - start) * 1e3:.2f} ms"
    )


def bench_bytes() -> None:
    print(f"\nbytes per generation an evaluator receives (n = {HUMANOID_N:,}, λ = {HUMANOID_POP})")
    explicit = FIXED_BYTES + HUMANOID_N * 8 + HUMANOID_POP * HUMANOID_N * 4  # centre + genomes
    print(f"  explicit genomes (float32 [λ, n] + centre): {explicit / 1e6:10.2f} MB")
    for name in ("openai_es", "snes"):
        algo = make(name, HUMANOID_N, popsize=HUMANOID_POP, seed=1)
        seeded = wire_bytes(algo.ask())
        print(
            f"  {name:<9} seeds (centre, sigma, indices):     {seeded / 1e6:10.2f} MB = "
            f"{100 * seeded / explicit:.2f} % of explicit (target ≤ 1 %)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=10)
    parser.add_argument(
        "--no-convergence", action="store_true", help="skip the sphere check against EvoTorch"
    )
    args = parser.parse_args()
    evotorch = load_evotorch()
    bench_ask_tell(args.generations, evotorch)
    if evotorch is not None and not args.no_convergence:
        bench_convergence(evotorch)
    bench_noise()
    bench_bytes()


if __name__ == "__main__":
    main()
