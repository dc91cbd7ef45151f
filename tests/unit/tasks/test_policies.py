"""Policy networks: parameter counts, initialisations, outputs, recurrence, batching."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from es_tasks.policies import initial_genome, make_policy, num_params, resolve_spec

FF50 = {"type": "feedforward", "hidden": [50], "output": "linear"}
HUMANOID = {"type": "feedforward", "hidden": [256, 256], "output": "linear"}
BINS = {"type": "feedforward", "hidden": [50], "output": "bins", "bins": 10}
RNN = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}


@pytest.mark.parametrize(
    ("spec", "obs_dim", "act_dim", "expected"),
    [
        (FF50, 17, 6, 1206),  # paper: HalfCheetah / Walker2d (v5 has the same sizes)
        (HUMANOID, 376, 17, 166_673),  # paper: Humanoid (paper-era 376 inputs)
        (HUMANOID, 348, 17, 159_505),  # Humanoid-v5
        (BINS, 11, 3, 2130),  # Hopper
        (BINS, 8, 2, 1470),  # Swimmer
        (FF50, 105, 8, 5708),  # Ant-v5
        (FF50, 15, 3, 953),  # PyBullet Hopper
        (FF50, 26, 6, 1656),  # PyBullet HalfCheetah
        (FF50, 28, 8, 1858),  # PyBullet Ant
        (FF50, 22, 6, 1456),  # PyBullet Walker2D
        ({**HUMANOID}, 44, 17, 81_681),  # PyBullet Humanoid
        (RNN, 3, 1, 165),  # double pole: 11 biases + 11 x (3 + 11)
        (RNN, 19, 4, 476),  # swarm: 14 biases + 14 x (19 + 14)
    ],
)
def test_parameter_counts(spec, obs_dim, act_dim, expected):
    assert num_params(spec, obs_dim, act_dim) == expected
    g = initial_genome(spec, obs_dim, act_dim, np.random.default_rng(0))
    assert g.shape == (expected,) and g.dtype == np.float32


def test_normc_unit_norms_and_zero_biases():
    obs, act, hidden = 30, 6, 64
    g = initial_genome(FF50 | {"hidden": [hidden]}, obs, act, np.random.default_rng(1))
    w1 = g[: obs * hidden].reshape(obs, hidden).astype(np.float64)
    b1 = g[obs * hidden : obs * hidden + hidden]
    rest = g[obs * hidden + hidden :]
    w2 = rest[: hidden * act].reshape(hidden, act).astype(np.float64)
    b2 = rest[hidden * act :]
    np.testing.assert_allclose(np.linalg.norm(w1, axis=0), 1.0, rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(w2, axis=0), 0.01, rtol=1e-6)
    assert not b1.any() and not b2.any()
    assert abs(w1.mean()) < 0.05  # a Gaussian direction, not a constant


def test_xavier_std_and_zero_biases():
    spec = RNN | {"hidden": 200}
    obs, act = 19, 4
    g = initial_genome(spec, obs, act, np.random.default_rng(2)).astype(np.float64)
    m = 200 + act
    assert not g[:m].any()
    w = g[m:]
    expected = np.sqrt(2.0 / ((obs + m) + m))
    assert abs(w.std() / expected - 1.0) < 0.01
    assert abs(w.mean()) < 0.1 * expected


def test_bins_map_argmax_to_evenly_spaced_actions():
    obs, act = 4, 2
    low, high = np.array([-1.0, 0.0]), np.array([1.0, 3.0])
    n = num_params(BINS, obs, act)
    genomes = np.zeros((10, n), np.float32)
    for k in range(10):
        # last-layer biases: bin k of action 0 and bin 9 - k of action 1 win
        b_out = genomes[k, n - act * 10 :]
        b_out[k] = 1.0
        b_out[10 + 9 - k] = 1.0
    policy = make_policy(BINS, obs, act, genomes, low, high)
    a = policy.act(np.zeros((10, obs)))
    ks = np.arange(10)
    np.testing.assert_allclose(a[:, 0], low[0] + ks * (high[0] - low[0]) / 9, atol=1e-15)
    np.testing.assert_allclose(a[:, 1], low[1] + (9 - ks) * (high[1] - low[1]) / 9, atol=1e-15)
    with pytest.raises(ValueError, match="action_low"):
        make_policy(BINS, obs, act, genomes)


def _feedforward_reference(genome, spec, obs_dim, act_dim, x):
    """Independent numpy version of the documented layout: per layer W[in, out] then b."""
    g = genome.astype(np.float64)
    sizes = [obs_dim, *spec["hidden"], act_dim]
    start = 0
    for layer, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        w = g[start : start + n_in * n_out].reshape(n_in, n_out)
        b = g[start + n_in * n_out : start + n_in * n_out + n_out]
        start += n_in * n_out + n_out
        x = x @ w + b
        if layer < len(sizes) - 2 or spec["output"] == "tanh":
            x = np.tanh(x)
    return x


@pytest.mark.parametrize("output", ["linear", "tanh"])
def test_feedforward_matches_reference_and_batch_equals_loop(output):
    spec = {"type": "feedforward", "hidden": [32, 16], "output": output}
    obs, act, k = 9, 3, 5
    rng = np.random.default_rng(3)
    genomes = rng.standard_normal((k, num_params(spec, obs, act))).astype(np.float32) * 0.5
    x = rng.standard_normal((k, 4, 7, obs))
    batch = make_policy(spec, obs, act, genomes).act(x)
    assert batch.shape == (k, 4, 7, act) and batch.dtype == np.float64
    for i in range(k):
        alone = make_policy(spec, obs, act, genomes[i]).act(x[i : i + 1])
        np.testing.assert_array_equal(alone[0], batch[i])
        ref = _feedforward_reference(genomes[i], resolve_spec(spec), obs, act, x[i])
        np.testing.assert_allclose(batch[i], ref, rtol=1e-12, atol=1e-12)


def _recurrent_reference(genome, hidden, act_dim, obs_seq, tanh_out=True):
    """evonet netType 2 from the documented layout: m biases, then W[m, n_in + m] row-major."""
    g = genome.astype(np.float64)
    n_in, m = obs_seq.shape[-1], hidden + act_dim
    b, w = g[:m], g[m:].reshape(m, n_in + m)
    act = np.zeros(m)
    outs = []
    for o in obs_seq:
        z = b + w @ np.concatenate([o, act])
        act = np.concatenate([np.tanh(z[:hidden]), np.tanh(z[hidden:]) if tanh_out else z[hidden:]])
        outs.append(act[hidden:])
    return np.array(outs)


@pytest.mark.parametrize("output", ["tanh", "linear"])
def test_recurrent_matches_reference_and_batch_equals_loop(output):
    spec = RNN | {"output": output}
    obs, act, k, e, steps = 5, 2, 4, 3, 12
    rng = np.random.default_rng(4)
    genomes = rng.standard_normal((k, num_params(spec, obs, act))).astype(np.float32) * 0.25
    x = rng.standard_normal((steps, k, e, obs))
    policy = make_policy(spec, obs, act, genomes)
    policy.reset((e,))
    batch = np.stack([policy.act(x[t]) for t in range(steps)])  # [T, k, e, act]
    for i in range(k):
        single = make_policy(spec, obs, act, genomes[i])
        single.reset((e,))
        alone = np.stack([single.act(x[t, i : i + 1]) for t in range(steps)])
        np.testing.assert_array_equal(alone[:, 0], batch[:, i])
        for j in range(e):
            ref = _recurrent_reference(genomes[i], 10, act, x[:, i, j], output == "tanh")
            np.testing.assert_allclose(batch[:, i, j], ref, rtol=1e-12, atol=1e-13)


def test_recurrent_state_carries_memory_and_reset_clears_it():
    obs, act = 3, 1
    rng = np.random.default_rng(5)
    genome = initial_genome(RNN, obs, act, rng) * 3
    policy = make_policy(RNN, obs, act, genome)
    probe = np.full((1, 2, obs), 0.3)
    policy.reset((2,))
    first = policy.act(probe)
    policy.act(rng.standard_normal((1, 2, obs)))
    later = policy.act(probe)
    assert not np.allclose(first, later)  # the same input after a history gives another output
    policy.reset((2,))
    assert policy.state is not None and not policy.state.any()
    np.testing.assert_array_equal(policy.act(probe), first)
    with pytest.raises(ValueError, match="reset"):
        policy.act(np.zeros((1, 5, obs)))  # batch shape differs from the reset one


def test_spec_validation():
    with pytest.raises(ValueError, match="unknown"):
        num_params({"type": "feedforward", "hiden": [5]}, 3, 1)
    with pytest.raises(ValueError, match="output"):
        num_params({"type": "recurrent", "output": "bins"}, 3, 1)
    with pytest.raises(ValueError, match="type"):
        num_params({"type": "lstm"}, 3, 1)
    assert resolve_spec({"type": "recurrent"})["hidden"] == 10
    with pytest.raises(ValueError, match="genomes"):
        make_policy(RNN, 3, 1, np.zeros((2, 7)))
