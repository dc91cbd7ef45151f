"""``load/Humanoid`` and ``load/DoublePole``: load generators for the optimizer side, not tasks.

A load task looks like its real counterpart to the optimizer — the same observation and
action sizes (so the same genome length and message sizes), behaviour names, Table-4
settings and protocol — but its ``evaluate`` simulates nothing: it sleeps as long as the real
simulator would have run and returns a well-formed :class:`~es_tasks.base.BatchResult`. Many
such evaluators fit on one machine (a sleeping evaluator costs no CPU), so the optimizer can be
run against hundreds of them to measure what *it* costs per generation
(``benchmarks/bench_scale.py``, ``docs/scaling.md``). Never use one to learn anything.

What ``evaluate`` returns for k candidates × e episodes:

- every episode lasts ``episode_steps`` steps (option; 0, the default, means the run's
  ``max_steps``: full-length episodes, the regime of a policy that has learnt to survive), so
  the step budget advances as in a real run and the optimizer's range check passes;
- each candidate's return on every episode is ``−mean((genome − 0.5)²)``, a deterministic,
  cheap function of the genome, so the ES has a gradient to follow and a run gives the same
  fitness with any number of evaluators;
- behaviour and observation statistics are zeros of the real shapes (no episode is sampled);
- it sleeps (at least) k · e · steps · ``seconds_per_step``.

``seconds_per_step`` defaults to the real task's cost per environment step, measured on the
development machine (2 cores shared, Python 3.11; ``benchmarks/bench_scale.py --measure``
re-measures it) with the paper's policies (``params/humanoid.yaml``, ``params/double_pole.yaml``)
through the evaluators' own ``es_optimizer.evaluation.evaluate``, on leases of 2 candidates
(the lease size at 256 evaluators):

- ``mujoco/Humanoid`` (v4 observation, 376-256-256-17 net, 166,673 parameters): 4.4e-4 s per
  step (4.1–4.9e-4 on leases of 1–4 candidates of generation 0, whose episodes last ~25
  steps), so a full 1000-step episode, one candidate's evaluation, takes ≈ 0.44 s and a
  generation of λ = 500 ≈ 220 s of evaluator time;
- ``cartpole/LongDoublePole`` (3-10-1 recurrent net, 50 episodes of at most 1000 steps):
  3.3e-7 s per step with the LQR reference controller keeping episodes long (mean 592 steps;
  the same on leases of 1–41 candidates), 2.4e-6 s on generation 0's ~11-step episodes
  (per-episode set-up dominates), so a candidate's 50 full episodes take ≈ 0.017 s and a
  generation of 41 ids ≈ 0.68 s.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from es_tasks.base import BatchResult, EvalConditions, Task
from es_tasks.inputs import batch_inputs
from es_tasks.normaliser import ObsSums
from es_tasks.options import checked

#: Measured seconds per environment step of the real tasks (see the module docstring).
HUMANOID_SECONDS_PER_STEP = 4.4e-4
DOUBLE_POLE_SECONDS_PER_STEP = 3.3e-7
#: MuJoCo Humanoid's sizes (es_tasks.mujoco.envs.Humanoid; tests/unit/tasks/test_load_task.py checks
#: them against the real task): observation by version, 17 actuators, its position names.
HUMANOID_OBS_DIM = {"v5": 348, "v4": 376}
HUMANOID_ACT_DIM = 17
HUMANOID_BEHAVIOUR = ("x_displacement", "y_displacement")
#: The optimum of the stand-in fitness −mean((genome − TARGET)²).
TARGET = 0.5


class LoadTask(Task):
    """A stand-in for ``real_name`` that sleeps instead of simulating (see the module doc)."""

    family = "load"

    def __init__(self, name: str, *, obs_dim: int, act_dim: int,
                 behaviour_names: tuple[str, ...], settings: dict[str, Any],
                 seconds_per_step: float, episode_steps: int = 0) -> None:
        self.name = name
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.behaviour_names = tuple(behaviour_names)
        self.settings = settings
        self.seconds_per_step = checked(name, "seconds_per_step", seconds_per_step, 0.0)
        self.episode_steps = 0 if episode_steps == 0 else checked(
            name, "episode_steps", episode_steps, 1)

    def steps_per_episode(self, max_steps: int) -> int:
        """The length of every episode under a ``max_steps`` limit."""
        return min(self.episode_steps, max_steps) if self.episode_steps else max_steps

    def seconds_for(self, candidates: int, episodes: int, max_steps: int) -> float:
        """How long an evaluation of ``candidates`` × ``episodes`` sleeps."""
        return candidates * episodes * self.steps_per_episode(max_steps) * self.seconds_per_step

    def evaluate(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], conditions: EvalConditions
    ) -> BatchResult:
        inputs = batch_inputs(self, genomes, policy_spec, conditions)
        k, e = inputs.row_seeds.shape
        steps = self.steps_per_episode(inputs.conditions.max_steps)
        wake = time.monotonic() + self.seconds_for(k, e, inputs.conditions.max_steps)
        score = -np.mean(np.square(inputs.genomes.astype(np.float64) - TARGET), axis=1)
        while (left := wake - time.monotonic()) > 0:  # at least the stated time
            time.sleep(left)
        b, d = len(self.behaviour_names), self.obs_dim
        # no observation is summed, even of the episodes a caller chose to sample
        sums = ObsSums(inputs.sampled(np.zeros((k, e), dtype=bool)), d)
        return BatchResult.observed(np.repeat(score[:, None], e, axis=1),
                                    np.full((k, e), steps, dtype=np.int64),
                                    self.behaviour_names, np.zeros((k, e, b)), sums)


def make_humanoid(observation: str = "v5", reward: str = "v5",
                  seconds_per_step: float = HUMANOID_SECONDS_PER_STEP,
                  episode_steps: int = 0) -> LoadTask:
    """``load/Humanoid``: MuJoCo Humanoid's sizes and settings (its options ``observation`` and
    ``reward`` are accepted, so ``params/humanoid.yaml`` applies; ``reward`` changes nothing)."""
    from es_tasks.locomotion_settings import settings_for

    name = "load/Humanoid"
    for option, value in (("observation", observation), ("reward", reward)):
        if value not in HUMANOID_OBS_DIM:
            raise ValueError(f"{name}: option {option!r} must be one of "
                             f"{', '.join(HUMANOID_OBS_DIM)}, got {value!r}")
    return LoadTask(name, obs_dim=HUMANOID_OBS_DIM[observation], act_dim=HUMANOID_ACT_DIM,
                    behaviour_names=HUMANOID_BEHAVIOUR, settings=settings_for("mujoco/Humanoid"),
                    seconds_per_step=seconds_per_step, episode_steps=episode_steps)


def make_double_pole(variant: str = "evorobotpy",
                     seconds_per_step: float = DOUBLE_POLE_SECONDS_PER_STEP,
                     episode_steps: int = 0) -> LoadTask:
    """``load/DoublePole``: the long double pole's sizes and settings (its ``variant`` option
    is accepted, so ``params/double_pole.yaml`` applies; it changes nothing)."""
    from es_tasks.cartpole.double_pole import SETTINGS, VARIANTS, LongDoublePole

    name = "load/DoublePole"
    if variant not in VARIANTS:
        raise ValueError(f"{name}: option 'variant' must be one of {', '.join(VARIANTS)}, "
                         f"got {variant!r}")
    settings = {**SETTINGS, "policy": dict(SETTINGS["policy"])}
    return LoadTask(name, obs_dim=LongDoublePole.obs_dim, act_dim=LongDoublePole.act_dim,
                    behaviour_names=LongDoublePole.behaviour_names, settings=settings,
                    seconds_per_step=seconds_per_step, episode_steps=episode_steps)
