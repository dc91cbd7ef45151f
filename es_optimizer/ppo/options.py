"""PPO's options: OpenAI baselines' ``ppo2`` settings, as stable-baselines3 arguments.

The paper's PPO baseline is the authors' reinforcement script calling baselines'
``run --alg=ppo2 --network=mlp`` with the hidden layers of the problem's configuration file.
What ppo2 then does depends on the type baselines gives the env: MuJoCo envs get
``ppo2/defaults.py:mujoco()`` and ``VecNormalize``; the PyBullet envs (entry point
``pybullet_envs.gym_locomotion_envs``) get no defaults function, so ``ppo2.learn``'s own
keyword defaults, no normalisation, and the value head on the policy's trunk. So:

- ``protocol: paper`` (:func:`paper_defaults`) is what that command ran for the run's task
  family: the plain ppo2 defaults on PyBullet, the MuJoCo defaults on MuJoCo, one env, the
  run's own ``policy`` hidden layers as the network;
- ``protocol: standard`` (:data:`DEFAULTS`) is the textbook PPO setting every PPO library
  documents: baselines' MuJoCo defaults, two 64-unit layers, separate policy and value nets,
  normalised observations and returns, four envs.

Each option is named as stable-baselines3's argument; ``algorithm_options`` overrides any of
them (docs/ppo.md has both tables and the differences that remain between the libraries).

Only the feed-forward locomotion families train with PPO: the double pole and the swarm run
recurrent networks, which stable-baselines3's PPO does not train.
"""

from __future__ import annotations

import dataclasses
from typing import Any

ALGORITHM = "ppo"
FAMILIES = ("mujoco", "pybullet")
#: The project's observation normaliser clips at ±5 (a Policy message carries no clip).
CLIP_OBS = 5.0

#: option -> (default, what it is in baselines / why)
DEFAULTS: dict[str, tuple[Any, str]] = {
    "n_steps": (2048, "nsteps=2048 env steps per update, summed over the n_envs envs"),
    "n_envs": (4, "vectorised envs (baselines' MuJoCo runs used 1); steps per env = "
                  "n_steps / n_envs; results depend on it, not on vec_env"),
    "vec_env": ("subproc", "subproc: one process per env (across cores) | dummy: in-process"),
    "batch_size": (64, "nminibatches=32: 2048 / 32 = 64 samples per minibatch"),
    "n_epochs": (10, "noptepochs=10"),
    "learning_rate": (3e-4, "lr=3e-4 ..."),
    "lr_schedule": ("linear", "... × the fraction of the budget left (lambda f: 3e-4 * f)"),
    "gamma": (0.99, "gamma=0.99"),
    "gae_lambda": (0.95, "lam=0.95"),
    "clip_range": (0.2, "cliprange=0.2"),
    "clip_range_vf": (0.2, "ppo2 clips the value update with the same cliprange"),
    "ent_coef": (0.0, "ent_coef=0.0"),
    "vf_coef": (0.5, "vf_coef=0.5"),
    "max_grad_norm": (0.5, "max_grad_norm=0.5"),
    "net_arch": ([64, 64], "mlp: num_layers=2, num_hidden=64, tanh"),
    "shared_trunk": (False, "value_network='copy': a separate value net of the same shape "
                            "(true: the value head on the policy's hidden layers, ppo2's "
                            "value_network=None)"),
    "log_std_init": (0.0, "DiagGaussian: a state-independent log-std learnt with the weights, "
                          "initialised to 0"),
    "ortho_init": (True, "orthogonal init: gain sqrt(2) hidden, 0.01 policy out, 1 value out"),
    "normalize_obs": (None, "run.py: VecNormalize(ob=True) (unset: the run's normalise)"),
    "normalize_reward": (True, "run.py: VecNormalize(ret=True), returns scaled by their std"),
    "clip_reward": (10.0, "VecNormalize cliprew=10"),
    "torch_threads": (1, "torch intra-op threads of the learner (not in baselines: keeps a "
                         "small machine's cores for the envs and evaluators)"),
    "eval_interval": (1, "held-out evaluation of the mean policy every this many updates"),
}
_CHOICES = {"vec_env": ("subproc", "dummy"), "lr_schedule": ("linear", "constant")}

#: What ``ppo2.learn``'s own keyword defaults change against :data:`DEFAULTS` (the PyBullet
#: runs of the paper: baselines has no defaults function for their env type).
PPO2_LEARN_DEFAULTS: dict[str, Any] = {
    "batch_size": 512,  # nminibatches=4: 2048 / 4
    "n_epochs": 4,  # noptepochs=4
    "lr_schedule": "constant",  # lr=3e-4
    "shared_trunk": True,  # build_policy(value_network=None): vf_latent = policy_latent
    "normalize_obs": False,  # run.py wraps VecNormalize only for env type 'mujoco'
    "normalize_reward": False,
}
#: ppo2's value loss is ``0.5 · mean(max(sq, sq_clipped))`` times ``vf_coef=0.5``; SB3's is
#: ``mean(sq_clipped)`` times ``vf_coef``: 0.25 gives the same weight on the squared error.
PPO2_VF_COEF = 0.25


def paper_defaults(family: str, hidden: list[int]) -> dict[str, Any]:
    """The options of the authors' ``baselines.run --alg=ppo2`` for a ``family`` task whose
    configuration has ``hidden`` layers (the ES ``policy``'s): :data:`DEFAULTS` changed where
    baselines' path for that env type differs, one env (``--num_env`` unset)."""
    values = {name: default for name, (default, _) in DEFAULTS.items()}
    values.update(n_envs=1, net_arch=list(hidden), vf_coef=PPO2_VF_COEF)
    if family != "mujoco":
        values.update(PPO2_LEARN_DEFAULTS)
    return values


