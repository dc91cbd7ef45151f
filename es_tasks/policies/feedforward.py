"""Feed-forward policies: tanh hidden layers and linear, tanh or 10-bin outputs.

Genome layout, layer by layer from the input: the weights ``W[in, out]`` (row-major, source
by source), then the biases ``b[out]``. With bins, the last layer has ``act_dim * bins`` units,
action a's bins contiguous (unit ``a * bins + j``), as in evonet.

Parameter counts (one 50-unit layer unless said; obs/act from the environment):
paper-era MuJoCo HalfCheetah/Walker2d (17/6) 1,206 — today's Gymnasium v5 has the same sizes,
so 1,206 still; Humanoid 2 × 256 on the paper-era 376 inputs 166,673, on v5's 348 inputs
159,505; Hopper (11/3, 10 bins) 2,130; Swimmer (8/2, 10 bins) 1,470; Ant v5 (105/8) 5,708.
PyBullet: Hopper (15/3) 953, HalfCheetah (26/6) 1,656, Ant (28/8) 1,858, Walker2D (22/6)
1,456, Humanoid 2 × 256 (44/17) 81,681. ``tests/test_policies.py`` checks these numbers.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from es_tasks._jit import jit
from es_tasks.policies.activation import tanh
from es_tasks.policies.batch import BatchPolicy
from es_tasks.policies.init import normc, xavier


def layer_shapes(spec: dict[str, Any], obs_dim: int, act_dim: int) -> list[tuple[int, int]]:
    """(inputs, units) of every layer of a resolved feed-forward ``spec``."""
    out_units = act_dim * spec["bins"] if spec["output"] == "bins" else act_dim
    sizes = [obs_dim, *spec["hidden"], out_units]
    return list(itertools.pairwise(sizes))


def num_params(spec: dict[str, Any], obs_dim: int, act_dim: int) -> int:
    return sum(n_in * n_out + n_out for n_in, n_out in layer_shapes(spec, obs_dim, act_dim))


def initial_genome(
    spec: dict[str, Any], obs_dim: int, act_dim: int, rng: np.random.Generator
) -> np.ndarray:
    shapes = layer_shapes(spec, obs_dim, act_dim)
    parts = []
    for layer, (n_in, n_out) in enumerate(shapes):
        if spec["init"] == "normc":
            std = 0.01 if layer == len(shapes) - 1 else 1.0
            w = normc(rng, (n_in, n_out), std, fan_axis=0)
        else:
            w = xavier(rng, (n_in, n_out), n_in, n_out)
        parts += [w.ravel(), np.zeros(n_out)]
    return np.concatenate(parts).astype(np.float32)


@jit()
def _dense(x: np.ndarray, w: np.ndarray, b: np.ndarray, squash: bool) -> np.ndarray:
    """y[i, r] = f(b[i] + x[i, r] @ w[i]) for candidate i and row r.

    The sum over inputs runs in input order for every output unit (vectorised across output
    units, never re-associated), which is what makes results independent of the batch size.
    """
    k, rows, n_in = x.shape
    n_out = w.shape[2]
    y = np.empty((k, rows, n_out))
    for i in range(k):
        for r in range(rows):
            acc = b[i].copy()
            for s in range(n_in):
                xs = x[i, r, s]
                for o in range(n_out):
                    acc[o] += xs * w[i, s, o]
            if squash:
                for o in range(n_out):
                    acc[o] = tanh(acc[o])
            y[i, r] = acc
    return y


class FeedForwardPolicy(BatchPolicy):
    """k feed-forward policies (stateless: ``reset`` only records nothing)."""

    def __init__(
        self,
        spec: dict[str, Any],
        obs_dim: int,
        act_dim: int,
        genomes: np.ndarray,
        action_low: np.ndarray | None,
        action_high: np.ndarray | None,
    ) -> None:
        self.k, self.obs_dim, self.act_dim = genomes.shape[0], obs_dim, act_dim
        self.output = spec["output"]
        self.bins = spec["bins"]
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []
        g = genomes.astype(np.float64)
        start = 0
        for n_in, n_out in layer_shapes(spec, obs_dim, act_dim):
            w = g[:, start : start + n_in * n_out].reshape(self.k, n_in, n_out)
            start += n_in * n_out
            b = g[:, start : start + n_out]
            start += n_out
            self.layers.append((np.ascontiguousarray(w), np.ascontiguousarray(b)))
        if self.output == "bins":
            if action_low is None or action_high is None:
                raise ValueError("a 'bins' output needs action_low and action_high")
            self.low = np.broadcast_to(np.asarray(action_low, np.float64), (act_dim,)).copy()
            self.high = np.broadcast_to(np.asarray(action_high, np.float64), (act_dim,)).copy()

    def reset(self, batch_shape: tuple[int, ...] = ()) -> None:
        """Nothing to reset: a feed-forward policy has no state."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        x, batch_shape = self._rows(obs)
        last = len(self.layers) - 1
        for layer, (w, b) in enumerate(self.layers):
            x = _dense(x, w, b, layer < last or self.output == "tanh")
        if self.output == "bins":
            best = x.reshape(self.k, x.shape[1], self.act_dim, self.bins).argmax(axis=-1)
            # evonet's order of operations: 1 / (bins - 1) * k * (high - low) + low
            x = (1.0 / (self.bins - 1)) * best * (self.high - self.low) + self.low
        return x.reshape(self.k, *batch_shape, self.act_dim)
