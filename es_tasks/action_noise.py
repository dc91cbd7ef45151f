"""Action noise from the private (candidate, episode) streams, drawn in chunks as needed.

Step t of an episode gets ``std`` × the t-th block of ``act_dim`` standard normals its stream
yields after the statistics-sampling draw (``es_tasks.normaliser.stats_episodes``), whatever
the batch it runs in. Drawing ``CHUNK`` steps at a time gives the same numbers as drawing all
steps at once, without paying 1000 steps of draws for an episode that falls after 20.
Shared by the MuJoCo and PyBullet locomotion tasks.
"""

from __future__ import annotations

import numpy as np

from es_tasks.normaliser import stats_episodes

CHUNK = 64


class ActionNoise:
    """Noise for ``len(streams)`` episodes (flat, row b = candidate · episodes + episode)."""

    def __init__(self, streams: list[np.random.Generator] | None, act_dim: int, std: float) -> None:
        self.std = float(std)
        self.act_dim = act_dim
        if self.std > 0.0 and streams is None:
            raise ValueError("action noise needs the episode streams")
        self._streams = streams or []
        self._draws = np.zeros((len(self._streams), CHUNK, act_dim))

    def __call__(self, rows: np.ndarray, step: int) -> np.ndarray:
        """Noise [len(rows), act_dim] for step ``step`` of the episodes in ``rows``."""
        if self.std == 0.0:
            return np.zeros((len(rows), self.act_dim))
        offset = step % CHUNK
        if offset == 0:
            for row in np.asarray(rows).tolist():
                self._draws[row] = self._streams[row].standard_normal((CHUNK, self.act_dim))
        return self.std * self._draws[rows, offset]

    def row(self, row: int, step: int) -> np.ndarray:
        """``self(np.array([row]), step)[0]``: the noise [act_dim] of one episode (row
        ``row``), without the fancy indexing, for loops that step one episode at a time."""
        if self.std == 0.0:
            return np.zeros(self.act_dim)
        offset = step % CHUNK
        if offset == 0:
            self._draws[row] = self._streams[row].standard_normal((CHUNK, self.act_dim))
        return self.std * self._draws[row, offset]


def batch_streams(
    noise_keys: np.ndarray,
    episode_seeds: np.ndarray,
    obs_sample_probability: float,
    action_noise: float,
    act_dim: int,
) -> tuple[np.ndarray, ActionNoise]:
    """(sampled [k, e], noise) for a batch: which episodes feed the statistics, and the noise.

    Streams are only created when something is drawn from them (see ``stats_episodes``).
    """
    sampled, streams = stats_episodes(
        noise_keys, episode_seeds, obs_sample_probability, keep_streams=action_noise > 0.0
    )
    flat = [rng for row in streams for rng in row] if streams else None
    return sampled, ActionNoise(flat, act_dim, action_noise)
