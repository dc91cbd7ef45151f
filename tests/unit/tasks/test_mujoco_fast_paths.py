"""The MuJoCo evaluation's fast paths give the numbers of the straightforward computation.

- ``feedforward._dense`` adds four inputs per pass over the output units; for every input
  count (remainders 0–3 included), output count, float32 or float64 weights and squashing,
  it equals a plain Python loop that forms each unit's sum as ``b + x0 w0 + x1 w1 + …`` one
  IEEE product and one addition at a time (no fused multiply-add, no re-association);
- a whole ``evaluate`` of a batch (policy rebuilds for the small nets, one policy per
  candidate for the Humanoid's 2 × 256) equals the evaluation of each candidate alone, float
  for float, in returns, step counts, behaviour and the normaliser's sums: nothing a fast
  path shares between the rows of a batch leaks into another row.
"""

from __future__ import annotations

import numpy as np
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.normaliser import RunningStats
from es_tasks.policies import initial_genome
from es_tasks.policies.activation import tanh
from es_tasks.policies.feedforward import _dense


def _dense_reference(x: np.ndarray, w: np.ndarray, b: np.ndarray, squash: bool) -> np.ndarray:
    """y[i, r, o] = f(b[i, o] + Σ_s x[i, r, s] · w[i, s, o]) summed in input order, in Python
    floats (IEEE double: each product and each sum rounded on its own)."""
    k, rows, n_in = x.shape
    n_out = w.shape[2]
    y = np.empty((k, rows, n_out))
    for i in range(k):
        for r in range(rows):
            xs = x[i, r].tolist()
            for o in range(n_out):
                column = w[i, :, o].astype(np.float64).tolist()
                acc = float(b[i, o])
                for s in range(n_in):
                    acc = acc + xs[s] * column[s]
                y[i, r, o] = tanh(acc) if squash else acc
    return y


@pytest.mark.parametrize("n_in", [1, 2, 3, 4, 5, 7, 8, 11, 17])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_dense_equals_the_sequential_sum(n_in: int, dtype: type) -> None:
    rng = np.random.default_rng(n_in)
    k, rows, n_out = 2, 3, 13
    # wide ranges of magnitude, so that any other order of the additions rounds differently
    x = rng.standard_normal((k, rows, n_in)) * 10.0 ** rng.uniform(-3, 3, (k, rows, n_in))
    w = rng.standard_normal((k, n_in, n_out)) * 10.0 ** rng.uniform(-3, 3, (k, n_in, n_out))
    w = w.astype(dtype)
    b = rng.standard_normal((k, n_out))
    for squash in (False, True):
        np.testing.assert_array_equal(_dense(x, w, b, squash), _dense_reference(x, w, b, squash))


def test_dense_equals_the_sequential_sum_on_humanoid_layers() -> None:
    rng = np.random.default_rng(5)
    for n_in, n_out in [(348, 256), (256, 17)]:
        x = rng.standard_normal((1, 1, n_in)) * 3.0
        w = (rng.standard_normal((1, n_in, n_out)) * 0.3).astype(np.float32)
        b = rng.standard_normal((1, n_out))
        np.testing.assert_array_equal(_dense(x, w, b, True), _dense_reference(x, w, b, True))


@pytest.mark.parametrize(("name", "spread", "max_steps"), [
    ("Hopper", 0.3, 200),  # bins, falls at different steps: rows drop out, policy rebuilds
    ("Ant", 0.05, 60),  # contact forces in the observation and the reward
    ("Humanoid", 0.02, 40),  # one policy per candidate
])  # fmt: skip
def test_batch_equals_each_candidate_alone(name: str, spread: float, max_steps: int) -> None:
    task = es_tasks.make(f"mujoco/{name}")
    spec = task.settings["policy"]
    rng = np.random.default_rng(7)
    base = initial_genome(spec, task.obs_dim, task.act_dim, rng)
    k = 4
    genomes = base + spread * rng.standard_normal((k, base.size)).astype(np.float32)
    stats = RunningStats(task.obs_dim)
    stats.merge(rng.normal(size=task.obs_dim), 2.0 + rng.random(task.obs_dim), 2.0)
    seeds = rng.integers(0, 1000, size=(k, 2))  # two episodes per candidate, its own seeds
    keys = np.arange(k) + 50

    def evaluate(rows: slice):
        conditions = EvalConditions(
            episode_seeds=seeds[rows], noise_keys=keys[rows], max_steps=max_steps,
            action_noise=0.05, normaliser=stats.normaliser(), obs_sample_probability=0.5,
        )  # fmt: skip
        return task.evaluate(genomes[rows], spec, conditions)

    batch = evaluate(slice(None))
    assert batch.obs_count.sum() > 0  # some episodes fed the statistics
    fields = ("episode_returns", "episode_steps", "behaviour", "obs_sum", "obs_sumsq",
              "obs_count")  # fmt: skip
    for i in range(k):
        alone = evaluate(slice(i, i + 1))
        for field in fields:
            np.testing.assert_array_equal(
                getattr(alone, field)[0],
                getattr(batch, field)[i],
                err_msg=f"{field} of candidate {i}",
            )
    if name == "Hopper":
        assert len(set(batch.episode_steps.ravel().tolist())) > 2  # rows ended apart
