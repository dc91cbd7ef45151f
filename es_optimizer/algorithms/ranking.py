"""Fitness shaping: every algorithm here uses ranks, never raw fitness values.

Ties follow the authors' code (EfficacyModernES ``utils.py``): their selection sorts take the
first of equal values, which makes them *stable* sorts. Which candidate of a tie wins then
depends on the direction: ``ascendent_sort`` (OpenAI-ES, sNES) puts the lower index lower, so
the *higher* index ranks better; ``descendent_sort`` (xNES, CMA-ES) puts the lower index first,
so the *lower* index ranks better. OpenAI-ES may instead average tied ranks
(``ties="average"``).
"""

from __future__ import annotations

import numpy as np


def ranks(fitness: np.ndarray, ties: str = "ordinal") -> np.ndarray:
    """0-based ascending ranks (0 = worst) as float64.

    ``ordinal``: stable order, equal values ranked by index (the authors' behaviour).
    ``average``: equal values share the mean of the ranks they span.
    """
    fitness = np.asarray(fitness, dtype=np.float64)
    order = np.argsort(fitness, kind="stable")
    result = np.empty(len(fitness))
    result[order] = np.arange(len(fitness), dtype=np.float64)
    if ties == "ordinal":
        return result
    if ties != "average":
        raise ValueError(f"ties must be 'ordinal' or 'average', got {ties!r}")
    sorted_values = fitness[order]
    # Start of each run of equal values in sorted order; each run shares its mean position.
    starts = np.flatnonzero(np.r_[True, sorted_values[1:] != sorted_values[:-1]])
    ends = np.r_[starts[1:], len(fitness)]
    for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
        if end - start > 1:
            result[order[start:end]] = (start + end - 1) / 2.0
    return result


def centred_ranks(fitness: np.ndarray, ties: str = "ordinal") -> np.ndarray:
    """u = rank / (λ − 1) − 0.5 ∈ [−0.5, 0.5], best = +0.5 (Salimans et al.; the authors)."""
    count = len(fitness)
    return ranks(fitness, ties) / (count - 1) - 0.5


def best_first(fitness: np.ndarray, *, higher_index_first: bool = False) -> np.ndarray:
    """Candidate indices from best to worst; ties: lower index first (a stable descending
    sort, the authors' ``descendent_sort``), or with ``higher_index_first`` the reverse of a
    stable ascending sort (their ``ascendent_sort`` read from the top, as their sNES does)."""
    fitness = np.asarray(fitness, dtype=np.float64)
    if higher_index_first:
        return np.argsort(fitness, kind="stable")[::-1]
    return np.argsort(-fitness, kind="stable")


def log_rank_weights(popsize: int) -> np.ndarray:
    """xNES/CMA weights of the μ = ⌊λ/2⌋ best: ln(μ+1) − ln(k), k = 1..μ, summing to 1.

    As the authors' xnes.py: no −1/λ baseline, the other λ − μ candidates weigh 0.
    """
    mu = popsize // 2
    weights = np.log(mu + 1) - np.log(np.arange(1, mu + 1))
    return weights / weights.sum()


def linear_rank_weights(popsize: int) -> np.ndarray:
    """sNES weights of the μ = ⌊λ/2⌋ best: μ, μ−1, …, 1 (best first), summing to 1.

    As the authors' snes.py (steps of 1/μ, normalised); the other candidates weigh 0.
    """
    mu = popsize // 2
    weights = np.arange(mu, 0, -1, dtype=np.float64)
    return weights / weights.sum()


def utilities(fitness: np.ndarray, rank_weights: np.ndarray) -> np.ndarray:
    """Per-candidate utility: the k-th best candidate gets ``rank_weights[k]``, the rest 0."""
    result = np.zeros(len(fitness))
    top = best_first(fitness)[: len(rank_weights)]
    result[top] = rank_weights
    return result
