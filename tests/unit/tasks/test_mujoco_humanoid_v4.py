"""``mujoco/Humanoid`` with ``observation="v4"`` / ``reward="v4"`` against gymnasium's Humanoid-v4.

The paper's Humanoid policy has 376 inputs (gym's Humanoid-v2 observation, which gymnasium's v4
keeps); v5 observes 348. With ``observation="v4"`` the paper's 2 × 256 policy has the paper's
166,673 parameters, and every observation equals gymnasium's ``Humanoid-v4`` one from the same
seed and actions; ``reward="v4"`` gives v4's reward. Each option also combines with the other's
v5 default. Seeds and actions are the v5 equivalence test's (``test_mujoco_tasks``).
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from test_mujoco_reward_terms import side_by_side
from test_mujoco_tasks import TOL, gym_env

import es_tasks
from es_tasks import EvalConditions
from es_tasks.locomotion_settings import settings_for
from es_tasks.mujoco.assets import mujoco_warnings_to_python
from es_tasks.mujoco.episodes import MujocoEpisodes
from es_tasks.policies import initial_genome, num_params

SEEDS = np.array([3, 11, 3])
SCALES = np.array([0.2, 1.3, 0.05])
# gymnasium v4's info keys for our (v5-named) reward terms
V4_KEYS = {"reward_survive": "reward_alive", "reward_forward": "reward_linvel",
           "reward_ctrl": "reward_quadctrl"}  # fmt: skip
# the entries of the 376-value observation that v5 leaves out: the world body's cinert (10),
# cvel (6) and cfrc_ext (6), and qfrc_actuator of the free joint's 6 dofs
V4_ONLY = np.r_[45:55, 185:191, 269:275, 292:298]
CFRC_EXT = slice(292, 376)


def gym_humanoid(version: str) -> gymnasium.Env:
    """Gymnasium's ``Humanoid-<version>`` without wrappers (v4's deprecation notice muted)."""
    if version == "v5":
        return gym_env("Humanoid")
    with mujoco_warnings_to_python(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gymnasium.make(f"Humanoid-{version}").unwrapped


def test_v4_observation_gives_the_papers_parameter_count() -> None:
    """376 inputs → 256 → 256 → 17 with biases: 166,673 parameters (v5's 348: 159,505)."""
    spec = settings_for("mujoco/Humanoid")["policy"]
    assert spec["hidden"] == [256, 256]
    task = es_tasks.make("mujoco/Humanoid", observation="v4")
    assert (task.obs_dim, task.act_dim) == (376, 17)
    assert task.settings["policy"] == spec
    assert num_params(spec, task.obs_dim, task.act_dim) == 166_673
    default = es_tasks.make("mujoco/Humanoid")
    assert (default.obs_dim, default.act_dim) == (348, 17)
    assert num_params(spec, default.obs_dim, default.act_dim) == 159_505
    assert gym_humanoid("v4").observation_space.shape == (376,)


def test_v4_matches_gymnasium_humanoid_v4_step_by_step() -> None:
    """Observation, reward, termination and terms of v4 on every step of three episodes.

    The contact forces are compared once the feet touch the floor (they are computed, not the
    zeros of gym's v2 on MuJoCo 2.0), and the terminating step keeps v4's survival bonus.
    """
    ours = MujocoEpisodes("Humanoid", observation="v4", reward="v4")
    assert ours.obs_dim == 376
    refs = [gym_humanoid("v4") for _ in SEEDS]
    contact_steps = terminations = 0
    for live, terminated, terms, ref_steps in side_by_side(ours, refs, SEEDS, SCALES, 1000):
        assert list(terms) == list(V4_KEYS)
        for i, (ref_obs, _, _, info) in enumerate(ref_steps):
            for key, ref_key in V4_KEYS.items():
                assert terms[key][i] == pytest.approx(float(info[ref_key]), rel=0, abs=TOL)
            assert not ref_obs[V4_ONLY].any()  # the entries v5 dropped are always 0
            contact_steps += int(np.abs(ref_obs[CFRC_EXT]).max() > 1.0)
        np.testing.assert_array_equal(terms["reward_survive"], 5.0)  # falling step included
        terminations += int(terminated.sum())
        assert len(live) == len(ref_steps)
    assert terminations > 0 and contact_steps > 0


@pytest.mark.parametrize(("observation", "reward"), [("v4", "v5"), ("v5", "v4")])
def test_each_option_combines_with_the_other_default(observation: str, reward: str) -> None:
    """Observation from gymnasium's ``Humanoid-<observation>``, reward and termination from
    ``Humanoid-<reward>``, both stepped with our actions from the same seed."""
    ours = MujocoEpisodes("Humanoid", observation=observation, reward=reward)
    obs_refs = [gym_humanoid(observation) for _ in SEEDS]
    reward_refs = [gym_humanoid(reward) for _ in SEEDS]
    obs = ours.reset(SEEDS)
    for row, seed in enumerate(SEEDS.tolist()):
        np.testing.assert_allclose(obs[row], obs_refs[row].reset(seed=seed)[0], rtol=0, atol=TOL)
        reward_refs[row].reset(seed=seed)
    rng = np.random.default_rng(0)
    live, terminations = np.arange(len(SEEDS)), 0
    for _ in range(1000):
        actions = rng.uniform(
            -ours.action_high * SCALES[live, None], ours.action_high * SCALES[live, None]
        )
        step_reward, terminated = ours.step(live, actions)
        obs = ours.observe(live)
        for i, row in enumerate(live.tolist()):
            ref_obs = obs_refs[row].step(actions[i])[0]
            _, ref_reward, ref_terminated, _, _ = reward_refs[row].step(actions[i])
            np.testing.assert_allclose(obs[i], ref_obs, rtol=0, atol=TOL)
            assert step_reward[i] == pytest.approx(ref_reward, rel=0, abs=TOL)
            assert bool(terminated[i]) == ref_terminated
        terminations += int(terminated.sum())
        live = live[~terminated]
        if live.size == 0:
            break
    assert terminations > 0


def test_v5_observation_is_v4_without_the_zero_entries() -> None:
    """From the same states the two observations differ only by v4's always-zero entries."""
    v4, v5 = MujocoEpisodes("Humanoid", observation="v4"), MujocoEpisodes("Humanoid")
    seeds = np.array([1, 2])
    obs4, obs5 = v4.reset(seeds), v5.reset(seeds)
    rng = np.random.default_rng(4)
    rows = np.arange(len(seeds))
    touched = False
    for _ in range(40):
        np.testing.assert_array_equal(np.delete(obs4, V4_ONLY, axis=1), obs5)
        assert not obs4[:, V4_ONLY].any()
        touched |= bool(np.abs(obs4[:, CFRC_EXT]).max() > 1.0)
        actions = rng.uniform(-0.1, 0.1, (len(rows), v4.act_dim))
        r4, t4 = v4.step(rows, actions)
        r5, t5 = v5.step(rows, actions)
        np.testing.assert_array_equal(r4, r5)  # the same (v5) reward, bit for bit
        np.testing.assert_array_equal(t4, t5)
        if t4.any():
            break
        obs4, obs5 = v4.observe(rows), v5.observe(rows)
    assert touched  # contact forces were part of the comparison


def test_evaluate_runs_the_papers_policy_on_376_inputs() -> None:
    """A batch evaluation with the Table 4 policy and the v4 observation (statistics of 376)."""
    task = es_tasks.make("mujoco/Humanoid", observation="v4", reward="v4")
    spec = task.settings["policy"]
    genome = initial_genome(spec, task.obs_dim, task.act_dim, np.random.default_rng(0))
    assert genome.size == 166_673
    result = task.evaluate(
        np.stack([genome, genome]), spec,
        EvalConditions(episode_seeds=np.array([5]), noise_keys=np.array([1, 2]), max_steps=15,
                       obs_sample_probability=1.0),
    )  # fmt: skip
    assert result.obs_sum.shape[-1] == 376 and (result.obs_count > 0).all()
    assert (result.episode_steps > 0).all()


@pytest.mark.parametrize("value", ["v3", "V4", "v2", "", 4, None])
@pytest.mark.parametrize("option", ["observation", "reward"])
def test_bad_option_values_name_the_value_and_the_valid_ones(option: str, value) -> None:
    with pytest.raises(ValueError, match=rf"{option}={value!r}.*'v5', 'v4'"):
        es_tasks.make("mujoco/Humanoid", **{option: value})


@pytest.mark.parametrize(
    "name", ["Swimmer", "Hopper", "HalfCheetah", "Walker2d", "Ant", "Humanoid"]
)
def test_unknown_options_are_rejected_by_name(name: str) -> None:
    valid = {"Humanoid": "control_cost, observation, reward",
             "Walker2d": "control_cost, model"}.get(name, "control_cost")
    bad = "obs" if name == "Humanoid" else "observation"
    with pytest.raises(
        ValueError, match=rf"mujoco/{name} has no option '{bad}'; valid options: {valid}"
    ):
        es_tasks.make(f"mujoco/{name}", **{bad: "v4"})
