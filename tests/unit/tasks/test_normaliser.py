"""Observation normaliser: the paper's running statistics, merged from partial sums."""

from __future__ import annotations

import numpy as np
import pytest

from es_tasks.base import Normaliser, episode_stream
from es_tasks.normaliser import (
    ObsSums,
    RunningStats,
    normalise,
    normalise_into,
    normaliser_arrays,
    stats_episodes,
)


def test_initial_state_and_formula():
    stats = RunningStats(3)
    np.testing.assert_array_equal(stats.mean, 0.0)
    np.testing.assert_allclose(stats.std, 1.0)  # sqrt(max(0.01 / 0.01 - 0, 0.01))
    rng = np.random.default_rng(0)
    obs = rng.normal([2.0, -1.0, 0.0], [3.0, 0.5, 0.01], size=(500, 3))
    stats.merge(obs.sum(axis=0), (obs**2).sum(axis=0), len(obs))
    count = 500 + 0.01
    mean = obs.sum(axis=0) / count
    var = ((obs**2).sum(axis=0) + 0.01) / count - mean**2
    np.testing.assert_allclose(stats.mean, mean, rtol=1e-12)
    np.testing.assert_allclose(stats.std, np.sqrt(np.maximum(var, 0.01)), rtol=1e-12)
    assert stats.std[2] == pytest.approx(0.1)  # the variance floor of 0.01
    assert abs(stats.std[0] - 3.0) < 0.3 and abs(stats.mean[0] - 2.0) < 0.5


def test_merge_is_in_candidate_order_and_split_independent():
    rng = np.random.default_rng(1)
    s, sq, c = rng.normal(size=(8, 4)) * 1e3, rng.random((8, 4)) * 1e6, rng.integers(0, 99, 8)
    whole = RunningStats(4)
    whole.merge(s, sq, c)
    by_row = RunningStats(4)
    for i in range(8):
        by_row.merge(s[i], sq[i], c[i])
    halves = RunningStats(4)
    halves.merge(s[:3], sq[:3], c[:3])
    halves.merge(s[3:], sq[3:], c[3:])
    for other in (by_row, halves):
        np.testing.assert_array_equal(whole.sum, other.sum)
        np.testing.assert_array_equal(whole.sumsq, other.sumsq)
        assert whole.count == other.count
    with pytest.raises(ValueError, match="length"):
        whole.merge(s, sq, c[:3])


def test_clip_and_switch_off():
    norm = Normaliser(mean=np.array([0.0, 1.0]), std=np.array([0.1, 2.0]), clip=5.0)
    obs = np.array([[1.0, 1.0], [-0.2, 21.0], [0.3, -3.0]])
    out = normalise(obs, norm)
    np.testing.assert_allclose(out, [[5.0, 0.0], [-2.0, 5.0], [3.0, -2.0]])
    assert normalise(obs, None) is obs
    single = np.empty(2)
    for row, expected in zip(obs, out, strict=True):
        normalise_into(row, norm.mean, norm.std, norm.clip, single)
        np.testing.assert_array_equal(single, expected)
    enabled, *_ = normaliser_arrays(None, 2)
    assert not enabled
    with pytest.raises(ValueError, match="obs_dim"):
        normaliser_arrays(norm, 3)


def test_state_dict_round_trip():
    stats = RunningStats(2)
    stats.merge(np.array([1.0, 2.0]), np.array([3.0, 4.0]), 5)
    restored = RunningStats(2)
    restored.load_state_dict(stats.state_dict())
    np.testing.assert_array_equal(restored.mean, stats.mean)
    np.testing.assert_array_equal(restored.std, stats.std)
    assert restored.normaliser().clip == 5.0
    with pytest.raises(ValueError, match="obs_dim"):
        RunningStats(3).load_state_dict(stats.state_dict())


def test_episode_sampling_uses_the_first_draw_of_each_stream():
    keys, seeds = np.array([11, 12, 13]), np.array([100, 200])
    chosen, streams = stats_episodes(keys, seeds, 0.5, keep_streams=True)
    for i, key in enumerate(keys):
        for j, seed in enumerate(seeds):
            fresh = episode_stream(key, seed)
            assert chosen[i, j] == (fresh.random() < 0.5)
            assert streams[i][j].random() == fresh.random()  # positioned after the draw
    again, none = stats_episodes(keys, seeds, 0.5)
    np.testing.assert_array_equal(again, chosen)
    assert none is None
    assert not stats_episodes(keys, seeds, 0.0)[0].any()
    assert stats_episodes(keys, seeds, 1.0)[0].all()
    many, _ = stats_episodes(np.arange(400), np.arange(50), 0.01)
    assert 0.005 < many.mean() < 0.015


def test_obs_sums_take_sampled_running_episodes_only():
    sampled = np.array([[True, False], [True, True]])
    sums = ObsSums(sampled, 2)
    rng = np.random.default_rng(2)
    steps = [rng.normal(size=(2, 2, 2)) for _ in range(3)]
    alive = [np.ones((2, 2), bool), np.array([[True, True], [False, True]]), np.ones((2, 2), bool)]
    for obs, a in zip(steps, alive, strict=True):
        sums.add(obs, a)
    s, sq, c = sums.totals()
    taken = [np.where((sampled & a)[..., None], o, 0.0) for o, a in zip(steps, alive, strict=True)]
    exp_s = sum(o.sum(axis=1) for o in taken)
    exp_sq = sum((o**2).sum(axis=1) for o in taken)
    np.testing.assert_allclose(s, exp_s)
    np.testing.assert_allclose(sq, exp_sq)
    np.testing.assert_array_equal(c, [3, 5])


@pytest.mark.parametrize("episodes", [0, 1, 7, 500])
def test_totals_add_the_episodes_one_after_another_from_positive_zero(episodes):
    """Bit for bit the per-episode loop every worker once ran (its order makes a candidate's
    statistics independent of numpy's pairwise summation), signed zeros included."""
    rng = np.random.default_rng(episodes)
    sums = ObsSums(np.ones((3, episodes), bool), 4)
    sums.sum[...] = rng.standard_normal(sums.sum.shape) * 10.0 ** rng.integers(-8, 8,
                                                                                sums.sum.shape)
    sums.sum[0] = -0.0  # a candidate whose every component is -0.0: the loop says +0.0
    sums.sumsq[...] = sums.sum ** 2
    sums.count[...] = rng.integers(0, 1000, sums.count.shape)
    expected = [np.zeros((3, 4)), np.zeros((3, 4)), np.zeros(3)]
    for j in range(episodes):
        expected[0] += sums.sum[:, j]
        expected[1] += sums.sumsq[:, j]
        expected[2] += sums.count[:, j]
    for got, want in zip(sums.totals(), expected, strict=True):
        assert got.shape == want.shape
        assert got.tobytes() == want.tobytes()
