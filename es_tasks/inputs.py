"""Checking and normalising the arguments of ``Task.evaluate``, for every task family.

Each task receives genomes, a policy spec, episode seeds, noise keys and a step limit from
outside (a network message, a user's script); one function turns them into the arrays a task
works on, or raises an error that names the bad value and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from es_tasks.base import GENOME_DTYPE
from es_tasks.policies import num_params, resolve_spec


@dataclass(frozen=True)
class BatchInputs:
    spec: dict[str, Any]  # the resolved policy spec
    genomes: np.ndarray  # [k, n] float32
    episode_seeds: np.ndarray  # [e] int64
    noise_keys: np.ndarray  # [k] int64
    max_steps: int


def batch_inputs(task: Any, genomes: np.ndarray, policy_spec: dict[str, Any],
                 episode_seeds: np.ndarray, noise_keys: np.ndarray, max_steps: int,
                 *, policy_types: tuple[str, ...] = ("feedforward", "recurrent")) -> BatchInputs:
    """Validated evaluate() arguments of ``task`` (uses its name, obs_dim and act_dim)."""
    spec = resolve_spec(policy_spec)
    if spec["type"] not in policy_types:
        raise ValueError(f"{task.name} runs {' or '.join(policy_types)} policies only, got "
                         f"{spec['type']!r}")
    genomes = np.atleast_2d(np.asarray(genomes, dtype=GENOME_DTYPE))
    n = num_params(spec, task.obs_dim, task.act_dim)
    if genomes.ndim != 2 or genomes.shape[1] != n:
        raise ValueError(f"genomes must be [k, {n}] for this spec on {task.name}, got "
                         f"{genomes.shape}")
    seeds = np.asarray(episode_seeds, dtype=np.int64).reshape(-1)
    if len(seeds) < 1:
        raise ValueError("need at least one episode seed")
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}")
    keys = np.asarray(noise_keys, dtype=np.int64).reshape(-1)
    if len(keys) != len(genomes):
        raise ValueError(f"need one noise key per candidate ({len(genomes)}), got {len(keys)}")
    return BatchInputs(spec, genomes, seeds, keys, int(max_steps))
