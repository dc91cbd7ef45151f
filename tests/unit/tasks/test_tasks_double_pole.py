"""cartpole/LongDoublePole: dynamics, termination, seeding, policies, variants."""

from __future__ import annotations

import math

import numpy as np
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.cartpole.double_pole import VARIANTS, make
from es_tasks.cartpole.reference_controller import lqr_genome
from es_tasks.normaliser import RunningStats
from es_tasks.policies import initial_genome, make_policy, num_params

SPEC = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}
N = num_params(SPEC, 3, 1)


# --- an independent scalar implementation of Wieland's equations and classical RK4 ---------
def _derivative(s, force, mass, half):
    """ds/dt for s = [x, x', th1, th1', th2, th2'] (g = -9.8 in this sign convention)."""
    g, mu, cart = -9.8, 2e-6, 1.0
    eff_force, eff_mass, fric = [], [], []
    for p in range(2):
        th, thd, m, h = s[2 + 2 * p], s[3 + 2 * p], mass[p], half[p]
        fric.append(mu * thd / (m * h))
        eff_force.append(m * h * thd**2 * math.sin(th)
                         + 0.75 * m * math.cos(th) * (fric[p] + g * math.sin(th)))
        eff_mass.append(m * (1 - 0.75 * math.cos(th) ** 2))
    xacc = (force + sum(eff_force)) / (cart + sum(eff_mass))
    thacc = [
        -0.75 / half[p] * (xacc * math.cos(s[2 + 2 * p]) + g * math.sin(s[2 + 2 * p]) + fric[p])
        for p in range(2)
    ]
    return np.array([s[1], xacc, s[3], thacc[0], s[5], thacc[1]])


def _reference_step(s, force, mass=(0.1, 0.05), half=(0.5, 0.25)):
    """One 0.02 s control step: two RK4 steps of 0.01 s with the force held."""
    dt = 0.01
    s = np.array(s, dtype=float)
    for _ in range(2):
        k1 = _derivative(s, force, mass, half)
        k2 = _derivative(s + dt / 2 * k1, force, mass, half)
        k3 = _derivative(s + dt / 2 * k2, force, mass, half)
        k4 = _derivative(s + dt * k3, force, mass, half)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.fixture(scope="module")
def task():
    return es_tasks.make("cartpole/LongDoublePole")


def _random_genomes(k, seed=0):
    rng = np.random.default_rng(seed)
    return np.stack([initial_genome(SPEC, 3, 1, rng) for _ in range(k)])


def _genomes_with_reference(k=3):
    return np.concatenate([lqr_genome()[None], _random_genomes(k)])


def test_registered_with_paper_settings(task):
    assert "cartpole/LongDoublePole" in es_tasks.names()
    assert (task.obs_dim, task.act_dim) == (3, 1)
    s = task.settings
    assert s["policy"] == SPEC and s["episodes"] == 50 and s["popsize"] == 40
    assert (s["normalise"], s["action_noise"], s["max_steps"], s["total_steps"]) == (
        False, 0.0, 1000, 10**10,
    )
    assert task.variant == VARIANTS["evorobotpy"]


def test_dynamics_equal_independent_scalar_implementation(task):
    genomes = _genomes_with_reference()
    result, states, actions = task.trace(genomes, SPEC, episode_seeds=np.arange(4), max_steps=1000)
    assert result.episode_steps[0].max() == 1000  # whole 1000-step episodes are covered
    for i in range(len(genomes)):
        for j in range(4):
            n = result.episode_steps[i, j]
            for t in range(n):  # every step of the episode, from the simulator's own state
                ref = _reference_step(list(states[i, j, t]), 10.0 * actions[i, j, t])
                np.testing.assert_allclose(states[i, j, t + 1], ref, rtol=1e-11, atol=1e-13)
            if i > 0:  # short open-loop episodes: replaying the forces from the start agrees too
                s = list(states[i, j, 0])
                for t in range(n):
                    s = _reference_step(s, 10.0 * actions[i, j, t])
                np.testing.assert_allclose(states[i, j, n], s, rtol=1e-9, atol=1e-11)


def test_network_outputs_equal_the_batch_policy(task):
    genomes = _genomes_with_reference()
    result, states, actions = task.trace(genomes, SPEC, episode_seeds=np.arange(3), max_steps=300)
    obs = states[..., [0, 2, 4]] / np.array([4.8, 0.52, 0.52])  # [k, e, T + 1, 3]
    policy = make_policy(SPEC, 3, 1, genomes)
    policy.reset((3,))
    for t in range(300):
        a = policy.act(obs[:, :, t])[..., 0]
        alive = t < result.episode_steps
        np.testing.assert_array_equal(a[alive], actions[:, :, t][alive])


