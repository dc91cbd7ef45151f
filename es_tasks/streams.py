"""The first draws of ``numpy.random.default_rng(seed)`` streams, thousands at a time.

Every episode has its own random stream (``es_tasks.base.episode_stream``: ``default_rng(
[noise_key, episode_seed])``, and the double pole's initial state comes from
``default_rng(seed)``). Building one numpy ``Generator`` costs ~15 µs — a SeedSequence hash,
a PCG64 seeding, an errstate context — which is more than a whole short double-pole episode
takes in the fused simulator: at the start of a run, 2,000 of them per generation were half
of the in-process run's time (cProfile; docs/speed.md).

This module computes the same numbers without building the Generators: numpy's
``SeedSequence`` (pool of four 32-bit words, the hashmix/mix constants of
``numpy/random/bit_generator.pyx``) and ``PCG64`` (128-bit LCG, XSL-RR output, seeded by
``pcg64_set_seed`` from four 64-bit words of ``generate_state``) written out in numba, with
``random()`` = ``(next64 >> 11) · 2⁻⁵³`` and ``uniform(low, high)`` = ``low + (high − low) ·
random()``. Only what the tasks use is here: streams seeded by one or two non-negative ints
below 2⁶³, their first few doubles. ``tests/unit/tasks/test_streams.py`` checks bit equality against
numpy over many seeds, word-count boundaries (0, 2³²−1, 2³², 2⁶³−1) included — the contract is
numpy's algorithm, so a numpy release that changed it would fail there first.
"""

from __future__ import annotations

import numpy as np

from es_tasks._jit import jit

_MASK32 = np.uint64(0xFFFFFFFF)
# numpy/random/bit_generator.pyx
_INIT_A, _MULT_A = np.uint64(0x43B0D7E5), np.uint64(0x931E8875)
_INIT_B, _MULT_B = np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)
_MIX_MULT_L, _MIX_MULT_R = np.uint64(0xCA01F9DD), np.uint64(0x4973F715)
_XSHIFT = np.uint64(16)
# PCG_DEFAULT_MULTIPLIER_128 of numpy/random/src/pcg64/pcg64.h
_MULT_HIGH, _MULT_LOW = np.uint64(0x2360ED051FC65DA4), np.uint64(0x4385DF649FCCF645)
_TO_DOUBLE = 1.0 / 9007199254740992.0  # 2**-53


@jit(cache=True, inline="always")
def _hashmix(value, hash_const):
    """numpy's hashmix on 32-bit words (held in uint64, masked): (mixed value, next const)."""
    value = (value ^ hash_const) & _MASK32
    hash_const = (hash_const * _MULT_A) & _MASK32
    value = (value * hash_const) & _MASK32
    value ^= value >> _XSHIFT
    return value, hash_const


@jit(cache=True, inline="always")
def _mix(x, y):
    result = ((_MIX_MULT_L * x) - (_MIX_MULT_R * y)) & _MASK32
    return result ^ (result >> _XSHIFT)


@jit(cache=True, inline="always")
def _mulhi64(a, b):
    """High 64 bits of the 128-bit product of two uint64."""
    a_lo, a_hi = a & _MASK32, a >> np.uint64(32)
    b_lo, b_hi = b & _MASK32, b >> np.uint64(32)
    lo_lo = a_lo * b_lo
    hi_lo = a_hi * b_lo
    lo_hi = a_lo * b_hi
    cross = (lo_lo >> np.uint64(32)) + (hi_lo & _MASK32) + lo_hi
    return a_hi * b_hi + (hi_lo >> np.uint64(32)) + (cross >> np.uint64(32))


@jit(cache=True, inline="always")
def _step(s_hi, s_lo, inc_hi, inc_lo):
    """One PCG step: state · multiplier + increment (mod 2¹²⁸)."""
    hi = _mulhi64(s_lo, _MULT_LOW) + s_hi * _MULT_LOW + s_lo * _MULT_HIGH
    lo = s_lo * _MULT_LOW
    new_lo = lo + inc_lo
    carry = np.uint64(1) if new_lo < lo else np.uint64(0)
    return hi + inc_hi + carry, new_lo


@jit(cache=True, inline="always")
def _output(s_hi, s_lo):
    """XSL-RR: rotate (high ^ low) right by the top six bits of the state."""
    value = s_hi ^ s_lo
    rot = s_hi >> np.uint64(58)
    return (value >> rot) | (value << ((np.uint64(64) - rot) & np.uint64(63)))


@jit(cache=True, inline="always")
def _words(value, out, n):
    """Append ``value``'s little-endian 32-bit words (one word for 0) to ``out[n:]``."""
    v = np.uint64(value)
    out[n] = v & _MASK32
    n += 1
    v >>= np.uint64(32)
    if v > np.uint64(0):
        out[n] = v
        n += 1
    return n


