"""The interface of a batch of policies: k genomes of one spec, evaluated together."""

from __future__ import annotations

import abc

import numpy as np


class BatchPolicy(abc.ABC):
    """k policies of one architecture, one per genome, stepped together.

    ``act(obs)`` takes observations shaped ``[k, *batch_shape, obs_dim]`` (candidate first; the
    batch dims are e.g. episodes, or episodes × robots) and returns float64 actions shaped
    ``[k, *batch_shape, act_dim]``. Every row is computed independently with a fixed order of
    floating-point operations, so a candidate's actions do not depend on what else is in the
    batch: a single genome (k = 1) gives bit-identical results.
    """

    k: int
    obs_dim: int
    act_dim: int

    @abc.abstractmethod
    def reset(self, batch_shape: tuple[int, ...] = ()) -> None:
        """Start new episodes: recurrent state becomes zeros shaped ``(k, *batch_shape, ...)``."""

    @abc.abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for observations ``obs`` [k, *batch_shape, obs_dim]."""

    def _rows(self, obs: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        """``obs`` as a contiguous float64 [k, B, obs_dim] array plus its batch shape."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim < 2 or obs.shape[0] != self.k or obs.shape[-1] != self.obs_dim:
            raise ValueError(
                f"observations must be shaped [k={self.k}, ..., obs_dim={self.obs_dim}], "
                f"got {obs.shape}"
            )
        batch_shape = obs.shape[1:-1]
        return np.ascontiguousarray(obs.reshape(self.k, -1, self.obs_dim)), batch_shape
