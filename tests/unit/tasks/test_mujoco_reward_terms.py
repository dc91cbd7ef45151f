"""The MuJoCo rewards' named terms against the ``reward_*`` entries of gymnasium's ``info``.

The terms are what a step-by-step Gymnasium env will put in its ``info``, so each must be the
value gymnasium reports for the same state and action, under the same key and in the same
order; the weights they are made of must be gymnasium's keyword arguments, with its defaults,
and must really be used (an instance with other weights matches ``gymnasium.make`` with the
same keyword arguments). The episodes are the equivalence tests' (``test_mujoco_tasks``).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import gymnasium
import numpy as np
import pytest
from test_mujoco_tasks import TASKS, TOL, gym_env, reset_side_by_side

from es_tasks.mujoco.assets import mujoco_warnings_to_python
from es_tasks.mujoco.envs import ENVS
from es_tasks.mujoco.episodes import MujocoEpisodes

# gymnasium v5 keyword arguments that shape the reward or its termination
REWARD_KWARGS = (
    "forward_reward_weight", "ctrl_cost_weight", "healthy_reward", "terminate_when_unhealthy",
    "contact_cost_weight", "contact_force_range", "contact_cost_range", "healthy_state_range",
    "healthy_z_range", "healthy_angle_range", "reset_noise_scale", "main_body",
)  # fmt: skip
FALLING = ("Hopper", "Walker2d", "Ant", "Humanoid")


def side_by_side(
    ours: MujocoEpisodes,
    refs: list[gymnasium.Env],
    seeds: np.ndarray,
    scales: np.ndarray,
    steps: int,
) -> Iterator[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], list[tuple]]]:
    """Step our batch and one gymnasium env per row with the same actions.

    Yields (live rows, our terminated, our ``last_terms``, each live row's gymnasium
    ``(obs, reward, terminated, info)``) per step, after checking observation and reward;
    rows drop out when they terminate. Seeds and actions are drawn as in the equivalence test.
    """
    reset_side_by_side(ours, refs, seeds)
    rng = np.random.default_rng(0)
    live = np.arange(len(seeds))
    for _ in range(steps):
        high = ours.action_high * scales[live, None]
        actions = rng.uniform(-high, high)
        reward, terminated = ours.step(live, actions)
        obs = ours.observe(live)
        ref_steps = []
        for i, row in enumerate(live):
            ref_obs, ref_reward, ref_terminated, _, info = refs[row].step(actions[i])
            np.testing.assert_allclose(obs[i], ref_obs, rtol=0, atol=TOL)
            assert reward[i] == pytest.approx(ref_reward, rel=0, abs=TOL)
            assert bool(terminated[i]) == ref_terminated
            ref_steps.append((ref_obs, ref_reward, ref_terminated, info))
        terms = ours.last_terms
        for key, values in terms.items():
            assert values.shape == (len(live),), key
        total = sum(terms.values())
        np.testing.assert_allclose(total, reward, rtol=1e-12, atol=1e-12)  # rounding only
        yield live, terminated, terms, ref_steps
        live = live[~terminated]
        if live.size == 0:
            break


def assert_terms_match(terms: dict[str, np.ndarray], ref_steps: list[tuple]) -> None:
    """Our terms are gymnasium's ``reward_*`` info entries: same keys, order and values."""
    for i, (_, _, _, info) in enumerate(ref_steps):
        assert list(terms) == [key for key in info if key.startswith("reward_")]
        for key, values in terms.items():
            assert values[i] == pytest.approx(float(info[key]), rel=0, abs=TOL), key


@pytest.mark.parametrize("name", TASKS)
def test_terms_equal_gymnasium_info_step_by_step(name: str) -> None:
    """The equivalence test's three episodes; every step's terms against each row's info."""
    ours = MujocoEpisodes(name)
    assert ours.last_terms == {}
    seeds = np.array([3, 11, 3])
    scales = np.array([0.2, 1.3, 0.05])
    refs = [gym_env(name) for _ in seeds]
    assert list(ours.env.reward_terms) == list(ENVS[name].reward_terms)
    fell = 0
    for _, terminated, terms, ref_steps in side_by_side(ours, refs, seeds, scales, 1000):
        assert list(terms) == list(ours.env.reward_terms)
        assert_terms_match(terms, ref_steps)
        assert (terms["reward_ctrl"] <= 0).all()
        if name in FALLING:
            # the survival bonus is paid exactly while healthy; the falling step earns none
            expected = np.where(terminated, 0.0, ours.env.healthy_reward)
            np.testing.assert_array_equal(terms["reward_survive"], expected)
            fell += int(terminated.sum())
    assert (fell > 0) == (name in FALLING)  # the unhealthy case was compared too
    assert ours.reset(seeds).shape[0] == 3 and ours.last_terms == {}


