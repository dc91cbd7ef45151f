"""The ask/tell contract shared by every algorithm and by the evaluators.

``ask()`` returns a :class:`CandidateBatch`: a *description* of the generation's candidates.
Seeded algorithms (OpenAI-ES, sNES) describe them as centre + sigma * noise-table slices, so
a few integers per candidate cross the wire; CMA-ES and xNES give an explicit matrix. The
evaluators rebuild candidates from the description with the very function the algorithm uses
(:func:`es_optimizer.algorithms.candidates.build_candidates`), so both sides agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CandidateBatch:
    """One generation's candidates, as the Generation message carries them."""

    generation: int
    num_candidates: int
    num_params: int
    centre: np.ndarray  # [n] float64, always present
    sigma: np.ndarray | None = None  # [1] or [n] float64 (seeded mode)
    mirrored: bool = False  # seeded: candidates 2i, 2i+1 = centre ± sigma * eps_i
    noise_seed: int = 0  # seeded: seed of the shared noise table
    noise_table_size: int = 0  # seeded: float32 entries of the table
    noise_indices: np.ndarray | None = None  # seeded: int64 table offsets ([λ/2] or [λ])
    explicit: np.ndarray | None = None  # explicit mode: [λ, n] float32

    @property
    def seeded(self) -> bool:
        return self.explicit is None
