"""Exponential NES (Wierstra et al. 2014) in the authors' form (EME ``xnes.py``).

The search distribution is N(μ, A Aᵀ) with A = expm(M), M symmetric; M starts at ln(σ0)·I
(the authors: M = 0, i.e. initial std 1 = our default σ0). Per generation, s_k ~ N(0, I) and
x_k = μ + A s_k (explicit float32 candidates). With log-rank utilities u on the μ = ⌊λ/2⌋
best (u_k ∝ ln(μ+1) − ln k, summing to 1, no −1/λ baseline, the rest 0):

    μ ← μ + η_μ A Σ u_k s_k
    M ← M + η_A G,   G = Σ u_k s_k s_kᵀ − (Σ u_k) I

η_μ = 1 and η_A = 0.5 · min(1/n, 0.25) (the authors' value, from Wierstra's MATLAB code; it
differs from the paper default η_σ = η_B = 3(3 + ln n) / (5 n √n) of Wierstra et al. 2014). The
authors add η_A G to the *logarithm* M (Wierstra: A ← A expm(η/2 G)); the two agree while M
and G commute (e.g. on isotropic problems). Like the authors, M is reset to its initial value
when Σ|M_ij| / n ≥ ``reset_threshold`` (100), a guard against a diverging covariance.

expm(M) is taken through ``eigh`` (M is symmetric): ≈ 0.3 s at n = 1,206 on one core, half of
scipy's ``expm`` and exact in symmetry.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.options import Option, real
from es_optimizer.algorithms.ranking import log_rank_weights, utilities
from es_optimizer.algorithms.strategy import (
    EvolutionStrategy,
    check_full_covariance_size,
    common_options,
)


class XNES(EvolutionStrategy):
    """Full-covariance natural evolution strategy with explicit candidates."""

    name = "xnes"
    OPTIONS = {  # noqa: RUF012 - read-only class table
        **common_options(1.0, "initial standard deviation (A = σ0 I)"),
        "eta_mu": Option(1.0, real(0.0, low_open=True), "centre learning rate η_μ"),
        "eta_A": Option(None, real(0.0, low_open=True), "learning rate η_A of log A"),
        "reset_threshold": Option(100.0, real(0.0), "reset M when Σ|M|/n ≥ this (0: never)"),
    }

    def _setup(self) -> None:
        opts, n = self.options, self.num_params
        check_full_covariance_size(self.name, n)
        self.eta_mu = opts["eta_mu"]
        self.eta_A = 0.5 * min(1.0 / n, 0.25) if opts["eta_A"] is None else opts["eta_A"]
        self.rank_weights = log_rank_weights(self.popsize)
        self._mu = np.zeros(n) if opts["x0"] is None else opts["x0"].copy()
        self._M0 = np.eye(n) * np.log(opts["sigma"])
        self._M = self._M0.copy()
        self._A: np.ndarray | None = None  # expm(M), recomputed lazily after M changes
        self.resets = 0

    @property
    def sqrt_covariance(self) -> np.ndarray:
        """expm(M), the square root of the covariance (cached until M changes)."""
        if self._A is None:
            eigenvalues, vectors = np.linalg.eigh(self._M)
            self._A = (vectors * np.exp(eigenvalues)) @ vectors.T
        return self._A

    def _sample(self) -> tuple[CandidateBatch, dict[str, Any]]:
        s = self.rng.standard_normal((self.popsize, self.num_params))
        x = self._mu + s @ self.sqrt_covariance.T
        batch = CandidateBatch(
            generation=self.generation,
            num_candidates=self.popsize,
            num_params=self.num_params,
            centre=self._mu.copy(),
            explicit=x.astype(np.float32),
        )
        return batch, {"s": s}

    def _update(self, batch: CandidateBatch, extra: dict[str, Any], fitness: np.ndarray) -> None:
        s = extra["s"]
        u = utilities(fitness, self.rank_weights)
        self._mu = self._mu + self.eta_mu * (self.sqrt_covariance @ (u @ s))
        G = (s.T * u) @ s - u.sum() * np.eye(self.num_params)
        self._M = self._M + self.eta_A * G
        threshold = self.options["reset_threshold"]
        if threshold > 0 and np.abs(self._M).sum() / self.num_params >= threshold:
            self._M = self._M0.copy()
            self.resets += 1
        self._A = None

    @property
    def centre(self) -> np.ndarray:
        return self._mu.copy()

    @property
    def sigma_mean(self) -> float:
        # Per-parameter std = sqrt(diag(A Aᵀ)) = row norms of A.
        return float(np.linalg.norm(self.sqrt_covariance, axis=1).mean())

    def _get_state(self) -> dict[str, Any]:
        return {"mu": self._mu.copy(), "M": self._M.copy(), "resets": self.resets}

    def _set_state(self, state: dict[str, Any]) -> None:
        self._mu = np.array(state["mu"], dtype=np.float64)
        self._M = np.array(state["M"], dtype=np.float64)
        self.resets = int(state["resets"])
        self._A = None