@pytest.mark.parametrize("name", TASKS)
def test_weights_are_gymnasium_keyword_arguments_and_defaults(name: str) -> None:
    """Each env class holds exactly gymnasium's reward arguments, at gymnasium's defaults."""
    env_class, ref = ENVS[name], gym_env(name)
    for kwarg in REWARD_KWARGS:
        assert hasattr(env_class, kwarg) == hasattr(ref, f"_{kwarg}"), kwarg
        if hasattr(env_class, kwarg):
            assert getattr(env_class, kwarg) == getattr(ref, f"_{kwarg}"), kwarg


# non-default weights, chosen so that each one matters: clipping ranges that bite, a walker
# that keeps going after it falls (so unhealthy steps with no survival bonus follow)
VARIANTS = {
    "Swimmer": {"forward_reward_weight": 3.0, "ctrl_cost_weight": 0.02},
    "HalfCheetah": {"forward_reward_weight": 0.5, "ctrl_cost_weight": 0.3},
    "Hopper": {
        "forward_reward_weight": 2.0, "ctrl_cost_weight": 0.05, "healthy_reward": 0.5,
        "healthy_angle_range": (-0.3, 0.3), "healthy_state_range": (-50.0, 50.0),
    },
    "Walker2d": {
        "healthy_reward": 2.0, "terminate_when_unhealthy": False, "healthy_z_range": (1.1, 2.0),
    },
    "Ant": {
        "forward_reward_weight": 1.5, "ctrl_cost_weight": 0.1, "contact_cost_weight": 1e-2,
        "contact_force_range": (-0.2, 0.3), "healthy_reward": 2.0, "healthy_z_range": (0.3, 1.0),
    },
    "Humanoid": {
        "contact_cost_weight": 1e-5, "contact_cost_range": (-np.inf, 2e-3),
        "healthy_reward": 1.0, "ctrl_cost_weight": 0.2,
    },
}  # fmt: skip


@pytest.mark.parametrize("name", TASKS)
def test_other_weights_match_gymnasium_with_the_same_kwargs(name: str) -> None:
    """Weights set on our env instance act as the same keyword arguments of gymnasium.make."""
    kwargs = VARIANTS[name]
    ours = MujocoEpisodes(name)
    for kwarg, value in kwargs.items():
        setattr(ours.env, kwarg, value)
    seeds = np.array([5, 8])
    with mujoco_warnings_to_python(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        refs = [gymnasium.make(f"{name}-v5", **kwargs).unwrapped for _ in seeds]
    unhealthy = 0
    for _, _, terms, ref_steps in side_by_side(ours, refs, seeds, np.array([0.3, 1.0]), 150):
        assert_terms_match(terms, ref_steps)
        if "reward_survive" in terms:
            assert set(np.unique(terms["reward_survive"])) <= {0.0, kwargs["healthy_reward"]}
            unhealthy += int((terms["reward_survive"] == 0).sum())
    if name == "Walker2d":
        assert unhealthy > 1  # kept going while unhealthy, without the bonus


def test_step_reward_is_step_with_its_terms() -> None:
    """``step`` and ``step_reward`` of two identical batches give the same arrays, bit for bit."""
    a, b = MujocoEpisodes("Ant"), MujocoEpisodes("Ant")
    seeds = np.array([1, 2, 3, 4])
    a.reset(seeds)
    b.reset(seeds)
    rng = np.random.default_rng(3)
    rows = np.array([0, 2, 3])
    for _ in range(20):
        actions = rng.uniform(-a.action_high, a.action_high, (len(rows), a.act_dim))
        reward, terminated = a.step(rows, actions)
        outcome = b.step_reward(rows, actions)
        np.testing.assert_array_equal(reward, outcome.reward)
        np.testing.assert_array_equal(terminated, outcome.terminated)
        assert b.last_terms is outcome.terms
        assert list(a.last_terms) == list(outcome.terms)
        for key, values in outcome.terms.items():
            np.testing.assert_array_equal(a.last_terms[key], values)
