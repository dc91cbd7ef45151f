"""PPO (es_optimizer.ppo): options, run configuration, and stable-baselines3's policy as an
es_tasks genome. torch runs on one thread here (the learner's ``torch_threads``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from es_optimizer.ppo.options import DEFAULTS, paper_defaults, policy_spec, resolve_options
from es_optimizer.ppo.run import PPORun, train_here
from es_optimizer.run.config import PARAMETERS, ConfigError, configure
from es_tasks.normaliser import normalise
from es_tasks.policies import make_policy, num_params

torch.set_num_threads(1)


def _values(**given):
    values = {p.name: p.default for p in PARAMETERS}
    values.update(given)
    return values


def _config(total_steps=512, options="{n_envs: 2, n_steps: 256, vec_env: dummy}",
            protocol="standard", **given):
    return configure(_values(task="pybullet/Hopper", algorithm="ppo", protocol=protocol,
                             task_options="{reward: rl}", total_steps=total_steps,
                             algorithm_options=options, **given))


def test_defaults_are_baselines_mujoco_settings() -> None:
    o = resolve_options({})
    assert (o.n_steps, o.batch_size, o.n_epochs, o.gamma, o.gae_lambda) == (2048, 64, 10, 0.99,
                                                                           0.95)
    assert (o.learning_rate, o.lr_schedule, o.clip_range, o.clip_range_vf) == (3e-4, "linear",
                                                                              0.2, 0.2)
    assert (o.ent_coef, o.vf_coef, o.max_grad_norm, o.log_std_init) == (0.0, 0.5, 0.5, 0.0)
    assert o.net_arch == [64, 64] and o.normalize_reward and o.ortho_init
    assert o.steps_per_env * o.n_envs == 2048
    assert set(DEFAULTS) == set(o.as_dict())


@pytest.mark.parametrize(("options", "message"), [
    ({"n_envs": 3}, "multiple of n_envs"),
    ({"batch_size": 100}, "must divide n_steps"),
    ({"vec_env": "ray"}, "vec_env must be one of"),
    ({"stepsize": 0.1}, "unknown PPO option"),
    ({"net_arch": [64, 0]}, "positive ints"),
])
def test_bad_options_are_refused(options, message) -> None:
    with pytest.raises(ValueError, match=message):
        resolve_options(options)


def test_the_paper_protocol_runs_what_baselines_ran_for_the_env_type() -> None:
    """PyBullet: ppo2.learn's own defaults (baselines has none for its env type), the value
    head on the policy's trunk, no VecNormalize; MuJoCo: the mujoco() defaults with
    VecNormalize; both one env and the run's own hidden layers, as the authors' script
    passed them (--num_hidden/--num_layers from the problem's configuration)."""
    bullet, _ = _config(options="{}", protocol="paper", policy="{hidden: [64]}")
    o = bullet.algorithm_options
    assert (o["n_envs"], o["n_steps"], o["batch_size"], o["n_epochs"]) == (1, 2048, 512, 4)
    assert (o["learning_rate"], o["lr_schedule"], o["clip_range_vf"]) == (3e-4, "constant", 0.2)
    assert o["shared_trunk"] and not o["normalize_obs"] and not o["normalize_reward"]
    assert o["net_arch"] == [64] and bullet.policy["hidden"] == [64] and not bullet.normalise
    assert o["vf_coef"] == 0.25  # ppo2's 0.5 × the ½ in its value loss
    mujoco, _ = configure(_values(task="mujoco/Hopper", algorithm="ppo", protocol="paper"))
    m = mujoco.algorithm_options
    assert (m["n_envs"], m["batch_size"], m["n_epochs"], m["lr_schedule"]) == (1, 64, 10,
                                                                               "linear")
    assert not m["shared_trunk"] and m["normalize_obs"] and m["normalize_reward"]
    assert m["net_arch"] == [50] and mujoco.normalise
    standard, _ = _config(options="{}")
    assert standard.algorithm_options == {**{k: v for k, (v, _) in DEFAULTS.items()},
                                          "normalize_obs": True}
    # an option given explicitly wins over either protocol
    given, _ = _config(options="{n_epochs: 7, normalize_obs: true}", protocol="paper")
    assert given.algorithm_options["n_epochs"] == 7 and given.normalise
    assert paper_defaults("pybullet", [50])["net_arch"] == [50]


def test_a_ppo_run_configuration() -> None:
    config, _ = _config(policy="{hidden: [50]}")
    assert config.policy == policy_spec(resolve_options({}))  # PPO's network, not the ES one
    assert config.algorithm_options["n_envs"] == 2 and config.algorithm_options["n_steps"] == 256
    assert config.post_eval_episodes == 3 and not config.evaluate_centre
    mujoco, _ = configure(_values(task="mujoco/Hopper", algorithm="ppo"))
    assert mujoco.post_eval_episodes == 3  # the paper protocol's 0 would leave no selection
    with pytest.raises(ConfigError, match="'cartpole' task"):
        configure(_values(task="cartpole/LongDoublePole", algorithm="ppo"))
    with pytest.raises(ConfigError, match="post_eval_episodes must be >= 1"):
        configure(_values(task="mujoco/Hopper", algorithm="ppo", post_eval_episodes=0))
    with pytest.raises(ConfigError, match="cannot resume"):
        _config(resume=True)
    with pytest.raises(ConfigError, match="unknown PPO option"):
        _config(options="{popsize: 3}")


def test_the_genome_is_the_mean_action_and_the_run_is_seeded() -> None:
    config, task = _config()
    run = PPORun(config, task)
    try:
        update = run.update()
        assert update.steps_used == 256 and run.steps_used == 256
        assert update.genome.size == num_params(config.policy, task.obs_dim, task.act_dim)
        obs = np.random.default_rng(0).normal(0, 2, (16, task.obs_dim))
        x = normalise(obs, update.normaliser)
        assert update.normaliser.clip == 5.0
        with torch.no_grad():
            tensor = torch.as_tensor(x, dtype=torch.float32)
            mean = run.trainer.model.policy.get_distribution(tensor).distribution.mean.numpy()
        ours = make_policy(config.policy, task.obs_dim, task.act_dim, update.genome[None]).act(
            x[None])[0]
        np.testing.assert_allclose(ours, mean, atol=1e-5)
        # VecNormalize's statistics, frozen: clip((o - mean) / sqrt(var + eps), ±5)
        rms = run.trainer.normalising.obs_rms
        np.testing.assert_allclose(
            x, np.clip((obs - rms.mean) / np.sqrt(rms.var + 1e-8), -5, 5), rtol=1e-12)
        # baselines' schedule: the first update at the full rate, the second at half of it
        lr = run.trainer.model.policy.optimizer.param_groups[0]["lr"]
        assert lr == pytest.approx(3e-4)
        run.update()
        assert run.trainer.model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1.5e-4)
    finally:
        run.close()
    # the same seed gives the same run; in-process envs give it up to rounding (SB3's
    # DummyVecEnv keeps rewards as float32, SubprocVecEnv as float64)
    runs = [[(row.post_eval_fitness, row.fitness_mean, update.genome.copy())
             for row, update in train_here(*_config(options=f"{{n_envs: 2, n_steps: 256, "
                                                            f"vec_env: {vec_env}}}"))]
            for vec_env in ("subproc", "subproc", "dummy")]
    assert len(runs[0]) == 2
    for a, b, c in zip(*runs, strict=True):
        assert a[:2] == b[:2]
        np.testing.assert_array_equal(a[2], b[2])
        np.testing.assert_allclose(a[:2], c[:2], rtol=1e-5)
        np.testing.assert_allclose(a[2], c[2], atol=1e-5)


