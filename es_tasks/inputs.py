"""Checking and normalising the arguments of ``Task.evaluate``, for every task family.

Each task receives genomes, a policy spec and :class:`~es_tasks.base.EvalConditions` from
outside (a network message, a user's script); one function turns them into the arrays a task
works on, or raises an error that names the bad value and what was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from es_tasks.base import GENOME_DTYPE, EvalConditions, Normaliser
from es_tasks.policies import num_params, resolve_spec


@dataclass(frozen=True)
class BatchInputs:
    spec: dict[str, Any]  # the resolved policy spec
    genomes: np.ndarray  # [k, n] float32
    conditions: EvalConditions  # seeds and keys as int64 arrays, numbers checked

    @property
    def shared_episodes(self) -> bool:
        """Every candidate runs the same episodes (``episode_seeds`` is [e], not [k, e])."""
        return self.conditions.episode_seeds.ndim == 1

    @property
    def row_seeds(self) -> np.ndarray:
        """[k, e] the seed of every (candidate, episode), shared or not."""
        seeds = self.conditions.episode_seeds
        return np.broadcast_to(seeds, (len(self.genomes), seeds.shape[-1])) \
            if seeds.ndim == 1 else seeds

    def sampled(self, drawn: np.ndarray) -> np.ndarray:
        """[k, e] the episodes that feed the statistics: the caller's choice where the
        conditions make one (``episodes_sampled``), else ``drawn`` (the streams' draws)."""
        chosen = self.conditions.episodes_sampled
        if chosen is None:
            return drawn
        return np.array(np.broadcast_to(chosen, np.shape(drawn)), dtype=bool)


def _checked_normaliser(normaliser: Normaliser | None, obs_dim: int) -> Normaliser | None:
    if normaliser is None:
        return None
    mean = np.asarray(normaliser.mean, dtype=np.float64).reshape(-1)
    std = np.asarray(normaliser.std, dtype=np.float64).reshape(-1)
    if mean.size != obs_dim or std.size != obs_dim:
        raise ValueError(f"normaliser must have {obs_dim} means and stds, got {mean.size} and "
                         f"{std.size}")
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > 0)):
        raise ValueError("normaliser needs finite means and finite positive stds")
    return Normaliser(mean, std, normaliser.clip)


def _checked_choice(chosen: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    """``episodes_sampled`` as bools of [e] or [k, e] (the batch's ``shape``), or an error."""
    if chosen is None:
        return None
    array = np.asarray(chosen)
    if array.dtype != bool:
        raise ValueError(f"episodes_sampled must be booleans, got {array.dtype}")
    if array.shape not in (shape[1:], shape):
        raise ValueError(f"episodes_sampled must be [{shape[1]}] or [{shape[0]}, {shape[1]}] "
                         f"for {shape[0]} candidates x {shape[1]} episodes, got {array.shape}")
    return array


def batch_inputs(task: Any, genomes: np.ndarray, policy_spec: dict[str, Any],
                 conditions: EvalConditions,
                 *, policy_types: tuple[str, ...] = ("feedforward", "recurrent")) -> BatchInputs:
    """Validated evaluate() arguments of ``task`` (uses its name, obs_dim and act_dim)."""
    if not isinstance(conditions, EvalConditions):
        raise TypeError(f"conditions must be an es_tasks.EvalConditions, got "
                        f"{type(conditions).__name__}")
    spec = resolve_spec(policy_spec)
    if spec["type"] not in policy_types:
        raise ValueError(f"{task.name} runs {' or '.join(policy_types)} policies only, got "
                         f"{spec['type']!r}")
    genomes = np.atleast_2d(np.asarray(genomes, dtype=GENOME_DTYPE))
    n = num_params(spec, task.obs_dim, task.act_dim)
    if genomes.ndim != 2 or genomes.shape[1] != n:
        raise ValueError(f"genomes must be [k, {n}] for this spec on {task.name}, got "
                         f"{genomes.shape}")
    seeds = np.asarray(conditions.episode_seeds, dtype=np.int64)
    if seeds.ndim == 2 and seeds.shape[0] != len(genomes):
        raise ValueError(f"per-candidate episode seeds must be [k={len(genomes)}, e], got "
                         f"{seeds.shape}")
    if seeds.ndim not in (1, 2):
        seeds = seeds.reshape(-1)
    if seeds.shape[-1] < 1:
        raise ValueError("need at least one episode seed")
    if int(conditions.max_steps) < 1:
        raise ValueError(f"max_steps must be at least 1, got {conditions.max_steps}")
    keys = np.asarray(conditions.noise_keys, dtype=np.int64).reshape(-1)
    if len(keys) != len(genomes):
        raise ValueError(f"need one noise key per candidate ({len(genomes)}), got {len(keys)}")
    noise = float(conditions.action_noise)
    if not (math.isfinite(noise) and noise >= 0.0):
        raise ValueError(f"action_noise must be a finite std >= 0, got {conditions.action_noise}")
    probability = float(conditions.obs_sample_probability)
    if not 0.0 <= probability <= 1.0:
        raise ValueError(f"obs_sample_probability must be in [0, 1], got "
                         f"{conditions.obs_sample_probability}")
    checked = EvalConditions(seeds, keys, int(conditions.max_steps), noise,
                             _checked_normaliser(conditions.normaliser, task.obs_dim),
                             probability, _checked_choice(conditions.episodes_sampled,
                                                          (len(genomes), seeds.shape[-1])))
    return BatchInputs(spec, genomes, checked)
