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
    """y[i, r] = f(b[i] + x[i, r] @ w[i]) for candidate i and row r (``b`` float64, ``w``
    float32 or float64: each weight is widened to float64, exactly, before its product).

    The sum over inputs runs in input order for every output unit (vectorised across output
    units, never re-associated), which is what makes results independent of the batch size.
    Four inputs are added per pass over the outputs, ``(((acc + x0 w0) + x1 w1) + x2 w2) +
    x3 w3``: the same additions in the same order as one input per pass, with a quarter of
    the loads and stores of the accumulators (a quarter less time on Humanoid's layers).
    """
    k, rows, n_in = x.shape
    n_out = w.shape[2]
    y = np.empty((k, rows, n_out))
    for i in range(k):
        for r in range(rows):
            acc = y[i, r]
            acc[:] = b[i]
            s = 0
            while s + 4 <= n_in:
                x0, x1, x2, x3 = x[i, r, s], x[i, r, s + 1], x[i, r, s + 2], x[i, r, s + 3]
                w0, w1, w2, w3 = w[i, s], w[i, s + 1], w[i, s + 2], w[i, s + 3]
                for o in range(n_out):
                    acc[o] = (((acc[o] + x0 * w0[o]) + x1 * w1[o]) + x2 * w2[o]) + x3 * w3[o]
                s += 4
            while s < n_in:
                xs, ws = x[i, r, s], w[i, s]
                for o in range(n_out):
                    acc[o] += xs * ws[o]
                s += 1
            if squash:
                for o in range(n_out):
                    acc[o] = tanh(acc[o])
    return y


@jit()
def _forward(x: np.ndarray, ws: tuple, bs: tuple, tanh_output: bool) -> np.ndarray:
    """Every layer's ``_dense`` in one compiled call: tanh hidden layers, then the output."""
    last = len(ws) - 1
    for layer in range(len(ws)):
        x = _dense(x, ws[layer], bs[layer], layer < last or tanh_output)
    return x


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
        # Weights keep a float32 genome's dtype: _dense widens each to float64 exactly as
        # it multiplies, so the numbers are those of float64 weights at half the memory
        # traffic (Humanoid's 40 candidates stream 25 MB of weights per step, not 50 MB).
        # Biases start the float64 sums, so they are widened here.
        g = genomes if genomes.dtype == np.float32 else genomes.astype(np.float64)
        start = 0
        for n_in, n_out in layer_shapes(spec, obs_dim, act_dim):
            w = g[:, start : start + n_in * n_out].reshape(self.k, n_in, n_out)
            start += n_in * n_out
            b = g[:, start : start + n_out].astype(np.float64)
            start += n_out
            self.layers.append((np.ascontiguousarray(w), np.ascontiguousarray(b)))
        # the layers as two tuples, so that one compiled call evaluates the whole net
        self._ws = tuple(w for w, _ in self.layers)
        self._bs = tuple(b for _, b in self.layers)
        if self.output == "bins":
            if action_low is None or action_high is None:
                raise ValueError("a 'bins' output needs action_low and action_high")
            self.low = np.broadcast_to(np.asarray(action_low, np.float64), (act_dim,)).copy()
            self.high = np.broadcast_to(np.asarray(action_high, np.float64), (act_dim,)).copy()

    def reset(self, batch_shape: tuple[int, ...] = ()) -> None:
        """Nothing to reset: a feed-forward policy has no state."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        x, batch_shape = self._rows(obs)
        return self._output(_forward(x, self._ws, self._bs, self.output == "tanh"), batch_shape)

    def act_row(self, x: np.ndarray) -> np.ndarray:
        """``act(x[None, None])[0, 0]`` of a one-candidate policy for one float64 observation
        [obs_dim] (C-contiguous): the same numbers without the shape checks and reshapes, for
        loops that step one episode at a time (PyBullet)."""
        y = _forward(x.reshape(1, 1, self.obs_dim), self._ws, self._bs, self.output == "tanh")
        return self._output(y, (1,)).reshape(self.act_dim)

    def _output(self, x: np.ndarray, batch_shape: tuple[int, ...]) -> np.ndarray:
        if self.output == "bins":
            best = x.reshape(self.k, x.shape[1], self.act_dim, self.bins).argmax(axis=-1)
            # evonet's order of operations: 1 / (bins - 1) * k * (high - low) + low
            x = (1.0 / (self.bins - 1)) * best * (self.high - self.low) + self.low
        return x.reshape(self.k, *batch_shape, self.act_dim)
