"""Separable NES (Wierstra et al. 2014) with the authors' constants (EME ``snes.py``).

Candidates x_k = μ + σ ⊙ ε_k, ε_k a noise-table slice (seed-described like OpenAI-ES, not
mirrored; σ travels as a per-parameter vector). With linear-rank utilities w on the
μ = ⌊λ/2⌋ best (best μ, next μ − 1, …, normalised to 1; the rest 0, no baseline):

    μ ← μ + η_μ σ ⊙ Σ w_k ε_k
    σ ← σ ⊙ exp(η_σ / 2 · Σ w_k (ε_k² − 1))

η_μ = 1, η_σ = (3 + ln n) / (5 √n) (the authors' 0.6 (3 + ln n) / (3 √n)), σ starts at 1.

Deviation kept switchable: the authors' snes.py moves the centre by Σ w_k ε_k *without*
the factor σ, so its centre step never shrinks with σ (it cannot converge finer than the
unit-normal scale, and the weights it evolves grow, cf. the paper's Table 2). Wierstra's
update above is the default; ``authors_centre_step=True`` reproduces their code. Their code
also sorts the fitness ascending and weights the top of that order, so among equal fitness the
later candidate ranks higher (``authors_tie_order=True``); the default ranks the earlier one
higher, as xNES and CMA-ES do in their code and here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.options import Option, boolean, real
from es_optimizer.algorithms.ranking import best_first, linear_rank_weights
from es_optimizer.algorithms.seeded import NOISE_OPTIONS, SeededStrategy
from es_optimizer.algorithms.strategy import common_options


class SNES(SeededStrategy):
    """Diagonal-covariance natural evolution strategy on a shared noise table."""

    name = "snes"
    OPTIONS = {  # noqa: RUF012 - read-only class table
        **common_options(1.0, "initial standard deviation of every parameter"),
        "eta_mu": Option(1.0, real(0.0, low_open=True), "centre learning rate η_μ"),
        "eta_sigma": Option(None, real(0.0, low_open=True), "σ learning rate η_σ"),
        "authors_centre_step": Option(False, boolean(), "centre step without σ (authors' code)"),
        "authors_tie_order": Option(False, boolean(), "among equal fitness the later candidate "
                                    "ranks higher (the authors' ascending sort)"),
        **NOISE_OPTIONS,
    }

    def _setup(self) -> None:
        opts, n = self.options, self.num_params
        self._setup_noise()
        self.eta_mu = opts["eta_mu"]
        default_eta = (3.0 + np.log(n)) / (5.0 * np.sqrt(n))
        self.eta_sigma = default_eta if opts["eta_sigma"] is None else opts["eta_sigma"]
        self.rank_weights = linear_rank_weights(self.popsize)
        self._mu = np.zeros(n) if opts["x0"] is None else opts["x0"].copy()
        self._sigma = np.full(n, opts["sigma"])

    def _sample(self) -> tuple[CandidateBatch, dict[str, Any]]:
        return self._seeded_batch(self.popsize, self._mu, self._sigma.copy(), mirrored=False)

    def _update(self, batch: CandidateBatch, extra: dict[str, Any], fitness: np.ndarray) -> None:
        assert batch.noise_indices is not None
        order = best_first(fitness, higher_index_first=self.options["authors_tie_order"])
        top = order[: len(self.rank_weights)]
        step, second = self.table.weighted_sums(
            batch.noise_indices[top], self.rank_weights, self.num_params, squares=True
        )
        assert second is not None
        # Σ w (ε² − 1) = Σ w ε² − Σ w, with Σ w = 1.
        sigma_gradient = second - self.rank_weights.sum()
        scale = 1.0 if self.options["authors_centre_step"] else self._sigma
        self._mu = self._mu + self.eta_mu * scale * step
        self._sigma = self._sigma * np.exp(0.5 * self.eta_sigma * sigma_gradient)

    @property
    def centre(self) -> np.ndarray:
        return self._mu.copy()

    @property
    def sigma(self) -> np.ndarray:
        """Per-parameter standard deviations (copy)."""
        return self._sigma.copy()

    @property
    def sigma_mean(self) -> float:
        return float(self._sigma.mean())

    def _get_state(self) -> dict[str, Any]:
        return {"mu": self._mu.copy(), "sigma": self._sigma.copy()}

    def _set_state(self, state: dict[str, Any]) -> None:
        self._mu = np.array(state["mu"], dtype=np.float64)
        self._sigma = np.array(state["sigma"], dtype=np.float64)