@pytest.mark.parametrize(("pole", "lean"), [(0, 0.05), (0, -0.05), (1, 0.05), (1, -0.05)])
def test_zero_force_pole_falls_to_the_side_it_leans(task, pole, lean):
    start = np.zeros(6)
    start[2 + 2 * pole] = lean
    zero = np.zeros((1, N), np.float32)  # tanh(0) = 0 → F = 10 · 0 = 0 N
    result, states, actions = task.trace(
        zero, SPEC, episode_seeds=[0], max_steps=1000, initial_states=start[None]
    )
    assert not actions.any()
    n = result.episode_steps[0, 0]
    angle = states[0, 0, : n + 1, 2 + 2 * pole]
    assert np.all(np.sign(angle) == np.sign(lean))
    assert np.all(np.diff(np.abs(angle)) > 0)  # it only ever falls further
    assert abs(angle[-1]) > task.variant.failure_angle
    assert result.behaviour[0, 0, 2] == 2 + pole  # failure: long (2) or short (3) pole
    assert n < 200  # falls within a few seconds


@pytest.mark.parametrize(
    ("start", "code"),
    [
        ([2.39, 1.0, 0, 0, 0, 0], 1),
        ([-2.39, -1.0, 0, 0, 0, 0], 1),
        ([0, 0, 0.62, 1.0, 0, 0], 2),
        ([0, 0, -0.62, -1.0, 0, 0], 2),
        ([0, 0, 0, 0, 0.62, 1.0], 3),
        ([0, 0, 0, 0, -0.62, -1.0], 3),
    ],
)
def test_each_failure_condition_ends_the_episode(task, start, code):
    zero = np.zeros((1, N), np.float32)
    result, states, _ = task.trace(
        zero, SPEC, episode_seeds=[0], max_steps=1000, initial_states=np.array([start])
    )
    assert result.behaviour[0, 0, 2] == code
    assert result.episode_steps[0, 0] == 1  # the failing step is simulated and counted…
    assert result.episode_returns[0, 0] == 0.0  # …but not rewarded
    x, t1, t2 = states[0, 0, 1, [0, 2, 4]]
    limit = task.variant.failure_angle
    assert (abs(x) > 2.4, abs(t1) > limit, abs(t2) > limit)[code - 1]


def test_episode_ends_at_max_steps_with_full_reward(task):
    result = task.evaluate(lqr_genome()[None], SPEC, EvalConditions(episode_seeds=np.arange(20),
                           noise_keys=[0], max_steps=100))
    full = result.behaviour[0, :, 2] == 0
    assert full.sum() >= 10
    np.testing.assert_array_equal(result.episode_steps[0, full], 100)
    np.testing.assert_array_equal(result.episode_returns[0, full], 1.0)
    failed = ~full
    np.testing.assert_array_equal(
        result.episode_returns[0, failed] * 100, result.episode_steps[0, failed] - 1
    )


def test_same_seeds_same_results_and_batching_does_not_matter(task):
    genomes = _genomes_with_reference(5)
    kw = {"episode_seeds": np.arange(10, 20), "noise_keys": np.arange(6), "max_steps": 1000}
    a = task.evaluate(genomes, SPEC, EvalConditions(**kw))
    b = task.evaluate(genomes, SPEC, EvalConditions(**kw))
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
    np.testing.assert_array_equal(a.behaviour, b.behaviour)
    alone = task.evaluate(genomes[2:3], SPEC, EvalConditions(**{**kw, "noise_keys": [2]}))
    np.testing.assert_array_equal(alone.episode_returns[0], a.episode_returns[2])
    np.testing.assert_array_equal(alone.behaviour[0], a.behaviour[2])
    other = task.evaluate(genomes, SPEC,
                          EvalConditions(**{**kw, "episode_seeds": np.arange(20, 30)}))
    assert not np.array_equal(other.episode_returns, a.episode_returns)


def test_initial_states_depend_on_the_seed_alone_and_respect_the_ranges(task):
    seeds = np.arange(2000)
    s = task.initial_states(seeds)
    np.testing.assert_array_equal(task.initial_states(seeds[5:7]), s[5:7])
    ranges = np.array([1.944, 1.215, 0.10472, 0.135088, 0.10472, 0.135088])
    assert np.all(np.abs(s) <= ranges)
    assert np.all(np.abs(s).max(axis=0) > 0.95 * ranges)
    paper = make("paper").initial_states(seeds)
    assert np.abs(paper[:, 2]).max() <= 0.0472 < np.abs(s[:, 2]).max()


def test_hand_tuned_controller_balances_longer_than_random_genomes(task):
    kw = {"episode_seeds": np.arange(50), "max_steps": 1000}
    reference = task.evaluate(lqr_genome()[None], SPEC,
                              EvalConditions(noise_keys=[0], **kw)).fitness[0]
    random = task.evaluate(_random_genomes(40, seed=7), SPEC,
                           EvalConditions(noise_keys=np.arange(40), **kw))
    assert reference > 0.5
    assert reference > 5 * random.fitness.max()


