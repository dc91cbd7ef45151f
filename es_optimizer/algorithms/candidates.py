"""Rebuild candidate genomes from a :class:`CandidateBatch`: the one function everyone uses.

The algorithm (for its best-so-far genome) and every evaluator call :func:`build_candidates`,
so the genome an evaluator scores is, bit for bit, the genome the algorithm accounts for.
Seeded candidates are computed in float64 as ``centre ± sigma * eps`` (eps a float32 noise-table
slice) and only then rounded to float32, the genome type; float64 elementwise ``+`` and ``*``
are exactly rounded IEEE operations, so the result does not depend on the machine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from es_optimizer.algorithms.base import CandidateBatch
from es_optimizer.algorithms.noise import get_table


def perturbation(batch: CandidateBatch, candidate_id: int) -> np.ndarray:
    """The float64 offset ``candidate − centre`` of a seeded candidate, before rounding.

    Mirrored: candidate 2i uses +sigma*eps_i and 2i+1 uses −sigma*eps_i (an exact negation).
    """
    if not batch.seeded:
        raise ValueError("perturbation() needs a seeded batch; explicit batches carry genomes")
    if not 0 <= candidate_id < batch.num_candidates:
        raise ValueError(f"candidate id {candidate_id} out of range [0, {batch.num_candidates})")
    if batch.sigma is None or batch.noise_indices is None:
        raise ValueError("seeded batch lacks sigma or noise_indices")
    pair, odd = divmod(candidate_id, 2) if batch.mirrored else (candidate_id, 0)
    table = get_table(batch.noise_seed, batch.noise_table_size)
    eps = table.slice(int(batch.noise_indices[pair]), batch.num_params)
    offset = np.multiply(batch.sigma, eps, dtype=np.float64)
    return -offset if odd else offset


def build_candidates(batch: CandidateBatch, ids: Sequence[int] | None = None) -> np.ndarray:
    """Genomes of candidates ``ids`` (default: all) as float32 [len(ids), n].

    Id ``batch.num_candidates`` denotes the centre itself (the node's post-evaluation).
    """
    if ids is None:
        ids = range(batch.num_candidates)
    ids = [int(i) for i in ids]
    out = np.empty((len(ids), batch.num_params), dtype=np.float32)
    for row, candidate_id in enumerate(ids):
        if candidate_id == batch.num_candidates:
            out[row] = batch.centre
        elif not 0 <= candidate_id < batch.num_candidates:
            raise ValueError(
                f"candidate id {candidate_id} out of range [0, {batch.num_candidates}] "
                f"({batch.num_candidates} is the centre)"
            )
        elif batch.seeded:
            out[row] = batch.centre + perturbation(batch, candidate_id)
        else:
            assert batch.explicit is not None
            out[row] = batch.explicit[candidate_id]
    return out
