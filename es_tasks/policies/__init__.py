"""Policy networks evaluated for a batch of candidates at once.

A policy is fully determined by a spec (a plain dict, see :mod:`es_tasks.policies.spec`) and a
flat float32 genome. The public API, used by every task family and the controller node:

- ``num_params(spec, obs_dim, act_dim)``
- ``initial_genome(spec, obs_dim, act_dim, rng)`` → float32 [n]
- ``make_policy(spec, obs_dim, act_dim, genomes, action_low=None, action_high=None)`` →
  :class:`BatchPolicy` with ``reset(batch_shape)`` and ``act(obs)``.

Action noise is not part of the policy: it is drawn by the task from the candidate's private
stream (``es_tasks.base``), so that the policy stays a pure function of genome and inputs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_tasks.base import GENOME_DTYPE
from es_tasks.policies import feedforward, recurrent
from es_tasks.policies.batch import BatchPolicy
from es_tasks.policies.recurrent import recurrent_step, recurrent_weights
from es_tasks.policies.spec import resolve_spec

__all__ = [
    "BatchPolicy",
    "initial_genome",
    "make_policy",
    "num_params",
    "recurrent_step",
    "recurrent_weights",
    "resolve_spec",
]


def _module(spec: dict[str, Any]):
    return feedforward if spec["type"] == "feedforward" else recurrent


def num_params(spec: dict[str, Any], obs_dim: int, act_dim: int) -> int:
    """Length of the genome of ``spec`` for these observation and action sizes."""
    spec = resolve_spec(spec)
    return _module(spec).num_params(spec, obs_dim, act_dim)


def initial_genome(
    spec: dict[str, Any], obs_dim: int, act_dim: int, rng: np.random.Generator
) -> np.ndarray:
    """A freshly initialised genome (float32 [n]): the spec's ``init``, biases 0."""
    spec = resolve_spec(spec)
    return _module(spec).initial_genome(spec, obs_dim, act_dim, rng)


def make_policy(
    spec: dict[str, Any],
    obs_dim: int,
    act_dim: int,
    genomes: np.ndarray,
    action_low: np.ndarray | float | None = None,
    action_high: np.ndarray | float | None = None,
) -> BatchPolicy:
    """The k policies of ``genomes`` [k, n] (a 1-D genome is k = 1).

    Action bounds are needed only by ``bins`` outputs (the bins span [low, high]).
    """
    spec = resolve_spec(spec)
    genomes = np.atleast_2d(np.asarray(genomes))
    if genomes.dtype != GENOME_DTYPE:
        genomes = genomes.astype(GENOME_DTYPE)
    n = _module(spec).num_params(spec, obs_dim, act_dim)
    if genomes.ndim != 2 or genomes.shape[1] != n:
        raise ValueError(f"genomes must be [k, {n}] for this spec, got {genomes.shape}")
    if spec["type"] == "feedforward":
        return feedforward.FeedForwardPolicy(
            spec, obs_dim, act_dim, genomes, action_low, action_high
        )
    return recurrent.RecurrentPolicy(spec, obs_dim, act_dim, genomes)