def test_force_mappings_of_the_variants():
    zero = np.zeros((1, N), np.float32)
    start = np.zeros((1, 6))
    for variant, expected_sign in (("evorobotpy", 0.0), ("eme", -1.0), ("paper", 0.0)):
        _, states, _ = make(variant).trace(zero, SPEC, episode_seeds=[0], max_steps=1,
                                           initial_states=start)
        assert np.sign(states[0, 0, 1, 1]) == expected_sign  # F = 20 (0 − 0.5) = −10 N in EME
    heavy = make("paper")
    assert heavy.variant.pole_masses == (0.5, 0.25)
    custom = make(theta1_range=0.2, pole_masses=[0.2, 0.1])
    assert custom.variant.theta1_range == 0.2 and custom.variant.pole_masses == (0.2, 0.1)
    with pytest.raises(ValueError, match="variant"):
        make("wieland")
    with pytest.raises(ValueError, match="unknown options"):
        make(mass=3)
    with pytest.raises(ValueError, match="force_mapping"):
        make(force_mapping="linear")


def test_action_noise_is_keyed_by_candidate(task):
    genomes = np.repeat(lqr_genome()[None], 3, axis=0)
    kw = {"episode_seeds": np.arange(10), "max_steps": 300}
    clean = task.evaluate(genomes, SPEC, EvalConditions(noise_keys=[1, 1, 2], **kw))
    noisy_conditions = EvalConditions(noise_keys=[1, 1, 2], action_noise=0.3, **kw)
    noisy = task.evaluate(genomes, SPEC, noisy_conditions)
    again = task.evaluate(genomes, SPEC, noisy_conditions)
    np.testing.assert_array_equal(noisy.behaviour, again.behaviour)
    np.testing.assert_array_equal(noisy.behaviour[0], noisy.behaviour[1])  # same key, same noise
    assert not np.array_equal(noisy.behaviour[0], noisy.behaviour[2])
    assert not np.array_equal(noisy.behaviour[0], clean.behaviour[0])


def test_observation_sums_and_normaliser(task):
    genomes = _genomes_with_reference()
    seeds = np.arange(4)
    result, states, _ = task.trace(genomes, SPEC, episode_seeds=seeds, max_steps=400)
    full = task.evaluate(genomes, SPEC, EvalConditions(episode_seeds=seeds, noise_keys=np.arange(4),
                         max_steps=400, obs_sample_probability=1.0))
    np.testing.assert_array_equal(full.obs_count, result.steps)
    obs = states[..., [0, 2, 4]] / np.array([4.8, 0.52, 0.52])
    alive = np.arange(401)[None, None, :] < result.episode_steps[..., None]  # observed states
    np.testing.assert_allclose(full.obs_sum, np.where(alive[..., None], obs, 0).sum(axis=(1, 2)))
    none = task.evaluate(genomes, SPEC, EvalConditions(episode_seeds=seeds, noise_keys=np.arange(4),
                         max_steps=400))
    assert not none.obs_count.any()
    identity = RunningStats(3).normaliser()  # mean 0, std 1: observations pass unchanged
    same = task.evaluate(genomes, SPEC, EvalConditions(episode_seeds=seeds, noise_keys=np.arange(4),
                         max_steps=400, normaliser=identity))
    np.testing.assert_array_equal(same.behaviour, none.behaviour)
    stats = RunningStats(3)
    stats.merge(full.obs_sum, full.obs_sumsq, full.obs_count)
    shifted = task.evaluate(genomes, SPEC, EvalConditions(
        episode_seeds=seeds, noise_keys=np.arange(4), max_steps=400,
        normaliser=stats.normaliser()))
    assert not np.array_equal(shifted.behaviour, none.behaviour)


def test_rejects_feedforward_policies(task):
    with pytest.raises(ValueError, match="recurrent"):
        task.evaluate(np.zeros((1, 41), np.float32), {"type": "feedforward", "hidden": [10]},
                      EvalConditions(episode_seeds=[0], noise_keys=[0], max_steps=10))


def test_polynomial_sin_cos_within_one_ulp_and_libm_beyond():
    from es_tasks.cartpole import dynamics

    xs = np.concatenate([np.random.default_rng(8).uniform(-0.785, 0.785, 20_000),
                         [0.0, 1e-9, -0.785, 0.9, -2.0, 40.0]])
    for x in xs:
        s, c = dynamics.sin(x), dynamics.cos(x)
        assert abs(s - math.sin(x)) <= np.spacing(abs(math.sin(x))) or s == math.sin(x)
        assert abs(c - math.cos(x)) <= np.spacing(abs(math.cos(x)))
        if abs(x) > 0.785:
            assert (s, c) == (math.sin(x), math.cos(x))