@jit(cache=True)
def _seeded_state(first, second, two):
    """The PCG64 state (high, low, increment high, increment low) of ``default_rng([first,
    second] if two else first)`` before its first draw: numpy's SeedSequence hashing and
    ``pcg_setseq_128_srandom_r``."""
    entropy = np.zeros(4, np.uint64)
    n = _words(first, entropy, 0)
    if two:
        n = _words(second, entropy, n)
    pool = np.zeros(4, np.uint64)
    hash_const = _INIT_A
    for i in range(4):  # entropy words beyond the pool (n > 4) cannot occur: ints < 2**64
        pool[i], hash_const = _hashmix(entropy[i] if i < n else np.uint64(0), hash_const)
    for i_src in range(4):
        for i_dst in range(4):
            if i_src != i_dst:
                mixed, hash_const = _hashmix(pool[i_src], hash_const)
                pool[i_dst] = _mix(pool[i_dst], mixed)
    # generate_state(4, uint64): eight 32-bit words cycling over the pool, paired little-endian
    state = np.zeros(8, np.uint64)
    hash_const = _INIT_B
    for i in range(8):
        value = (pool[i % 4] ^ hash_const) & _MASK32
        hash_const = (hash_const * _MULT_B) & _MASK32
        value = (value * hash_const) & _MASK32
        value ^= value >> _XSHIFT
        state[i] = value
    seed_hi = state[0] | (state[1] << np.uint64(32))
    seed_lo = state[2] | (state[3] << np.uint64(32))
    seq_hi = state[4] | (state[5] << np.uint64(32))
    seq_lo = state[6] | (state[7] << np.uint64(32))
    # pcg_setseq_128_srandom_r
    inc_hi = (seq_hi << np.uint64(1)) | (seq_lo >> np.uint64(63))
    inc_lo = (seq_lo << np.uint64(1)) | np.uint64(1)
    s_hi, s_lo = _step(np.uint64(0), np.uint64(0), inc_hi, inc_lo)
    s_lo_sum = s_lo + seed_lo
    carry = np.uint64(1) if s_lo_sum < s_lo else np.uint64(0)
    s_hi, s_lo = s_hi + seed_hi + carry, s_lo_sum
    s_hi, s_lo = _step(s_hi, s_lo, inc_hi, inc_lo)
    return s_hi, s_lo, inc_hi, inc_lo


@jit(cache=True)
def _next_double(s_hi, s_lo, inc_hi, inc_lo):
    """PCG64's next ``random()``: (the double, the state after it)."""
    s_hi, s_lo = _step(s_hi, s_lo, inc_hi, inc_lo)
    return np.float64(_output(s_hi, s_lo) >> np.uint64(11)) * _TO_DOUBLE, s_hi, s_lo


@jit(cache=True)
def _seeded_doubles(first, second, two, count, out):
    """``default_rng([first, second] if two else first).random(count)`` into ``out[:count]``."""
    s_hi, s_lo, inc_hi, inc_lo = _seeded_state(first, second, two)
    for i in range(count):
        out[i], s_hi, s_lo = _next_double(s_hi, s_lo, inc_hi, inc_lo)


@jit(cache=True)
def _first_doubles_of_pairs(keys, seeds, out):
    """out[i, j] = default_rng([keys[i], seeds[i, j]]).random() for every pair."""
    one = np.zeros(1)
    for i in range(seeds.shape[0]):
        for j in range(seeds.shape[1]):
            _seeded_doubles(keys[i], seeds[i, j], True, 1, one)
            out[i, j] = one[0]


@jit(cache=True)
def _uniforms_of_seeds(seeds, low, span, out):
    """out[j] = low + span · default_rng(seeds[j]).random(len(low)), elementwise."""
    draws = np.zeros(low.shape[0])
    for j in range(seeds.shape[0]):
        _seeded_doubles(seeds[j], 0, False, low.shape[0], draws)
        for c in range(low.shape[0]):
            out[j, c] = low[c] + span[c] * draws[c]


def _checked_seeds(values: np.ndarray, what: str) -> np.ndarray:
    values = np.asarray(values)
    if values.size and (values.min() < 0):
        raise ValueError(f"{what} must be non-negative (numpy's SeedSequence), got "
                         f"{int(values.min())}")
    return np.ascontiguousarray(values, dtype=np.int64)


def first_uniforms(noise_keys: np.ndarray, episode_seeds: np.ndarray) -> np.ndarray:
    """[k, e]: the first ``random()`` of ``episode_stream(noise_keys[i], seeds[i, j])``
    (``episode_seeds`` [e] shared by every key, or [k, e])."""
    keys = _checked_seeds(noise_keys, "noise keys")
    rows = np.broadcast_to(np.asarray(episode_seeds), (len(keys), np.shape(episode_seeds)[-1]))
    rows = _checked_seeds(rows, "episode seeds")
    out = np.empty(rows.shape)
    _first_doubles_of_pairs(keys, rows, out)
    return out


def seeded_uniforms(seeds: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """[e, d]: row j is ``numpy.random.default_rng(seeds[j]).uniform(low, high)``."""
    seeds = _checked_seeds(np.asarray(seeds).reshape(-1), "seeds")
    low = np.ascontiguousarray(low, dtype=np.float64)
    span = np.ascontiguousarray(np.subtract(high, low), dtype=np.float64)
    out = np.empty((len(seeds), low.shape[0]))
    _uniforms_of_seeds(seeds, low, span, out)
    return out
