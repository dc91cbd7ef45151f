"""evonet's fully recurrent policy (``netType`` 2), used for the double pole and the swarm.

Units: ``n_in`` inputs, ``h`` tanh hidden units, ``a`` output units (tanh or linear); the
``m = h + a`` non-input units are updated *synchronously* each step from the current inputs and
the previous activations of all m units:

    act_t[u] = f_u( b[u] + Σ_c W[u, c] · obs_t[c] + Σ_v W[u, n_in + v] · act_{t-1}[v] )

so hidden units receive the inputs, the previous hidden and the previous outputs, and the
outputs (the actions) do too. The state (act of the m units) is zero at the start of every
episode.

Genome layout, as evonet: the m biases, then ``W`` row-major, target unit by target unit, each
row's sources ordered inputs, hidden, outputs: ``m + m (n_in + m)`` parameters (165 for the
double pole's 3 → 10 → 1, 476 for the swarm's 19 → 10 → 4).

``recurrent_step`` is the one implementation of the update: the batch policy below and the
fused numba simulators (double pole, swarm) all call it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from es_tasks._jit import jit
from es_tasks.policies.activation import tanh
from es_tasks.policies.batch import BatchPolicy
from es_tasks.policies.init import normc, xavier


def num_params(spec: dict[str, Any], obs_dim: int, act_dim: int) -> int:
    m = spec["hidden"] + act_dim
    return m + m * (obs_dim + m)


def initial_genome(
    spec: dict[str, Any], obs_dim: int, act_dim: int, rng: np.random.Generator
) -> np.ndarray:
    h = spec["hidden"]
    m = h + act_dim
    if spec["init"] == "xavier":
        # evonet: one connection block, fan_in = its sources, fan_out = its targets
        w = xavier(rng, (m, obs_dim + m), obs_dim + m, m)
    else:
        w = np.concatenate(
            [
                normc(rng, (h, obs_dim + m), 1.0, fan_axis=1),
                normc(rng, (act_dim, obs_dim + m), 0.01, fan_axis=1),
            ]
        )
    return np.concatenate([np.zeros(m), w.ravel()]).astype(np.float32)


def recurrent_weights(
    spec: dict[str, Any], obs_dim: int, act_dim: int, genomes: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(W^T [k, obs_dim + m, m], b [k, m]) as float64 from genomes [k, n].

    The weights come transposed (source-major) so that ``recurrent_step`` can add one
    source's contribution to all m units at once (SIMD across units) while every unit still
    sums its sources in genome order.
    """
    m = spec["hidden"] + act_dim
    g = np.asarray(genomes, dtype=np.float64)
    b = np.ascontiguousarray(g[:, :m])
    w = g[:, m:].reshape(g.shape[0], m, obs_dim + m)
    return np.ascontiguousarray(w.transpose(0, 2, 1)), b


@jit(inline="always")
def recurrent_step(
    wt: np.ndarray,
    b: np.ndarray,
    obs: np.ndarray,
    prev: np.ndarray,
    out: np.ndarray,
    n_hidden: int,
    tanh_outputs: bool,
) -> None:
    """One synchronous update of one network: ``out`` ← f(b + W · [obs, prev]).

    ``wt`` = W^T [n_in + m, m], ``b`` [m], ``obs`` [n_in], ``prev`` and ``out`` [m] (distinct
    arrays). Each unit's sum runs b, then inputs, hidden, outputs in genome order, so the result
    is the same as a row-by-row evaluation, for every genome and batch.
    """
    n_in = obs.shape[0]
    m = b.shape[0]
    for u in range(m):
        out[u] = b[u]
    for c in range(n_in):
        v = obs[c]
        for u in range(m):
            out[u] += wt[c, u] * v
    for c in range(m):
        v = prev[c]
        for u in range(m):
            out[u] += wt[n_in + c, u] * v
    for u in range(m):
        if u < n_hidden or tanh_outputs:
            out[u] = tanh(out[u])


@jit()
def _step_rows(
    w: np.ndarray, b: np.ndarray, obs: np.ndarray, state: np.ndarray, n_hidden: int,
    tanh_outputs: bool,
) -> np.ndarray:
    """Update ``state`` [k, B, m] in place for observations [k, B, n_in]; return the new state."""
    k, rows, _ = obs.shape
    new = np.empty_like(state)
    for i in range(k):
        for r in range(rows):
            recurrent_step(w[i], b[i], obs[i, r], state[i, r], new[i, r], n_hidden, tanh_outputs)
    state[:] = new
    return new


class RecurrentPolicy(BatchPolicy):
    """k fully recurrent policies; ``reset(batch_shape)`` zeroes the state [k, *batch, m]."""

    def __init__(self, spec: dict[str, Any], obs_dim: int, act_dim: int, genomes: np.ndarray):
        self.k, self.obs_dim, self.act_dim = genomes.shape[0], obs_dim, act_dim
        self.n_hidden = spec["hidden"]
        self.tanh_outputs = spec["output"] == "tanh"
        self.w, self.b = recurrent_weights(spec, obs_dim, act_dim, genomes)
        self.state: np.ndarray | None = None
        self.batch_shape: tuple[int, ...] = ()

    @property
    def m(self) -> int:
        return self.n_hidden + self.act_dim

    def reset(self, batch_shape: tuple[int, ...] = ()) -> None:
        self.batch_shape = tuple(batch_shape)
        self.state = np.zeros((self.k, int(np.prod(self.batch_shape, dtype=np.int64)), self.m))

    def act(self, obs: np.ndarray) -> np.ndarray:
        x, batch_shape = self._rows(obs)
        if self.state is None or batch_shape != self.batch_shape:
            raise ValueError(
                f"call reset({batch_shape}) before act() on observations shaped {obs.shape}"
            )
        new = _step_rows(self.w, self.b, x, self.state, self.n_hidden, self.tanh_outputs)
        return new[:, :, self.n_hidden :].reshape(self.k, *batch_shape, self.act_dim).copy()
