"""The base of the strategies whose candidates are offsets into the shared noise table.

OpenAI-ES and sNES describe a candidate as the centre, σ and one noise-table offset, so a
generation travels as a few numbers per candidate instead of a genome each, and every
evaluator rebuilds it from the same table (:mod:`es_optimizer.algorithms.noise`). What that
needs is the same for both: the table's options, its size check, its seed, and the batch that
names the offsets; the subclasses keep only their distribution and their update.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.noise import DEFAULT_SIZE, NoiseTable, get_table
from es_optimizer.algorithms.options import Option, integer
from es_optimizer.algorithms.strategy import EvolutionStrategy

NOISE_OPTIONS: dict[str, Option] = {
    "noise_table_size": Option(DEFAULT_SIZE, integer(1, 2**34), "float32 noise entries"),
    "noise_seed": Option(None, integer(0, 2**63 - 1), "noise table seed (default: seed)"),
}


class SeededStrategy(EvolutionStrategy):
    """An evolution strategy that samples its candidates from the shared noise table."""

    def _setup_noise(self) -> None:
        """Check the table can hold a genome and fix its seed (call first in ``_setup``)."""
        opts = self.options
        if opts["noise_table_size"] < self.num_params:
            raise ValueError(
                f"{self.name}: option 'noise_table_size' must be >= num_params "
                f"({self.num_params}), got {opts['noise_table_size']}"
            )
        self.noise_seed = opts["seed"] if opts["noise_seed"] is None else opts["noise_seed"]

    @property
    def table(self) -> NoiseTable:
        """The shared noise table (built on first use, cached per process)."""
        return get_table(self.noise_seed, self.options["noise_table_size"])

    def _seeded_batch(self, offsets: int, centre: np.ndarray, sigma: np.ndarray,
                      *, mirrored: bool) -> tuple[CandidateBatch, dict[str, Any]]:
        """This generation's batch: ``offsets`` noise offsets drawn from the strategy's stream,
        the candidates ``centre + sigma ⊙ ε`` (and ``− sigma ⊙ ε`` where ``mirrored``)."""
        indices = self.table.sample_indices(self.rng, offsets, self.num_params)
        batch = CandidateBatch(
            generation=self.generation,
            num_candidates=self.popsize,
            num_params=self.num_params,
            centre=centre.copy(),
            sigma=sigma,
            mirrored=mirrored,
            noise_seed=self.noise_seed,
            noise_table_size=self.options["noise_table_size"],
            noise_indices=indices,
        )
        return batch, {}
