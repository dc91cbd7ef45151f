"""The task interface every task family implements.

A task evaluates a *batch* of genomes at once, so that cheap simulators can vectorise over
candidates × episodes and expensive ones can share one policy evaluation per step across the
batch. Results depend only on the arguments (no hidden global random state), which is what
lets any evaluator, on any machine, reproduce any candidate's fitness.

Seeding scheme (shared by every task):
- ``episode_seeds[j]`` alone fixes the initial conditions of episode ``j``; every candidate
  of a batch given the same seed sees the same initial state (the paper's "same environmental
  conditions" for all samples of a generation).
- ``noise_keys[i]`` (one integer per candidate, e.g. derived from run seed, generation and
  candidate id) keys the candidate's private random stream: action noise and the choice of
  which episodes feed the observation statistics. The stream of episode ``j`` of candidate
  ``i`` is ``numpy.random.default_rng([noise_keys[i], episode_seeds[j]])``.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

GENOME_DTYPE = np.float32


@dataclass(frozen=True)
class Normaliser:
    """Frozen observation normaliser applied as clip((o - mean) / std, ±clip)."""

    mean: np.ndarray
    std: np.ndarray
    clip: float = 5.0


@dataclass(frozen=True)
class EvalConditions:
    """Everything besides the genomes and the policy spec that fixes an evaluation's result.

    One value, so that a generation's lease, a post-evaluation, a final test and a user's
    script state the conditions the same way and every task checks them in one place
    (:func:`es_tasks.inputs.batch_inputs`).
    """

    episode_seeds: np.ndarray  # [e] shared by every candidate, or [k, e] each its own
    noise_keys: np.ndarray  # [k]: one private random stream per candidate
    max_steps: int  # episode length limit
    action_noise: float = 0.0  # std of the Gaussian noise added to every action
    normaliser: Normaliser | None = None  # applied to observations before the policy
    obs_sample_probability: float = 0.0  # chance that an episode feeds the statistics
    #: [e] or [k, e] bool: which episodes feed the statistics, chosen by the caller instead of
    #: each episode stream's first draw (a post-evaluation, whose streams are the same every
    #: generation while the authors' choice of sampled episodes is new each time); None: drawn
    episodes_sampled: np.ndarray | None = None

    def without_noise(self) -> EvalConditions:
        """The same episodes, noise-free and feeding no statistics (traces, replays)."""
        return dataclasses.replace(self, action_noise=0.0, obs_sample_probability=0.0,
                                   episodes_sampled=None)


class ObservationSums(Protocol):
    """What :meth:`BatchResult.observed` reads of :class:`es_tasks.normaliser.ObsSums`."""

    sampled: np.ndarray  # [k, e] bool
    sum: np.ndarray  # [k, e, obs_dim]
    sumsq: np.ndarray  # [k, e, obs_dim]
    count: np.ndarray  # [k, e]

    def totals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass
class BatchResult:
    """What a task returns for k candidates × e episodes.

    ``obs_sum``/``obs_sumsq``/``obs_count`` are partial sums of the *raw* observations of the
    episodes sampled for the running statistics, per candidate, so that the optimizer can merge
    them in candidate order (deterministic whatever evaluator produced them).
    """

    episode_returns: np.ndarray  # [k, e] float64
    episode_steps: np.ndarray  # [k, e] int64
    behaviour_names: tuple[str, ...]
    behaviour: np.ndarray  # [k, e, b] float64
    obs_sum: np.ndarray  # [k, obs_dim] float64
    obs_sumsq: np.ndarray  # [k, obs_dim] float64
    obs_count: np.ndarray  # [k] float64
    info: dict[str, Any] = field(default_factory=dict)
    #: the same sums per episode, before they were added up: (sampled [k, e] bool, sum
    #: [k, e, obs_dim], sumsq [k, e, obs_dim], count [k, e]); kept in the process that ran the
    #: batch (a post-evaluation feeds the statistics episode by episode), never sent
    episode_observations: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def fitness(self) -> np.ndarray:
        """[k] mean return over episodes: the fitness the algorithms maximise."""
        return self.episode_returns.mean(axis=1)

    @property
    def steps(self) -> np.ndarray:
        """[k] environment steps of every episode of each candidate (the paper's budget)."""
        return self.episode_steps.sum(axis=1)

    @classmethod
    def stack(cls, parts: list[BatchResult]) -> BatchResult:
        """The results of several batches as one, candidates in order (numeric ``info``
        entries are summed)."""
        info: dict[str, Any] = {}
        for part in parts:
            for key, value in part.info.items():
                info[key] = info.get(key, 0) + value if isinstance(value, int | float) else value
        return cls(
            episode_returns=np.concatenate([p.episode_returns for p in parts]),
            episode_steps=np.concatenate([p.episode_steps for p in parts]),
            behaviour_names=parts[0].behaviour_names,
            behaviour=np.concatenate([p.behaviour for p in parts]),
            obs_sum=np.concatenate([p.obs_sum for p in parts]),
            obs_sumsq=np.concatenate([p.obs_sumsq for p in parts]),
            obs_count=np.concatenate([p.obs_count for p in parts]),
            info=info,
            episode_observations=_stacked([p.episode_observations for p in parts]),
        )

    @classmethod
    def observed(cls, returns: np.ndarray, steps: np.ndarray, behaviour_names: tuple[str, ...],
                 behaviour: np.ndarray, observation_sums: ObservationSums,
                 info: dict[str, Any] | None = None) -> BatchResult:
        """The result of a batch whose sampled episodes' observations were summed into
        ``observation_sums`` (an :class:`es_tasks.normaliser.ObsSums`): every task builds it
        so, with the per-candidate totals and the per-episode sums beside them."""
        obs_sum, obs_sumsq, obs_count = observation_sums.totals()
        per_episode = (observation_sums.sampled, observation_sums.sum, observation_sums.sumsq,
                       observation_sums.count)
        return cls(returns, steps, behaviour_names, behaviour, obs_sum, obs_sumsq, obs_count,
                   {} if info is None else info, per_episode)


def _stacked(parts: list[tuple[np.ndarray, ...] | None]) -> tuple[np.ndarray, ...] | None:
    """Per-episode observation sums of several batches, candidates in order (None unless
    every batch has them)."""
    if any(part is None for part in parts):
        return None
    return tuple(np.concatenate(arrays) for arrays in zip(*parts, strict=True))


def episode_stream(noise_key: int, episode_seed: int) -> np.random.Generator:
    """The private random stream of one (candidate, episode) pair (see the module doc).

    Every task draws from it in the same documented order, so that the stream, and with it the
    candidate's result, does not depend on which evaluator runs the candidate.
    """
    return np.random.default_rng([int(noise_key), int(episode_seed)])


class Task(abc.ABC):
    """A control problem that evaluates batches of genomes.

    Subclasses set ``name``, ``family``, ``obs_dim``, ``act_dim``, ``behaviour_names`` and
    ``settings`` (the paper's Table 4 defaults for this problem: ``policy`` spec dict,
    ``normalise``, ``episodes``, ``action_noise``, ``max_steps``, ``popsize``, ``total_steps``).
    """

    name: str
    family: str  # mujoco | pybullet | cartpole | swarm
    obs_dim: int
    act_dim: int
    behaviour_names: tuple[str, ...] = ()
    settings: dict[str, Any]
    #: Action bounds [act_dim] where the task has them (bins outputs span them); None if not.
    action_low: np.ndarray | None = None
    action_high: np.ndarray | None = None

    @abc.abstractmethod
    def evaluate(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], conditions: EvalConditions
    ) -> BatchResult:
        """Evaluate ``genomes`` [k, n] under ``conditions`` (one episode per episode seed)."""
