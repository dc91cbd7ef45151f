"""stable-baselines3's PPO on an es_tasks env, driven one update (rollout + training) at a time.

:class:`PPOTrainer` builds the vectorised env (``n_envs`` copies of
:class:`es_tasks.gym_env.TaskEnv`, in subprocesses or in-process), wraps it as baselines did
(episode monitor, then ``VecNormalize`` where the options normalise), and makes SB3's ``PPO``
with the options of :mod:`es_optimizer.ppo.options`: separate policy and value networks, or
ppo2's shared trunk (:class:`TanhTrunk`). :meth:`PPOTrainer.update` runs exactly one iteration of
SB3's own ``OnPolicyAlgorithm.learn`` loop (collect a rollout, set the schedule's progress,
train), so that the run can evaluate and publish between updates.

:func:`mean_policy_genome` turns SB3's policy into the project's policy format: the Gaussian's
mean is ``action_net(hidden(obs))`` with ``hidden`` a tanh MLP (the policy's own or the
shared trunk), which is exactly an
es_tasks feed-forward spec with linear outputs (``options.policy_spec``); the genome is its
layers flattened as es_tasks lays them out (``W[in, out]`` row-major, then the biases). The
observation normaliser is ``VecNormalize``'s running statistics, frozen:
``clip((o − mean) / sqrt(var + ε), ±5)`` is es_tasks' ``Normaliser(mean, sqrt(var + ε), 5)``.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor, VecNormalize
from torch import nn

from es_optimizer.ppo.options import CLIP_OBS, PPOOptions
from es_tasks.base import GENOME_DTYPE, Normaliser
from es_tasks.gym_env import make_env

EPSILON = 1e-8  # VecNormalize's (and baselines' RunningMeanStd) epsilon


class _Schedule:
    """baselines' ``lr=lambda f: 3e-4 * f`` (``linear``) or a constant rate; a class rather
    than a lambda so that the model stays picklable."""

    def __init__(self, value: float, linear: bool) -> None:
        self.value, self.linear = value, linear

    def __call__(self, progress_remaining: float) -> float:
        return self.value * progress_remaining if self.linear else self.value


class _Episodes(BaseCallback):
    """Collects the training episodes that end during a rollout (VecMonitor's records)."""

    def __init__(self) -> None:
        super().__init__()
        self.finished: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            if "episode" in info:
                self.finished.append(info["episode"])
        return True


@dataclass(frozen=True)
class Update:
    """What one PPO update produced."""

    index: int  # 0-based update number
    steps_used: int  # env steps trained on so far (SB3's num_timesteps)
    genome: np.ndarray  # float32: the mean policy after the update
    normaliser: Normaliser | None  # the observation statistics it was trained with
    episode_returns: np.ndarray  # [m] raw returns of the training episodes that ended
    episode_steps: np.ndarray  # [m]
    episode_behaviour: np.ndarray  # [m, b] their behaviour measures
    action_std_mean: float  # mean std of the Gaussian policy (its exploration)
    seconds: float
    losses: dict[str, float] = field(default_factory=dict)


class TanhTrunk(BaseFeaturesExtractor):
    """The hidden layers ppo2's policy and value heads share (``value_network=None``): a tanh
    MLP as SB3's features extractor, shared by both heads, the heads then linear."""

    def __init__(self, observation_space: Any, hidden: list[int]) -> None:
        super().__init__(observation_space, features_dim=int(hidden[-1]))
        layers: list[nn.Module] = [nn.Flatten()]
        width = int(np.prod(observation_space.shape))
        for units in hidden:
            layers += [nn.Linear(width, int(units)), nn.Tanh()]
            width = int(units)
        self.net = nn.Sequential(*layers)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.net(observations)


def _hidden_modules(policy: Any) -> list[nn.Module]:
    """The modules between the observation and the action head: the shared trunk's, or the
    policy's own MLP."""
    if isinstance(policy.features_extractor, TanhTrunk):
        return [m for m in policy.features_extractor.net if not isinstance(m, nn.Flatten)]
    return list(policy.mlp_extractor.policy_net)


def policy_kwargs(options: PPOOptions) -> dict[str, Any]:
    """SB3's ``MlpPolicy`` arguments for ``options``: separate tanh MLPs for the policy and the
    value, or one :class:`TanhTrunk` under two linear heads (``shared_trunk``)."""
    common = {"activation_fn": nn.Tanh, "ortho_init": options.ortho_init,
              "log_std_init": options.log_std_init}
    if options.shared_trunk:
        return {**common, "net_arch": {"pi": [], "vf": []}, "share_features_extractor": True,
                "features_extractor_class": TanhTrunk,
                "features_extractor_kwargs": {"hidden": list(options.net_arch)}}
    return {**common, "net_arch": {"pi": list(options.net_arch), "vf": list(options.net_arch)}}


def mean_policy_genome(policy: Any) -> np.ndarray:
    """The flat es_tasks genome of SB3 ``policy``'s mean action (tanh MLP + linear output)."""
    modules = _hidden_modules(policy)
    layers = [m for m in modules if isinstance(m, nn.Linear)]
    acts = [m for m in modules if not isinstance(m, nn.Linear)]
    if not all(isinstance(a, nn.Tanh) for a in acts) or len(acts) != len(layers):
        raise ValueError("the PPO policy network must be a tanh MLP to be an es_tasks policy")
    parts = []
    for layer in [*layers, policy.action_net]:
        weight = layer.weight.detach().cpu().numpy().astype(np.float64)
        parts += [weight.T.ravel(), layer.bias.detach().cpu().numpy().astype(np.float64)]
    return np.concatenate(parts).astype(GENOME_DTYPE)


def frozen_normaliser(venv: VecNormalize | None) -> Normaliser | None:
    """``venv``'s observation statistics as an es_tasks normaliser (None: not normalised)."""
    if venv is None or not venv.norm_obs:
        return None
    rms = venv.obs_rms
    return Normaliser(np.array(rms.mean, dtype=np.float64),
                      np.sqrt(np.array(rms.var, dtype=np.float64) + venv.epsilon),
                      float(venv.clip_obs))


class PPOTrainer:
    """PPO on ``task`` (an es_tasks name) with ``task_options`` and ``options``.

    ``normalise`` switches the observation normalisation (the run's ``normalise``),
    ``max_steps`` is the episodes' length limit, ``seed`` seeds torch, numpy and the envs
    (env i starts with episode seed ``seed + i``, later ones drawn from its ``np_random``).
    ``env_factory`` replaces the es_tasks env (the benchmark's reference env).
    """

    def __init__(self, task: str, task_options: dict[str, Any], options: PPOOptions, *,
                 seed: int, max_steps: int, normalise: bool, total_steps: int,
                 behaviour_names: tuple[str, ...],
                 env_factory: Callable[[], Any] | None = None) -> None:
        torch.set_num_threads(options.torch_threads)
        self.options, self.total_steps = options, int(total_steps)
        self.behaviour_names = tuple(behaviour_names)
        factory = env_factory or functools.partial(make_env, task, max_steps, **task_options)
        fns = [factory] * options.n_envs
        base = (SubprocVecEnv(fns) if options.vec_env == "subproc" and options.n_envs > 1
                else DummyVecEnv(fns))
        venv: Any = VecMonitor(base, info_keywords=self.behaviour_names)
        self.normalising: VecNormalize | None = None
        if normalise or options.normalize_reward:
            venv = VecNormalize(venv, norm_obs=normalise, norm_reward=options.normalize_reward,
                                clip_obs=CLIP_OBS, clip_reward=options.clip_reward,
                                gamma=options.gamma, epsilon=EPSILON)
            self.normalising = venv
        self.venv = venv
        self.model = PPO(
            "MlpPolicy", venv,
            learning_rate=_Schedule(options.learning_rate, options.lr_schedule == "linear"),
            n_steps=options.steps_per_env, batch_size=options.batch_size,
            n_epochs=options.n_epochs, gamma=options.gamma, gae_lambda=options.gae_lambda,
            clip_range=options.clip_range, clip_range_vf=options.clip_range_vf,
            normalize_advantage=True, ent_coef=options.ent_coef, vf_coef=options.vf_coef,
            max_grad_norm=options.max_grad_norm,
            policy_kwargs=policy_kwargs(options),
            seed=int(seed), device="cpu", verbose=0)
        self._episodes = _Episodes()
        self._total, self._callback = self.model._setup_learn(self.total_steps, self._episodes)
        self._callback.on_training_start(locals(), globals())
        self.updates = 0

    @property
    def steps_used(self) -> int:
        return int(self.model.num_timesteps)

    def genome(self) -> np.ndarray:
        return mean_policy_genome(self.model.policy)

    def normaliser(self) -> Normaliser | None:
        return frozen_normaliser(self.normalising)

    def update(self) -> Update:
        """One iteration of SB3's learn loop: a rollout of ``n_steps``, then the training."""
        t0 = time.monotonic()
        model = self.model
        self._episodes.finished = []
        # baselines' schedule: update u of U trains at lr · (1 − (u − 1) / U), the fraction left
        # *before* its rollout (SB3's learn() takes it after, ending at 0)
        before = model.num_timesteps
        if not model.collect_rollouts(model.env, self._callback, model.rollout_buffer,
                                      n_rollout_steps=model.n_steps):
            raise RuntimeError("PPO rollout stopped early")
        model._update_current_progress_remaining(before, self._total)
        model.train()
        episodes = self._episodes.finished
        values = model.logger.name_to_value
        losses = {key.split("/", 1)[1]: float(values[key]) for key in
                  ("train/policy_gradient_loss", "train/value_loss", "train/approx_kl",
                   "train/clip_fraction", "train/entropy_loss") if key in values}
        index, self.updates = self.updates, self.updates + 1
        return Update(
            index=index, steps_used=self.steps_used, genome=self.genome(),
            normaliser=self.normaliser(),
            episode_returns=np.array([e["r"] for e in episodes], dtype=np.float64),
            episode_steps=np.array([e["l"] for e in episodes], dtype=np.int64),
            episode_behaviour=np.array([[e[name] for name in self.behaviour_names]
                                        for e in episodes],
                                       dtype=np.float64).reshape(len(episodes),
                                                                 len(self.behaviour_names)),
            action_std_mean=float(torch.exp(model.policy.log_std.detach()).mean()),
            seconds=time.monotonic() - t0, losses=losses)

    def close(self) -> None:
        """Stop the env processes."""
        self._callback.on_training_end()
        self.venv.close()
