"""OpenAI-ES (Salimans et al. 2017) as in the authors' code (EME ``salimans.py``).

Per generation: B = λ/2 noise-table offsets; candidates 2i, 2i+1 = θ ± σ ε_i. Fitness is
shaped by centred ranks over all 2B values, u = rank / (2B − 1) − 0.5; the gradient estimate
g = Σ_i (u⁺_i − u⁻_i) ε_i / (2B), with no division by σ (as the authors). Adam (β1 0.9,
β2 0.999, ε 1e-8, stepsize α 0.01, bias-corrected step α √(1 − β2ᵗ) / (1 − β1ᵗ), ε added to
the uncorrected √v) minimises along −g + weight_decay · θ (0.005; 0 for the ablation).

Ties: by default the authors' ordinal ranks (stable: among equal fitness the lower index
ranks lower). On plateaus, where many candidates share a fitness (long double pole), this
turns a tied mirrored pair into a weight −1/(2B − 1) on ε_i: a random-walk step that averaged
ranks (``ties="average"``) would not take; we keep the authors' choice as default.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.options import Option, choice, integer, real
from es_optimizer.algorithms.ranking import centred_ranks
from es_optimizer.algorithms.seeded import NOISE_OPTIONS, SeededStrategy
from es_optimizer.algorithms.strategy import common_options


class OpenAIES(SeededStrategy):
    """Mirrored-sampling natural-gradient ES with Adam and weight decay."""

    name = "openai_es"
    OPTIONS = {  # noqa: RUF012 - read-only class table
        **common_options(0.02, "perturbation standard deviation σ (fixed)"),
        "popsize": Option(None, integer(2, even=True), "2B candidates (B pairs; default 40)"),
        "stepsize": Option(0.01, real(0.0, low_open=True), "Adam stepsize α"),
        "beta1": Option(0.9, real(0.0, 1.0), "Adam β1 (must be < 1)"),
        "beta2": Option(0.999, real(0.0, 1.0), "Adam β2 (must be < 1)"),
        "epsilon": Option(1e-8, real(0.0, low_open=True), "Adam ε"),
        "weight_decay": Option(0.005, real(0.0), "coefficient of θ added to the Adam input"),
        "ties": Option("ordinal", choice("ordinal", "average"), "rank ties (see module doc)"),
        **NOISE_OPTIONS,
    }

    def default_popsize(self) -> int:
        """40: the authors' batchSize of 20 mirrored pairs (the paper's λ outside Humanoid)."""
        return 40

    def _setup(self) -> None:
        opts = self.options
        for beta in ("beta1", "beta2"):
            if opts[beta] >= 1.0:
                raise ValueError(f"{self.name}: option {beta!r} must be in [0, 1), got 1.0")
        self._setup_noise()
        self.pairs = self.popsize // 2
        x0 = opts["x0"]
        self._theta = np.zeros(self.num_params) if x0 is None else x0.copy()
        self._m = np.zeros(self.num_params)
        self._v = np.zeros(self.num_params)
        self._t = 0
        self.gradient: np.ndarray | None = None  # g of the last update (diagnostics, tests)
        self.adam_input: np.ndarray | None = None  # −g + weight_decay·θ of the last update

    def _sample(self) -> tuple[CandidateBatch, dict[str, Any]]:
        return self._seeded_batch(self.pairs, self._theta, np.array([self.options["sigma"]]),
                                  mirrored=True)

    def _update(self, batch: CandidateBatch, extra: dict[str, Any], fitness: np.ndarray) -> None:
        opts = self.options
        u = centred_ranks(fitness, opts["ties"])
        pair_weights = u[0::2] - u[1::2]  # u⁺_i − u⁻_i
        assert batch.noise_indices is not None
        total, _ = self.table.weighted_sums(batch.noise_indices, pair_weights, self.num_params)
        g = total / self.popsize
        step_input = -g + opts["weight_decay"] * self._theta
        self._t += 1
        beta1, beta2 = opts["beta1"], opts["beta2"]
        self._m = beta1 * self._m + (1.0 - beta1) * step_input
        self._v = beta2 * self._v + (1.0 - beta2) * (step_input * step_input)
        alpha = opts["stepsize"] * np.sqrt(1.0 - beta2**self._t) / (1.0 - beta1**self._t)
        self._theta = self._theta - alpha * self._m / (np.sqrt(self._v) + opts["epsilon"])
        self.gradient, self.adam_input = g, step_input

    @property
    def centre(self) -> np.ndarray:
        return self._theta.copy()

    @property
    def sigma_mean(self) -> float:
        return float(self.options["sigma"])

    def _get_state(self) -> dict[str, Any]:
        return {"theta": self._theta.copy(), "m": self._m.copy(), "v": self._v.copy(), "t": self._t}

    def _set_state(self, state: dict[str, Any]) -> None:
        self._theta = np.array(state["theta"], dtype=np.float64)
        self._m = np.array(state["m"], dtype=np.float64)
        self._v = np.array(state["v"], dtype=np.float64)
        self._t = int(state["t"])
