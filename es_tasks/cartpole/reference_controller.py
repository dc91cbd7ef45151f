"""A hand-designed genome that balances the long double pole: a known-good reference policy.

It is an LQR state feedback F = −K s (discrete-time LQR on the linearised default physics at
0.02 s, Q = diag(1, 0.1, 10, 1, 10, 1), R = 1) built into evonet's fully recurrent 3 → 10 → 1
network: three hidden units hold ε · obs(t − 1) (ε = 0.05, linear regime of tanh), so the
output unit, which sees obs(t) and the previous hidden activations, can form the finite-
difference velocities (obs(t) − obs(t − 1)) / 0.02 s. Observations are scaled back to metres and
radians, and the tanh output stands for F / 10 N. It survives about two thirds of the
default task on average (most failures come from the first step, where the missing previous
observation reads as a large velocity); tests and benchmarks use it as a policy that keeps
episodes long.
"""

from __future__ import annotations

import numpy as np

from es_tasks.base import GENOME_DTYPE

LQR_GAINS = (0.81109904, 2.01177945, 154.98403038, 40.60986274, -142.20123985, -26.16853829)
SPEC = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}
_EPS = 0.05
_DT = 0.02
_OBS_SCALE = np.array([4.8, 0.52, 0.52])
_FORCE = 10.0


def lqr_genome() -> np.ndarray:
    """The reference genome (float32 [165]) for ``SPEC`` on ``cartpole/LongDoublePole``."""
    n_in, hidden = 3, SPEC["hidden"]
    m = hidden + 1
    k = np.asarray(LQR_GAINS)
    k_pos, k_vel = k[[0, 2, 4]], k[[1, 3, 5]]
    w = np.zeros((m, n_in + m))
    for c in range(n_in):
        w[c, c] = _EPS  # hidden unit c remembers observation c
    w[hidden, :n_in] = -(k_pos + k_vel / _DT) * _OBS_SCALE / _FORCE
    w[hidden, n_in : 2 * n_in] = (k_vel / _DT) * _OBS_SCALE / _FORCE / _EPS
    return np.concatenate([np.zeros(m), w.ravel()]).astype(GENOME_DTYPE)
