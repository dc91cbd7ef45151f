"""Double-pole throughput: env-steps/s per core for 40 candidates × 50 episodes, 3→10→1 net.

Measures, in one process pinned to one core (CPU time, so other load on a shared machine
does not count against it):

- the fused numba simulator (``cartpole/LongDoublePole``.evaluate, overheads included);
- a straightforward numpy version of the same workload, vectorised over the 2,000 systems
  (written here, as the baseline; it must agree with the simulator, which is checked);

and prints both and their ratio. The authors' C++ is not run here (it needs Cython, GSL and
their run script's gym, TensorFlow and old-SciPy imports); its figures, measured by hand on
one machine and day, are in docs/reference.md §2, and no ratio is printed against them.
Two workloads: the LQR reference genome (long episodes, ~1,000 steps: the steady state of a
good run) and fresh Xavier genomes (episodes of a few dozen steps: the start of a run, where
per-call costs show). Usage: ``python benchmarks/bench_double_pole.py [--repeats N] [--cpu C]``.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import time

import numpy as np

import es_tasks
from es_tasks import EvalConditions
from es_tasks.base import episode_stream
from es_tasks.cartpole.reference_controller import SPEC, lqr_genome
from es_tasks.policies import initial_genome, recurrent_weights
from es_tasks.streams import first_uniforms, seeded_uniforms

K, E, MAX_STEPS = 40, 50, 1000


def numpy_rollouts(genomes, initial, variant, max_steps=MAX_STEPS):
    """Straightforward numpy: all k × e systems advanced together, finished ones dropped."""
    wt, b = recurrent_weights(SPEC, 3, 1, genomes)  # [k, 3 + m, m], [k, m]
    k, e = len(genomes), len(initial)
    m1, m2 = variant.pole_masses
    l1, l2 = variant.half_lengths
    scale, offset = variant.force_affine
    s = np.tile(initial, (k, 1))  # [k·e, 6], system = i·e + j
    cand = np.repeat(np.arange(k), e)
    act = np.zeros((k * e, b.shape[1]))
    alive = np.arange(k * e)
    steps = np.zeros(k * e, np.int64)
    balanced = np.zeros(k * e, np.int64)
    g, mup, dt = -9.8, 2e-6, 0.01

    def acc(force, t1, t1d, t2, t2d):
        c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
        f1, f2 = mup * t1d / (l1 * m1), mup * t2d / (l2 * m2)
        fi1 = l1 * m1 * t1d * t1d * s1 + 0.75 * m1 * c1 * (f1 + g * s1)
        fi2 = l2 * m2 * t2d * t2d * s2 + 0.75 * m2 * c2 * (f2 + g * s2)
        xacc = (force + fi1 + fi2) / (m1 * (1 - 0.75 * c1 * c1) + m2 * (1 - 0.75 * c2 * c2) + 1.0)
        return xacc, -0.75 * (xacc * c1 + g * s1 + f1) / l1, -0.75 * (xacc * c2 + g * s2 + f2) / l2

    def deriv(y, force):
        a, b1, b2 = acc(force, y[:, 2], y[:, 3], y[:, 4], y[:, 5])
        return np.stack([y[:, 1], a, y[:, 3], b1, y[:, 5], b2], axis=1)

    for _ in range(max_steps):
        if alive.size == 0:
            break
        y = s[alive]
        obs = y[:, [0, 2, 4]] / np.array([4.8, 0.52, 0.52])
        x = np.concatenate([obs, act[alive]], axis=1)[:, None, :]  # [n, 1, 3 + m]
        z = (x @ wt[cand[alive]])[:, 0, :] + b[cand[alive]]
        a = np.tanh(z)
        act[alive] = a
        force = (a[:, -1] - offset) * scale
        for _ in range(2):
            k1 = deriv(y, force)
            k2 = deriv(y + dt / 2 * k1, force)
            k3 = deriv(y + dt / 2 * k2, force)
            k4 = deriv(y + dt * k3, force)
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s[alive] = y
        steps[alive] += 1
        fail = (np.abs(y[:, 0]) > 2.4) | (np.abs(y[:, 2]) > variant.failure_angle) | (
            np.abs(y[:, 4]) > variant.failure_angle
        )
        balanced[alive[~fail]] += 1
        alive = alive[~fail]
    return steps.reshape(k, e), balanced.reshape(k, e)


def best_rate(fn, repeats):
    """(best steps per CPU-second over ``repeats`` runs, result of the last run)."""
    best, out = 0.0, None
    for _ in range(repeats):
        t0 = time.process_time()
        out, steps = fn()
        best = max(best, steps / (time.process_time() - t0))
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cpu", type=int, default=None, help="pin to this core")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        cpu = args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        print(f"pinned to core {cpu}; rates are env-steps per CPU-second (shared machine)")
    task = es_tasks.make("cartpole/LongDoublePole")
    seeds, keys = np.arange(E), np.arange(K)
    initial = task.initial_states(seeds)
    rng = np.random.default_rng(0)
    workloads = {
        "LQR reference (long episodes)": np.repeat(lqr_genome()[None], K, axis=0),
        "Xavier genomes (short episodes)": np.stack(
            [initial_genome(SPEC, 3, 1, rng) for _ in range(K)]
        ),
    }
    warm = EvalConditions(episode_seeds=seeds[:1], noise_keys=keys[:1], max_steps=10)
    task.evaluate(workloads["LQR reference (long episodes)"][:1], SPEC, warm)  # compile / load
    for name, genomes in workloads.items():
        def fused(genomes=genomes):
            r = task.evaluate(genomes, SPEC, EvalConditions(episode_seeds=seeds, noise_keys=keys,
                              max_steps=MAX_STEPS))
            return r, int(r.steps.sum())

        def baseline(genomes=genomes):
            out = numpy_rollouts(genomes, initial, task.variant)
            return out, int(out[0].sum())

        fused_rate, result = best_rate(fused, args.repeats)
        numpy_rate, (np_steps, _) = best_rate(baseline, max(1, args.repeats // 2))
        agree = np.mean(np_steps == result.episode_steps)
        mean_len = result.episode_steps.mean()
        print(f"\n{name}: {K} × {E} episodes, mean length {mean_len:.0f} steps")
        print(f"  fused numba : {fused_rate / 1e6:6.2f} M env-steps/s per core")
        print(f"  numpy       : {numpy_rate / 1e6:6.2f} M env-steps/s per core "
              f"(same episode lengths in {agree:.1%} of episodes)")
        print(f"  fused / numpy               {fused_rate / numpy_rate:6.2f}x")
    streams_ratio(args.repeats)


def streams_ratio(repeats: int) -> None:
    """The per-episode draws of one generation (41 ids × 50 episodes: the observation-sampling
    draw; 50 initial states), through numpy Generators as before and through es_tasks.streams,
    which must give the same numbers."""
    keys = np.arange(41, dtype=np.int64) * 7919 + 11
    seeds = np.random.default_rng(1).integers(0, 2**63 - 1, E)
    low = np.array([-2.4, -1.0, -0.2, -1.5, -0.1, -1.5])

    def generators():
        first = [[episode_stream(k, s).random() for s in seeds] for k in keys]
        initial = [np.random.default_rng(int(s)).uniform(low, -low) for s in seeds]
        return np.array(first), np.array(initial)

    def fast():
        return first_uniforms(keys, seeds), seeded_uniforms(seeds, low, -low)

    fast()  # compile / load
    times = {}
    for name, fn in (("numpy Generators", generators), ("es_tasks.streams", fast)):
        best = float("inf")
        for _ in range(repeats):
            t0 = time.process_time()
            out = fn()
            best = min(best, time.process_time() - t0)
        times[name] = (best, out)
    same = all(np.array_equal(a, b) for a, b in zip(times["numpy Generators"][1],
                                                    times["es_tasks.streams"][1], strict=True))
    slow, quick = times["numpy Generators"][0], times["es_tasks.streams"][0]
    print(f"\nper-episode draws of one generation (41 × {E} streams, {E} initial states): "
          f"identical: {same}")
    print(f"  numpy Generators : {1e3 * slow:7.2f} ms CPU")
    print(f"  es_tasks.streams : {1e3 * quick:7.2f} ms CPU   ({slow / quick:5.1f}x)")


if __name__ == "__main__":
    main()
