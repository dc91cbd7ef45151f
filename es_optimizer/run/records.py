"""The typed records of a run, defined once: what the node publishes, the local run returns,
the bag reader reads back and the reports print.

- :class:`StatsRow`: one generation's statistics, field for field the scalar part of the
  ``GenerationStats`` message (a test holds the two to the same set of names, so nothing is
  trimmed silently on the way to the bag);
- :class:`BestPolicy`: a post-evaluated policy with everything a controller needs;
- :func:`make_run_id`: the one way a run directory gets its name (:func:`claim_run_id`: one
  no other run has).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from es_optimizer import fast_yaml
from es_tasks.base import Normaliser


@dataclass(frozen=True)
class StatsRow:
    """One completed generation (the meaning of each field: GenerationStats.msg)."""

    stamp: float  # wall-clock seconds when the generation was told to the algorithm
    run_id: str
    generation: int
    algorithm: str
    task: str
    steps_used: int
    step_budget: int
    fitness_best: float
    fitness_mean: float
    fitness_best_ever: float
    centre_fitness: float
    post_eval_fitness: float
    post_eval_best: float
    centre_abs_weight_mean: float
    best_abs_weight_mean: float
    sigma_mean: float
    evaluators_alive: int
    generation_wall_s: float
    eval_seconds: float
    env_steps_per_s: float
    #: Seconds since the run's first recorded message; known only to the bag reader.
    elapsed_s: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_message(cls, msg: Any, elapsed_s: float = math.nan) -> StatsRow:
        """From a GenerationStats message (rclpy's, or one read back from a bag)."""
        values = {name: getattr(msg, name) for name in MESSAGE_FIELDS if name != "stamp"}
        return cls(stamp=msg.stamp.sec + msg.stamp.nanosec * 1e-9, **values,
                   elapsed_s=elapsed_s)


#: Columns of the per-generation table (es-inspect's CSV), in message order.
ROW_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(StatsRow))
#: The fields that travel in GenerationStats (the rest is derived by whoever reads the bag).
MESSAGE_FIELDS: tuple[str, ...] = tuple(name for name in ROW_FIELDS if name != "elapsed_s")


@dataclass(frozen=True)
class BestPolicy:
    """A post-evaluated policy of a run and its context (the Policy message, in values)."""

    run_id: str
    generation: int
    task: str
    task_options: dict[str, Any]
    policy_spec: dict[str, Any]
    obs_dim: int
    act_dim: int
    genome: np.ndarray  # float32
    normaliser: Normaliser | None
    fitness: float  # its post-evaluated reward
    behaviour_names: tuple[str, ...]
    behaviour: np.ndarray  # [b] mean over the post-evaluation's episodes
    #: [act_dim] action bounds of the task (what bin outputs span); None where it has none.
    #: Defaults keep checkpoints written before the fields existed loadable.
    action_low: np.ndarray | None = None
    action_high: np.ndarray | None = None
    stamp: float = field(default=math.nan, compare=False)

    @property
    def summary(self) -> dict[str, float]:
        """Length, mean |w|, min and max of the genome (mean |w| is the paper's Table 2)."""
        g = self.genome.astype(np.float64)
        empty = g.size == 0
        return {
            "length": int(g.size),
            "abs_mean": math.nan if empty else float(np.abs(g).mean()),
            "min": math.nan if empty else float(g.min()),
            "max": math.nan if empty else float(g.max()),
        }

    def state_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_message(cls, msg: Any) -> BestPolicy:
        """From a Policy message (rclpy's, or one read back from a bag)."""
        normaliser = (Normaliser(np.array(msg.obs_mean, dtype=np.float64),
                                 np.array(msg.obs_std, dtype=np.float64))
                      if msg.normalise else None)
        # bags recorded before the message had bounds lack the fields: read them as none
        low, high = (getattr(msg, name, ()) for name in ("action_low", "action_high"))
        return cls(
            run_id=msg.run_id, generation=int(msg.generation), task=msg.task,
            task_options=_mapping(msg.task_options_yaml),
            policy_spec=_mapping(msg.policy_spec_yaml), obs_dim=int(msg.obs_dim),
            act_dim=int(msg.act_dim), genome=np.array(msg.genome, dtype=np.float32),
            normaliser=normaliser, fitness=float(msg.fitness),
            behaviour_names=tuple(msg.behaviour_names),
            behaviour=np.array(msg.behaviour, dtype=np.float64),
            action_low=np.array(low, dtype=np.float64) if len(low) else None,
            action_high=np.array(high, dtype=np.float64) if len(high) else None,
            stamp=msg.stamp.sec + msg.stamp.nanosec * 1e-9)


