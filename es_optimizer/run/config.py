"""The parameters of a run and how they resolve against the task's Table-4 defaults.

The optimizer node declares exactly :data:`PARAMETERS`; a params file sets any of them. A
parameter left unset (default None) takes the task's setting from the paper's Table 4
(``task.settings``), so ``params/hopper.yaml`` only has to say what differs, and a shortened
demo only has to override ``total_steps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import yaml

import es_tasks
from es_optimizer.run import protocol
from es_optimizer.run.parameters import ParamSpec
from es_optimizer.run.records import make_run_id
from es_tasks import task_for

PARAMETERS: list[ParamSpec] = [
    ParamSpec("task", "", "es_tasks registry name, e.g. pybullet/Ant (required)"),
    ParamSpec("protocol", "paper", "paper: the authors' code where it differs from the textbook "
              "| standard: the textbook (es_optimizer/run/protocol.py lists the differences)"),
    ParamSpec("task_options", "{}", "YAML mapping of task options, e.g. '{reward: es}'"),
    ParamSpec("algorithm", "openai_es", "openai_es | cma_es | xnes | snes | ppo "
              "(stable-baselines3; its options: es_optimizer/ppo/options.py)"),
    ParamSpec("algorithm_options", "{}", "YAML mapping of extra algorithm options "
              "(e.g. '{stepsize: 0.01, weight_decay: 0.0}')"),
    ParamSpec("seed", 1, "run seed: algorithm, episodes and noise all derive from it"),
    ParamSpec("popsize", None, "candidates per generation (unset: Table 4; under protocol "
              "paper, CMA-ES/xNES/sNES run half of it as the authors' code did)", int),
    ParamSpec("sigma", None, "initial/perturbation std (unset: the algorithm's default)", float),
    ParamSpec("total_steps", None, "budget of the run in environment steps (or episodes, where "
              "the task counts its budget so) (unset: Table 4)", int),
    ParamSpec("episodes", None, "episodes per evaluation (unset: Table 4)", int),
    ParamSpec("max_steps", None, "episode length limit in steps (unset: Table 4)", int),
    ParamSpec("action_noise", None, "std of Gaussian action noise (unset: Table 4)", float),
    ParamSpec("normalise", None, "observation normalisation (unset: Table 4)", bool),
    ParamSpec("policy", "{}", "YAML mapping merged over the task's policy spec"),
    ParamSpec("post_eval_episodes", None, "episodes of the per-generation post-evaluation "
              "(unset: the protocol's; 0: the best training candidate is the run's best)", int),
    ParamSpec("evaluate_centre", None, "also evaluate the centre each generation; it competes "
              "for post-evaluation (unset: the protocol's)", bool),
    ParamSpec("centre_after_update", None, "evaluate the centre after the algorithm's update "
              "(the new centre, on the generation's episodes) instead of the one the "
              "candidates were sampled around (unset: the protocol's)", bool),
    ParamSpec("shared_episodes", None, "every candidate of a generation sees the same episodes "
              "(unset: the protocol's; false: each candidate its own)", bool),
    ParamSpec("final_test_episodes", None, "episodes of the final test of the best policy on "
              "fresh seeds at the end of the run (unset: the task's; 0: none)", int),
    ParamSpec("obs_sample_probability", 0.01, "probability an episode feeds the normaliser"),
    ParamSpec("post_eval_feeds_normaliser", None, "post-evaluation episodes feed the "
              "normaliser too, each with obs_sample_probability, before the next generation "
              "is planned (unset: the protocol's; paper: yes, as the authors' code)", bool),
    ParamSpec("max_generations", 0, "stop after this many generations (0: only the budget)"),
    ParamSpec("run_id", "", "name of the run directory under runs_dir (empty: generated)"),
    ParamSpec("runs_dir", "runs", "where runs/<run_id>/ (checkpoint, bag, policy) live"),
    ParamSpec("resume", False, "continue runs/<run_id> from its checkpoint"),
    ParamSpec("lease_timeout_s", 60.0, "seconds before a lease is re-issued to another evaluator"),
    ParamSpec("heartbeat_timeout_s", 5.0, "an evaluator silent this long counts as gone"),
    ParamSpec("wait_for_recorder", False, "hold the first generation open until the run's "
              "recorder has written it (es-evolve and es-experiment set this: they start one)"),
    ParamSpec("recorder_timeout_s", 60.0, "with wait_for_recorder: abort if the run's recorder "
              "has not acknowledged the first generation within this many seconds"),
    ParamSpec("log_interval_s", 2.0, "at most one progress line per this many seconds"),
    ParamSpec("pipeline_depth", 1, "generations in flight: 1 finishes g (post-evaluation, "
              "statistics, checkpoint) before g+1 goes out; 2-3 run g's post-evaluation beside "
              "g+1's evaluation, with the same results (docs/speed.md)", int),
    ParamSpec("checkpoint_interval_s", 1.0, "write the checkpoint at most once per this many "
              "seconds (0: after every generation), and always after the run's last "
              "generation; a run resumed after a crash redoes the generations since, with the "
              "same results (docs/speed.md)"),
    ParamSpec("evaluate_in_process", False, "evaluate every candidate, post-evaluation and "
              "the final test in the optimizer's own process and lease nothing to evaluator "
              "nodes: for episodes so cheap that messages cost more than they carry (the long "
              "double pole: es-experiment --in-process runs one run per core); same results "
              "(docs/speed.md)"),
    ParamSpec("record_in_process", False, "write the run's bag in the optimizer's own process "
              "(<runs_dir>/<run_id>/bag, as a recorder node would, as crash-safe) instead of "
              "waiting for a recorder node: a run composed into one process, with "
              "evaluate_in_process (es-experiment --in-process)"),
    ParamSpec("record_piece_interval_s", 5.0, "with record_in_process: finalise the bag's "
              "open piece at most this often (a recorder node's piece_interval_s); a crash "
              "loses no generation whatever it is (the outbox re-sends them), and a reader of "
              "the running bag sees it this late; each piece costs its writing, ~15 ms "
              "(docs/speed.md)"),
]

#: Most generations in flight: each holds a copy of the algorithm's state for its checkpoint.
MAX_PIPELINE_DEPTH = 8


class ConfigError(ValueError):
    """A parameter value is invalid; the message names it and what was expected."""


def _mapping(name: str, text: str) -> dict[str, Any]:
    try:
        value = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as exc:
        where = " ".join(str(exc).split())  # yaml's message spans lines with a caret
        raise ConfigError(f"parameter {name!r} is not valid YAML ({text!r}): {where}") from exc
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"parameter {name!r} must be a YAML mapping, got {text!r}")
    return value


@dataclass
class RunConfig:
    """Every setting of a run, resolved (no None left)."""

    task: str
    task_options: dict[str, Any]
    family: str
    algorithm: str
    algorithm_options: dict[str, Any]
    seed: int
    popsize: int
    total_steps: int
    episodes: int
    max_steps: int
    action_noise: float
    normalise: bool
    policy: dict[str, Any]
    post_eval_episodes: int
    evaluate_centre: bool
    shared_episodes: bool
    fixed_post_eval_seeds: bool
    final_test_episodes: int
    budget_unit: str
    protocol: str
    obs_sample_probability: float
    max_generations: int
    run_id: str
    runs_dir: str
    resume: bool
    lease_timeout_s: float
    heartbeat_timeout_s: float
    log_interval_s: float
    wait_for_recorder: bool
    recorder_timeout_s: float
    sigma: float | None = None
    pipeline_depth: int = 1
    checkpoint_interval_s: float = 1.0
    evaluate_in_process: bool = False
    record_in_process: bool = False
    record_piece_interval_s: float = 5.0
    centre_after_update: bool = False
    post_eval_feeds_normaliser: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def as_yaml(self) -> str:
        return yaml.safe_dump(self.__dict__, sort_keys=True)

    def generation_limit_reached(self, generations: int) -> bool:
        """Whether ``generations`` done (ES generations, PPO updates) reach
        ``max_generations`` (0: no limit)."""
        return 0 < self.max_generations <= generations

    def run_over(self, steps_used: int, generations: int) -> bool:
        """The end of a run: its step budget spent, or its generation limit reached."""
        return steps_used >= self.total_steps or self.generation_limit_reached(generations)


def _positive(name: str, value: int | float, minimum: float = 1) -> None:
    if value < minimum:
        raise ConfigError(f"parameter {name!r} must be >= {minimum}, got {value}")


def _finite(name: str, value: float, minimum: float, *, above: bool = False) -> None:
    """``value`` is a finite number >= ``minimum`` (> with ``above``): NaN passes every ``<``
    comparison and an infinite timeout or noise silently means "for ever" or "garbage"."""
    ok = math.isfinite(value) and (value > minimum if above else value >= minimum)
    if not ok:
        expected = f"a finite number {'>' if above else '>='} {minimum}"
        raise ConfigError(f"parameter {name!r} must be {expected}, got {value}")


def _check_values(config: RunConfig, task: Any) -> None:
    """Check what :func:`resolve` cannot express as a range of one integer: real values,
    the policy spec and the algorithm's options, so that a bad value stops the run at start
    with one line naming it instead of a traceback from deep inside the first generation."""
    from es_optimizer.algorithms.options import parse_options
    from es_optimizer.algorithms.registry import option_spec
    from es_tasks import policies

    _positive("seed", config.seed, 0)
    _positive("max_generations", config.max_generations, 0)
    if config.sigma is not None:
        _finite("sigma", config.sigma, 0.0, above=True)
    _finite("action_noise", config.action_noise, 0.0)
    _finite("lease_timeout_s", config.lease_timeout_s, 0.1)
    _finite("heartbeat_timeout_s", config.heartbeat_timeout_s, 0.1)
    _finite("recorder_timeout_s", config.recorder_timeout_s, 0.1)
    _finite("log_interval_s", config.log_interval_s, 0.0)
    _finite("checkpoint_interval_s", config.checkpoint_interval_s, 0.0)
    _finite("record_piece_interval_s", config.record_piece_interval_s, 0.0)
    try:
        num_params = policies.num_params(config.policy, task.obs_dim, task.act_dim)
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"parameter 'policy' {config.policy!r}: {exc}") from exc
    spec = option_spec(config.algorithm)
    if spec is not None:
        given = dict(config.algorithm_options, popsize=config.popsize, seed=config.seed)
        if config.sigma is not None:
            given["sigma"] = config.sigma
        try:
            parse_options(config.algorithm, spec, given, num_params)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"parameter 'algorithm_options': {exc}") from exc


def configure(values: dict[str, Any]) -> tuple[RunConfig, Any]:
    """The run configuration of parameter ``values`` and its task (built once per process)."""
    if not values["task"]:
        raise ConfigError(f"parameter 'task' is required; valid tasks: "
                          f"{', '.join(es_tasks.names())}")
    options = _mapping("task_options", values["task_options"])
    try:
        task = task_for(values["task"], options)
    except KeyError as exc:  # an unknown task name: the registry's message lists the valid ones
        raise ConfigError(f"parameter 'task': {exc.args[0] if exc.args else exc}") from exc
    except (ValueError, TypeError) as exc:  # the task's own check of its options
        raise ConfigError(f"parameter 'task_options' {values['task_options']!r}: {exc}") from exc
    return resolve(values, task), task


def resolve(values: dict[str, Any], task: Any) -> RunConfig:
    """Fill unset ``values`` from ``task.settings`` and check every value's range."""
    settings = task.settings
    from es_optimizer import algorithms
    from es_optimizer.ppo import options as ppo

    if values["algorithm"] not in (*algorithms.names(), ppo.ALGORITHM):
        raise ConfigError(f"parameter 'algorithm' is {values['algorithm']!r}; valid: "
                          f"{', '.join((*algorithms.names(), ppo.ALGORITHM))}")

    def pick(name: str, key: str | None = None) -> Any:
        return values[name] if values.get(name) is not None else settings[key or name]

    try:
        chosen = protocol.defaults(values["protocol"], values["algorithm"], settings)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc

    def unset_or(name: str, default: Any) -> Any:
        return values[name] if values.get(name) is not None else default

    policy = dict(settings["policy"])
    policy.update(_mapping("policy", values["policy"]))
    config = RunConfig(
        task=values["task"],
        task_options=_mapping("task_options", values["task_options"]),
        family=task.family,
        algorithm=values["algorithm"],
        algorithm_options={**chosen.algorithm_options,
                           **_mapping("algorithm_options", values["algorithm_options"])},
        seed=int(values["seed"]),
        popsize=int(unset_or("popsize", chosen.popsize)),
        total_steps=int(pick("total_steps")),
        episodes=int(pick("episodes")),
        max_steps=int(pick("max_steps")),
        action_noise=float(pick("action_noise")),
        normalise=bool(pick("normalise")),
        policy=policy,
        post_eval_episodes=int(unset_or("post_eval_episodes", chosen.post_eval_episodes)),
        evaluate_centre=bool(unset_or("evaluate_centre", chosen.evaluate_centre)),
        shared_episodes=bool(unset_or("shared_episodes", chosen.shared_episodes)),
        fixed_post_eval_seeds=chosen.fixed_post_eval_seeds,
        final_test_episodes=int(unset_or("final_test_episodes",
                                         settings.get("final_test_episodes",
                                                      protocol.STANDARD_POST_EVAL_EPISODES))),
        budget_unit=str(settings.get("budget_unit", "steps")),
        protocol=values["protocol"],
        obs_sample_probability=float(values["obs_sample_probability"]),
        max_generations=int(values["max_generations"]),
        run_id=values["run_id"],
        runs_dir=values["runs_dir"],
        resume=bool(values["resume"]),
        lease_timeout_s=float(values["lease_timeout_s"]),
        heartbeat_timeout_s=float(values["heartbeat_timeout_s"]),
        log_interval_s=float(values["log_interval_s"]),
        wait_for_recorder=bool(values["wait_for_recorder"]),
        recorder_timeout_s=float(values["recorder_timeout_s"]),
        sigma=values.get("sigma"),
        pipeline_depth=int(values["pipeline_depth"]),
        checkpoint_interval_s=float(values["checkpoint_interval_s"]),
        evaluate_in_process=bool(values["evaluate_in_process"]),
        record_in_process=bool(values["record_in_process"]),
        record_piece_interval_s=float(values["record_piece_interval_s"]),
        centre_after_update=bool(unset_or("centre_after_update", chosen.centre_after_update)),
        post_eval_feeds_normaliser=bool(unset_or("post_eval_feeds_normaliser",
                                                 chosen.post_eval_feeds_normaliser)),
    )
    for name in ("popsize", "total_steps", "episodes", "max_steps"):
        _positive(name, getattr(config, name))
    _positive("post_eval_episodes", config.post_eval_episodes, 0)
    _positive("final_test_episodes", config.final_test_episodes, 0)
    if config.budget_unit not in ("steps", "episodes"):
        raise ConfigError(f"task {config.task} counts its budget in {config.budget_unit!r}; "
                          f"expected 'steps' or 'episodes'")
    _positive("action_noise", config.action_noise, 0)
    _positive("lease_timeout_s", config.lease_timeout_s, 0.1)
    _positive("recorder_timeout_s", config.recorder_timeout_s, 0.1)
    if not 1 <= config.pipeline_depth <= MAX_PIPELINE_DEPTH:
        raise ConfigError(f"parameter 'pipeline_depth' must be in 1..{MAX_PIPELINE_DEPTH}, got "
                          f"{config.pipeline_depth}")
    if not 0.0 <= config.obs_sample_probability <= 1.0:
        raise ConfigError("parameter 'obs_sample_probability' must be in [0, 1], got "
                          f"{config.obs_sample_probability}")
    if config.algorithm == ppo.ALGORITHM:
        try:
            ppo.configure_run(config, values)
        except ValueError as exc:
            raise ConfigError(str(exc)) from exc
    _check_values(config, task)
    if not config.run_id:
        short = config.task.split("/")[-1].lower()
        config.run_id = make_run_id(f"{short}-{config.algorithm}", config.seed)
    return config
