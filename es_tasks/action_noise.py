"""Action noise from the private (candidate, episode) streams, drawn in chunks as needed.

Step t of an episode gets ``std`` × the t-th block of ``act_dim`` standard normals its stream
yields after the statistics-sampling draw (``es_tasks.normaliser.stats_episodes``), whatever
the batch it runs in. Drawing ``CHUNK`` steps at a time gives the same numbers as drawing all
steps at once, without paying 1000 steps of draws for an episode that falls after 20.
Shared by the MuJoCo and PyBullet locomotion tasks.

The streams are ``es_tasks.base.episode_stream``'s, without building one numpy Generator per
episode (~10 µs each, as much as a short episode's own overhead; docs/speed.md):
:func:`_first_draws_and_states` computes, compiled, each stream's first draw (the sampling
decision) and its PCG64 state after it, and one shared Generator draws every chunk from the
row's state set into its bit generator (numpy's ``PCG64.state``), saving the state back for
the row's next chunk. A Generator keeps nothing between ``standard_normal`` calls but its bit
generator's state, so the numbers are the ones the row's own Generator would give
(tests/unit/tasks/test_action_noise_chunks.py compares with ``episode_stream``).
"""

from __future__ import annotations

import threading

import numpy as np

from es_tasks import streams as st
from es_tasks._jit import jit
from es_tasks.normaliser import stats_episodes

CHUNK = 64


@jit(cache=True)
def _first_draws_and_states(keys, seeds, firsts, states):
    """For every row b = i · e + j: ``firsts[b]`` = ``default_rng([keys[i], seeds[i, j]])
    .random()`` and ``states[b]`` = its PCG64 (state high, state low, increment high,
    increment low) after that draw (``seeds`` [k, e], or [1, e] shared by every key).
    False, with nothing computed, if a key or seed is negative (numpy refuses them).

    The seeding and the draw are :mod:`es_tasks.streams`' (numpy's SeedSequence of two words,
    ``pcg_setseq_128_srandom_r``, PCG64's XSL-RR output)."""
    e = seeds.shape[1]
    for i in range(keys.shape[0]):
        if keys[i] < 0:
            return False
    for i in range(seeds.shape[0]):
        for j in range(e):
            if seeds[i, j] < 0:
                return False
    shared = seeds.shape[0] == 1  # one row of seeds for every key
    for i in range(keys.shape[0]):
        for j in range(e):
            s_hi, s_lo, inc_hi, inc_lo = st._seeded_state(keys[i], seeds[0 if shared else i, j],
                                                          True)
            b = i * e + j
            firsts[b], s_hi, s_lo = st._next_double(s_hi, s_lo, inc_hi, inc_lo)
            states[b, 0], states[b, 1], states[b, 2], states[b, 3] = s_hi, s_lo, inc_hi, inc_lo
    return True


_SHARED = threading.local()  # one bit generator per thread: its state is set before each draw


class _SharedStreams:
    """Row b's stream as a PCG64 state, drawn through one shared Generator (see the module
    doc): a list-like of what :class:`ActionNoise` draws from."""

    def __init__(self, states: np.ndarray) -> None:
        self._words = states.tolist()  # Python ints: the state dicts are built per row
        self._states: list[dict | None] = [None] * len(states)

    def __len__(self) -> int:
        return len(self._states)

    def standard_normal(self, row: int, shape: tuple[int, int]) -> np.ndarray:
        """Row ``row``'s next ``standard_normal(shape)``."""
        state = self._states[row]
        if state is None:
            s_hi, s_lo, inc_hi, inc_lo = self._words[row]
            state = {"bit_generator": "PCG64",
                     "state": {"state": s_hi << 64 | s_lo, "inc": inc_hi << 64 | inc_lo},
                     "has_uint32": 0, "uinteger": 0}  # fmt: skip
        shared = _SHARED.__dict__
        if not shared:  # seeding a PCG64 costs as much as the draws: once per thread
            shared["bits"] = np.random.PCG64(0)
            shared["generator"] = np.random.Generator(shared["bits"])
        bits = shared["bits"]
        bits.state = state
        draws = shared["generator"].standard_normal(shape)
        self._states[row] = bits.state
        return draws