def _mapping(text: str) -> dict[str, Any]:
    value = fast_yaml.load(text) if text else {}
    if not isinstance(value, dict):
        raise ValueError(f"expected a YAML mapping, got {text!r}")
    return value


def make_run_id(label: str, seed: int, now: _dt.datetime | None = None) -> str:
    """``<label>-s<seed>-<YYYYmmdd-HHMMSS>``: ``label`` is the params file's stem where a
    person started the run (``ant``), else the task and algorithm (``ant-openai_es``)."""
    stamp = (now or _dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    return f"{label}-s{seed}-{stamp}"


def claim_run_id(runs_dir: Path, label: str, seed: int,
                 now: _dt.datetime | None = None) -> str:
    """:func:`make_run_id`, with ``-2``, ``-3``, … appended while ``runs_dir`` already has that
    run: the id's stamp counts seconds, and two runs of one params file and seed started within
    the same second (a script, a test) wrote into one directory and one bag. The directory is
    made here, atomically, so concurrent callers get different ids."""
    base = make_run_id(label, seed, now)
    runs_dir.mkdir(parents=True, exist_ok=True)
    run_id, count = base, 1
    while True:
        try:
            (runs_dir / run_id).mkdir()
            return run_id
        except FileExistsError:
            count += 1
            run_id = f"{base}-{count}"


@dataclass(frozen=True)
class FinalTest:
    """The run's best policy re-tested on fresh episodes at the end (see FinalTest.msg)."""

    run_id: str
    protocol: str
    generation: int  # where the tested policy comes from
    selection_fitness: float  # the score that made it the best
    episode_seeds: np.ndarray  # [episodes]
    episode_returns: np.ndarray  # [episodes]
    episode_steps: np.ndarray  # [episodes]
    behaviour_names: tuple[str, ...]
    behaviour: np.ndarray  # [b] means over the test episodes
    abs_weight_mean: float  # mean |w| of the tested genome (Table 2)
    num_params: int
    stamp: float = field(default=math.nan, compare=False)

    @property
    def episodes(self) -> int:
        return len(self.episode_returns)

    @property
    def fitness(self) -> float:
        """Mean test return: the run's reported result."""
        return float(np.mean(self.episode_returns))

    @property
    def fitness_std(self) -> float:
        return float(np.std(self.episode_returns))

    def summary(self) -> dict[str, Any]:
        """Plain values for ``final_test.yaml`` and reports."""
        return {
            "run_id": self.run_id, "protocol": self.protocol, "generation": self.generation,
            "selection_fitness": float(self.selection_fitness), "episodes": self.episodes,
            "fitness": self.fitness, "fitness_std": self.fitness_std,
            "behaviour": dict(zip(self.behaviour_names, map(float, self.behaviour),
                                  strict=True)),
            "abs_weight_mean": float(self.abs_weight_mean), "num_params": int(self.num_params),
            "episode_returns": [float(r) for r in self.episode_returns],
            "episode_seeds": [int(s) for s in self.episode_seeds],
        }

    @classmethod
    def from_message(cls, msg: Any) -> FinalTest:
        """From a FinalTest message (rclpy's, or one read back from a bag)."""
        return cls(
            run_id=msg.run_id, protocol=msg.protocol, generation=int(msg.generation),
            selection_fitness=float(msg.selection_fitness),
            episode_seeds=np.array(msg.episode_seeds, dtype=np.int64),
            episode_returns=np.array(msg.episode_returns, dtype=np.float64),
            episode_steps=np.array(msg.episode_steps, dtype=np.int64),
            behaviour_names=tuple(msg.behaviour_names),
            behaviour=np.array(msg.behaviour, dtype=np.float64),
            abs_weight_mean=float(msg.abs_weight_mean), num_params=int(msg.num_params),
            stamp=msg.stamp.sec + msg.stamp.nanosec * 1e-9)