@dataclasses.dataclass(frozen=True)
class PPOOptions:
    """Every PPO option, resolved and checked (see :data:`DEFAULTS`)."""

    n_steps: int
    n_envs: int
    vec_env: str
    batch_size: int
    n_epochs: int
    learning_rate: float
    lr_schedule: str
    gamma: float
    gae_lambda: float
    clip_range: float
    clip_range_vf: float | None
    ent_coef: float
    vf_coef: float
    max_grad_norm: float
    net_arch: list[int]
    log_std_init: float
    ortho_init: bool
    shared_trunk: bool
    normalize_obs: bool | None
    normalize_reward: bool
    clip_reward: float
    torch_threads: int
    eval_interval: int

    @property
    def steps_per_env(self) -> int:
        return self.n_steps // self.n_envs

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def policy_spec(options: PPOOptions) -> dict[str, Any]:
    """The es_tasks policy spec of PPO's mean action: the tanh MLP ``net_arch`` with linear
    outputs (the Gaussian's mean); the genome is that network flattened."""
    return {"type": "feedforward", "hidden": list(options.net_arch), "output": "linear",
            "bins": 10, "init": "normc"}


def resolve_options(given: dict[str, Any],
                    base: dict[str, Any] | None = None) -> PPOOptions:
    """``given`` (a run's ``algorithm_options``) over ``base`` (default: :data:`DEFAULTS`);
    :class:`ValueError` names an unknown option or a bad value."""
    unknown = sorted(set(given) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown PPO option(s) {', '.join(unknown)}; valid: "
                         f"{', '.join(sorted(DEFAULTS))}")
    if base is None:
        base = {name: default for name, (default, _) in DEFAULTS.items()}
    values = {name: given.get(name, base[name]) for name in DEFAULTS}
    for name, choices in _CHOICES.items():
        if values[name] not in choices:
            raise ValueError(f"PPO option {name} must be one of {choices}, got {values[name]!r}")
    try:
        for name in ("n_steps", "n_envs", "batch_size", "n_epochs", "torch_threads",
                     "eval_interval"):
            values[name] = int(values[name])
            if values[name] < 1:
                raise ValueError(f"PPO option {name} must be >= 1, got {values[name]}")
        for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef",
                     "max_grad_norm", "log_std_init", "clip_reward"):
            values[name] = float(values[name])
        if values["clip_range_vf"] is not None:
            values["clip_range_vf"] = float(values["clip_range_vf"])
        arch = values["net_arch"]
        arch = [arch] if isinstance(arch, int) else list(arch)
        if not arch or not all(isinstance(h, int) and h > 0 for h in arch):
            raise ValueError(f"PPO option net_arch must be positive ints, got {arch!r}")
        values["net_arch"] = arch
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from exc
    if values["n_steps"] % values["n_envs"]:
        raise ValueError(f"PPO option n_steps ({values['n_steps']}) must be a multiple of "
                         f"n_envs ({values['n_envs']})")
    if values["n_steps"] < 2 or values["n_steps"] % values["batch_size"]:
        raise ValueError(f"PPO option batch_size ({values['batch_size']}) must divide n_steps "
                         f"({values['n_steps']})")
    for name in ("ortho_init", "shared_trunk", "normalize_reward"):
        values[name] = bool(values[name])
    if values["normalize_obs"] is not None:
        values["normalize_obs"] = bool(values["normalize_obs"])
    return PPOOptions(**values)


def configure_run(config: Any, values: dict[str, Any]) -> None:
    """Make the resolved run ``config`` a PPO run (in place); :class:`ValueError` says why a
    run cannot be one. ``values`` are the parameters as given (to tell unset from set).

    - the options are resolved over the protocol's defaults (:func:`paper_defaults` or
      :data:`DEFAULTS`) and recorded in ``config.algorithm_options`` (``config.yaml`` shows
      every value used); ``config.normalise`` becomes the observation normalisation PPO runs
      with (``normalize_obs``, unset: the run's);
    - ``config.policy`` becomes PPO's mean network (:func:`policy_spec`; the ES ``policy``
      parameter does not apply, ``net_arch`` sets the network);
    - the held-out evaluation picks the best policy, so it cannot be switched off: where the
      protocol gives none (MuJoCo under ``paper``), it takes the standard protocol's 3;
    - the centre is not evaluated (there is no population), the held-out evaluation feeds
      no statistics (VecNormalize's are fed by training alone), and a PPO run does not resume.
    """
    from es_optimizer.run import protocol

    if config.family not in FAMILIES:
        raise ValueError(f"PPO trains feed-forward policies on the {' and '.join(FAMILIES)} "
                         f"tasks; {config.task} is a {config.family!r} task")
    base = (paper_defaults(config.family, list(config.policy["hidden"]))
            if config.protocol == "paper" else None)
    options = resolve_options(config.algorithm_options, base)
    if options.normalize_obs is None:
        options = dataclasses.replace(options, normalize_obs=bool(config.normalise))
    config.normalise = options.normalize_obs
    config.algorithm_options = options.as_dict()
    config.policy = policy_spec(options)
    if config.post_eval_episodes < 1:
        if values.get("post_eval_episodes") is not None:
            raise ValueError("post_eval_episodes must be >= 1 with algorithm ppo: its held-out "
                             "evaluation selects the run's best policy")
        config.post_eval_episodes = protocol.STANDARD_POST_EVAL_EPISODES
    config.evaluate_centre = False
    config.post_eval_feeds_normaliser = False  # PPO's statistics are VecNormalize's own
    if config.resume:
        raise ValueError("a PPO run cannot resume (its envs' states are not checkpointed); "
                         "start a new run_id")