class ActionNoise:
    """Noise for ``len(streams)`` episodes (flat, row b = candidate · episodes + episode)."""

    def __init__(
        self, streams: list[np.random.Generator] | _SharedStreams | None, act_dim: int,
        std: float,
    ) -> None:  # fmt: skip
        self.std = float(std)
        self.act_dim = act_dim
        if self.std > 0.0 and streams is None:
            raise ValueError("action noise needs the episode streams")
        self._streams = streams if streams is not None else []
        self._draws = np.zeros((len(self._streams), CHUNK, act_dim))

    def _draw(self, row: int) -> None:
        """Row ``row``'s next ``CHUNK`` steps of standard normals into ``_draws[row]``."""
        shape = (CHUNK, self.act_dim)
        if isinstance(self._streams, _SharedStreams):
            self._draws[row] = self._streams.standard_normal(row, shape)
        else:
            self._draws[row] = self._streams[row].standard_normal(shape)

    def __call__(self, rows: np.ndarray, step: int) -> np.ndarray:
        """Noise [len(rows), act_dim] for step ``step`` of the episodes in ``rows``."""
        if self.std == 0.0:
            return np.zeros((len(rows), self.act_dim))
        offset = step % CHUNK
        if offset == 0:
            for row in np.asarray(rows).tolist():
                self._draw(row)
        return self.std * self._draws[rows, offset]

    def row(self, row: int, step: int) -> np.ndarray:
        """``self(np.array([row]), step)[0]``: the noise [act_dim] of one episode (row
        ``row``), without the fancy indexing, for loops that step one episode at a time."""
        if self.std == 0.0:
            return np.zeros(self.act_dim)
        offset = step % CHUNK
        if offset == 0:
            self._draw(row)
        return self.std * self._draws[row, offset]

    def chunk(self, row: int, step: int) -> np.ndarray:
        """The noise [CHUNK, act_dim] of steps ``step`` … ``step + CHUNK − 1`` of episode
        ``row`` (``step`` a multiple of ``CHUNK``): row ``t % CHUNK`` is ``self.row(row, t)``,
        the same numbers, for compiled loops that fetch noise once per chunk, not per step."""
        if step % CHUNK:
            raise ValueError(f"noise chunks start at multiples of {CHUNK}, got step {step}")
        if self.std == 0.0:
            return np.zeros((CHUNK, self.act_dim))
        self._draw(row)
        return self.std * self._draws[row]


def batch_streams(
    noise_keys: np.ndarray,
    episode_seeds: np.ndarray,
    obs_sample_probability: float,
    action_noise: float,
    act_dim: int,
) -> tuple[np.ndarray, ActionNoise]:
    """(sampled [k, e], noise) for a batch: which episodes feed the statistics, and the noise.

    The same decisions and numbers as ``stats_episodes(..., keep_streams=True)``'s Generators
    (``episode_stream``), which are only built where the keys and seeds are not int64 arrays
    of non-negative values (what :func:`_first_draws_and_states` takes, and what
    ``es_tasks.inputs.batch_inputs`` hands every task); nothing is drawn without noise (see
    ``stats_episodes``).
    """
    if action_noise <= 0.0:
        sampled, _ = stats_episodes(noise_keys, episode_seeds, obs_sample_probability)
        return sampled, ActionNoise(None, act_dim, action_noise)
    keys, seeds = np.asarray(noise_keys), np.asarray(episode_seeds)
    if keys.dtype == np.int64 and seeds.dtype == np.int64 and seeds.ndim in (1, 2):
        k, e = keys.size, seeds.shape[-1]
        firsts, states = np.empty(k * e), np.empty((k * e, 4), dtype=np.uint64)
        rows = seeds.reshape(-1, e)
        if (len(rows) in (1, k) and _first_draws_and_states(keys.reshape(-1), rows, firsts,
                                                            states)):  # fmt: skip
            sampled = (firsts < obs_sample_probability).reshape(k, e)
            return sampled, ActionNoise(_SharedStreams(states), act_dim, action_noise)
    sampled, streams = stats_episodes(
        noise_keys, episode_seeds, obs_sample_probability, keep_streams=True
    )
    flat = [rng for row in streams for rng in row] if streams else None
    return sampled, ActionNoise(flat, act_dim, action_noise)
