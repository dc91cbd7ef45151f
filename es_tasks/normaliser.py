"""Observation normalisation from partial sums (Salimans et al.'s RunningStat; docs/reference.md
§3).

Evaluators never update statistics themselves. Each evaluation returns, per candidate, the sum,
squared sum and count of the *raw* observations of the episodes it sampled for the statistics
(:class:`ObsSums`); one place (the optimizer) merges them into :class:`RunningStats` in
candidate order and ships the frozen :class:`~es_tasks.base.Normaliser` with the next
generation. Every addition happens in a fixed order, so the statistics are bit-identical
whichever evaluators produced the sums. Normalisation is switched off by passing no normaliser
(``None``) to a task, the ablation of Table 3.

Which episodes feed the statistics: the *first* draw of every episode stream
(``es_tasks.base.episode_stream``) is a uniform u, and the episode is sampled when
u < ``obs_sample_probability`` (0.01 in the authors' code). Tasks draw anything else (action
noise) after it, so the rest of the stream does not depend on the probability.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_tasks._jit import jit
from es_tasks.base import Normaliser, episode_stream
from es_tasks.streams import first_uniforms

INITIAL_SUM = 0.0
INITIAL_SUMSQ = 0.01
INITIAL_COUNT = 0.01
MIN_VARIANCE = 0.01
CLIP = 5.0


class RunningStats:
    """Running sums of observations: sum 0, sumsq 0.01, count 0.01 at the start.

    mean = sum / count, std = sqrt(max(sumsq / count − mean², 0.01)).
    """

    def __init__(self, obs_dim: int, clip: float = CLIP) -> None:
        self.obs_dim = obs_dim
        self.clip = float(clip)
        self.sum = np.full(obs_dim, INITIAL_SUM)
        self.sumsq = np.full(obs_dim, INITIAL_SUMSQ)
        self.count = INITIAL_COUNT

    def merge(self, obs_sum: np.ndarray, obs_sumsq: np.ndarray, obs_count: np.ndarray) -> None:
        """Add partial sums of one candidate ([obs_dim], [obs_dim], scalar) or of k candidates
        ([k, obs_dim], [k, obs_dim], [k]), the latter strictly in row (candidate) order."""
        s = np.asarray(obs_sum, dtype=np.float64).reshape(-1, self.obs_dim)
        sq = np.asarray(obs_sumsq, dtype=np.float64).reshape(-1, self.obs_dim)
        c = np.asarray(obs_count, dtype=np.float64).reshape(-1)
        if not (len(s) == len(sq) == len(c)):
            raise ValueError(f"partial sums disagree in length: {len(s)}, {len(sq)}, {len(c)}")
        for row in range(len(c)):
            self.sum += s[row]
            self.sumsq += sq[row]
            self.count += float(c[row])

    @property
    def mean(self) -> np.ndarray:
        return self.sum / self.count

    @property
    def std(self) -> np.ndarray:
        mean = self.mean
        return np.sqrt(np.maximum(self.sumsq / self.count - np.square(mean), MIN_VARIANCE))

    def normaliser(self) -> Normaliser:
        """The frozen normaliser of the current statistics."""
        return Normaliser(mean=self.mean, std=self.std, clip=self.clip)

    def state_dict(self) -> dict[str, Any]:
        return {
            "sum": self.sum.copy(),
            "sumsq": self.sumsq.copy(),
            "count": float(self.count),
            "clip": self.clip,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        s = np.asarray(state["sum"], dtype=np.float64)
        if s.shape != (self.obs_dim,):
            raise ValueError(f"state for obs_dim {s.shape}, expected ({self.obs_dim},)")
        self.sum = s.copy()
        self.sumsq = np.asarray(state["sumsq"], dtype=np.float64).copy()
        self.count = float(state["count"])
        self.clip = float(state.get("clip", self.clip))


def normalise(obs: np.ndarray, normaliser: Normaliser | None) -> np.ndarray:
    """clip((obs − mean) / std, ±clip), or ``obs`` unchanged when ``normaliser`` is None."""
    if normaliser is None:
        return obs
    # np.clip's numbers (NaN included) in four ufunc calls on one buffer: np.clip's Python
    # wrapper costs more than the arithmetic on one step's observations
    x = np.subtract(obs, normaliser.mean)
    np.divide(x, normaliser.std, out=x)
    np.maximum(x, -normaliser.clip, out=x)
    return np.minimum(x, normaliser.clip, out=x)


@jit(inline="always")
def normalise_into(
    obs: np.ndarray, mean: np.ndarray, std: np.ndarray, clip: float, out: np.ndarray
) -> None:
    """``normalise`` for one observation vector, for the fused numba simulators."""
    for c in range(obs.shape[0]):
        out[c] = min(max((obs[c] - mean[c]) / std[c], -clip), clip)


def normaliser_arrays(normaliser: Normaliser | None, obs_dim: int) -> tuple[bool, Any, Any, float]:
    """(enabled, mean, std, clip) to hand a numba simulator (placeholders when disabled)."""
    if normaliser is None:
        return False, np.zeros(obs_dim), np.ones(obs_dim), CLIP
    mean = np.ascontiguousarray(normaliser.mean, dtype=np.float64)
    std = np.ascontiguousarray(normaliser.std, dtype=np.float64)
    if mean.shape != (obs_dim,) or std.shape != (obs_dim,):
        raise ValueError(f"normaliser is for {mean.shape}, the task has obs_dim {obs_dim}")
    return True, mean, std, float(normaliser.clip)


def stats_episodes(
    noise_keys: np.ndarray,
    episode_seeds: np.ndarray,
    obs_sample_probability: float,
    *,
    keep_streams: bool = False,
) -> tuple[np.ndarray, list[list[np.random.Generator]] | None]:
    """Which episodes feed the statistics: bool [k, e], and the streams if ``keep_streams``.

    The returned streams are positioned after the sampling draw, ready for action noise.
    Without streams to keep and with probability 0 nothing is drawn (the answer is all False
    either way), which spares cheap tasks the cost of k × e generators.
    """
    k = len(noise_keys)
    rows = np.broadcast_to(np.asarray(episode_seeds), (k, np.shape(episode_seeds)[-1]))
    e = rows.shape[1]
    if obs_sample_probability <= 0.0 and not keep_streams:
        return np.zeros((k, e), dtype=bool), None
    if not keep_streams:  # the same first draws, without building k × e Generators
        return first_uniforms(noise_keys, rows) < obs_sample_probability, None
    streams = [[episode_stream(key, seed) for seed in row] for key, row in zip(noise_keys, rows,
                                                                               strict=True)]
    chosen = np.array(
        [[rng.random() < obs_sample_probability for rng in row] for row in streams], dtype=bool
    ).reshape(k, e)
    return chosen, (streams if keep_streams else None)


class ObsSums:
    """Per-candidate partial sums of the raw observations of the sampled episodes.

    Sums are kept per (candidate, episode) and reduced over episodes in episode order at the end,
    so that no result depends on how numpy happens to order a reduction.
    """

    def __init__(self, sampled: np.ndarray, obs_dim: int) -> None:
        self.sampled = np.asarray(sampled, dtype=bool)
        k, e = self.sampled.shape
        self.obs_dim = obs_dim
        self.sum = np.zeros((k, e, obs_dim))
        self.sumsq = np.zeros((k, e, obs_dim))
        self.count = np.zeros((k, e))

    def add(self, obs: np.ndarray, alive: np.ndarray | None = None) -> None:
        """Add one step's observations [k, e, obs_dim] of the episodes still running (``alive``
        [k, e], default all) that were sampled."""
        take = self.sampled if alive is None else (self.sampled & np.asarray(alive, dtype=bool))
        if not take.any():
            return
        o = np.where(take[..., None], obs, 0.0)
        self.sum += o
        self.sumsq += o * o
        self.count += take

    def add_episode_sums(self, obs_sum: np.ndarray, obs_sumsq: np.ndarray, count: np.ndarray):
        """Add whole-episode sums [k, e, obs_dim], [k, e, obs_dim], [k, e] computed elsewhere
        (a fused simulator); episodes not sampled are ignored."""
        take = self.sampled
        self.sum += np.where(take[..., None], obs_sum, 0.0)
        self.sumsq += np.where(take[..., None], obs_sumsq, 0.0)
        self.count += np.where(take, count, 0.0)

    def totals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(obs_sum [k, obs_dim], obs_sumsq [k, obs_dim], obs_count [k]) for ``BatchResult``."""
        return _sum_in_order(self.sum), _sum_in_order(self.sumsq), _sum_in_order(self.count)


def _sum_in_order(per_episode: np.ndarray) -> np.ndarray:
    """Sum over axis 1 (the episodes) one episode after another, from +0.0: the order every
    worker uses, so that totals do not depend on numpy's pairwise summation. ``add.accumulate``
    is that loop in C (a loop of e numpy additions cost ~1 ms for a 500-episode
    post-evaluation); the final ``+ 0.0`` is its +0.0 start (the loop's sum is never -0.0)."""
    if per_episode.shape[1] == 0:
        return np.zeros(per_episode.shape[:1] + per_episode.shape[2:])
    return np.add.accumulate(per_episode, axis=1)[:, -1] + 0.0
