"""The MuJoCo task options every env or one env takes: ``control_cost`` (the cost of the action
asked for, gymnasium's, or of the action MuJoCo applied) and Walker2d's ``model`` (v5's feet or
gym v2's)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import es_tasks
from es_tasks.mujoco.episodes import MujocoEpisodes


def _steps(episodes: MujocoEpisodes, actions: np.ndarray) -> np.ndarray:
    episodes.reset(np.array([3, 3]))
    rows = np.arange(2)
    return np.array([episodes.step_reward(rows, a).terms["reward_ctrl"] for a in actions])


def test_the_clipped_control_cost_charges_the_action_mujoco_applied() -> None:
    """An action of ±5 on HalfCheetah's ±1 actuators: gymnasium charges 0.1 · 25 per joint,
    the clipped cost 0.1 · 1; within the range the two agree, and the physics is the same."""
    rng = np.random.default_rng(0)
    inside = rng.uniform(-0.9, 0.9, (4, 2, 6))
    outside = np.full((4, 2, 6), 5.0) * np.sign(rng.normal(size=(4, 2, 6)))
    gym_cost, clipped = MujocoEpisodes("HalfCheetah"), MujocoEpisodes(
        "HalfCheetah", control_cost="clipped")
    np.testing.assert_array_equal(_steps(gym_cost, inside), _steps(clipped, inside))
    np.testing.assert_allclose(_steps(gym_cost, outside), -0.1 * 25 * 6)
    np.testing.assert_allclose(_steps(clipped, outside), -0.1 * 6)
    np.testing.assert_array_equal(gym_cost.sim.qpos[:2], clipped.sim.qpos[:2])


def test_the_unclipped_default_is_gymnasiums_reward() -> None:
    env = gym.make("HalfCheetah-v5").unwrapped
    env.reset(seed=11)
    ours = MujocoEpisodes("HalfCheetah")
    ours.reset(np.array([11]))
    action = np.linspace(-3, 3, 6)
    _, reward, *_ = env.step(action)
    assert ours.step_reward(np.arange(1), action[None]).reward[0] == pytest.approx(reward,
                                                                                    abs=1e-9)


def test_walker2d_model_v2_is_gyms_walker_with_the_right_foot_at_0_9() -> None:
    v5, v2 = MujocoEpisodes("Walker2d"), MujocoEpisodes("Walker2d", model="v2")
    foot = "foot_geom"
    friction = {name: e.model.geom(foot).friction[0] for name, e in (("v5", v5), ("v2", v2))}
    assert friction == {"v5": 1.9, "v2": pytest.approx(0.9)}
    assert v5.model.geom("foot_left_geom").friction[0] == v2.model.geom(
        "foot_left_geom").friction[0] == pytest.approx(1.9)
    # the v2 asset is the one gymnasium's Walker2d-v4 simulates: the same step
    env = gym.make("Walker2d-v4").unwrapped
    obs, _ = env.reset(seed=4)
    np.testing.assert_allclose(v2.reset(np.array([4]))[0], obs, atol=1e-12)
    action = np.array([0.5, -0.4, 0.3, -0.2, 0.6, -0.7])
    obs, *_ = env.step(action)
    v2.step_reward(np.arange(1), action[None])
    np.testing.assert_allclose(v2.env.observe(v2.sim, np.arange(1))[0], obs, atol=1e-9)


@pytest.mark.parametrize(("name", "option", "value"), [
    ("HalfCheetah", "control_cost", "clip"), ("Walker2d", "model", "v4")])
def test_bad_values_name_the_value_and_the_valid_ones(name, option, value) -> None:
    with pytest.raises(ValueError, match=rf"{option}={value!r}; valid values"):
        es_tasks.make(f"mujoco/{name}", **{option: value})