def test_the_shared_trunk_policy_is_the_same_genome_format() -> None:
    """Under the paper protocol the value head sits on the policy's trunk: the mean action is
    still action_net(tanh MLP(obs)), read from the shared features extractor."""
    config, task = _config(options="{n_steps: 256, batch_size: 64}", protocol="paper")
    run = PPORun(config, task)
    try:
        update = run.update()
        assert update.normaliser is None
        policy = run.trainer.model.policy
        assert policy.share_features_extractor and policy.mlp_extractor.latent_dim_vf == 50
        obs = np.random.default_rng(1).normal(0, 2, (8, task.obs_dim))
        with torch.no_grad():
            mean = policy.get_distribution(
                torch.as_tensor(obs, dtype=torch.float32)).distribution.mean.numpy()
        ours = make_policy(config.policy, task.obs_dim, task.act_dim, update.genome[None]).act(
            obs[None])[0]
        np.testing.assert_allclose(ours, mean, atol=1e-5)
    finally:
        run.close()


def test_train_here_post_evaluates_on_the_es_runs_episodes() -> None:
    config, task = _config(total_steps=256, options="{n_envs: 1, n_steps: 256}")
    (row, update), = list(train_here(config, task))
    from es_optimizer.run.post_eval import post_eval_conditions

    batch = task.evaluate(update.genome[None], config.policy,
                          post_eval_conditions(config, 0, update.normaliser))
    assert row.post_eval_fitness == batch.fitness[0]
    assert row.algorithm == "ppo" and row.steps_used == 256 and row.generation == 0
    assert row.sigma_mean == pytest.approx(1.0, abs=0.05)  # exp(log_std), started at exp(0)


@pytest.mark.slow
def test_ppo_learns_hopper_with_the_rl_reward() -> None:
    """pybullet/Hopper, reward rl, baselines' settings (2 envs in subprocesses), 40,960 steps
    (20 updates): the best held-out reward of the mean policy exceeds its first update's by
    at least 30 (measured: 35.9 after the first update, 83.8 at best; the run is seeded)."""
    config, task = _config(total_steps=40_960, options="{n_envs: 2}")
    rows = [row for row, _ in train_here(config, task)]
    first, best = rows[0].post_eval_fitness, max(r.post_eval_fitness for r in rows)
    assert len(rows) == 20
    assert best > first + 30.0, [round(r.post_eval_fitness, 1) for r in rows]
