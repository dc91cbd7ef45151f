"""Wieland's double-pole cart equations, integrated as the authors' ``dpole.cpp`` does.

State ``(x, ẋ, θ1, θ̇1, θ2, θ̇2)``; poles on passive hinges with friction ``mup``; the cart's
track friction (``MUC`` in the C++) is defined there but unused, so it is absent here. With the
equations' sign convention gravity is ``g = −9.8`` and a positive force pushes the cart towards
+x. One control step = two RK4 substeps of 0.01 s (0.02 s), the force held constant.

The arithmetic follows ``dpole.cpp`` operation by operation; sin and cos are fdlibm's
polynomials (within 1 ulp of libm, see below), so results agree with the C++ to within a few
ulps per step rather than bit for bit. Many systems advance together, stage by stage
(``control_step``), which lets the processor overlap their independent dependency chains.
"""

from __future__ import annotations

import numpy as np

from es_tasks._jit import jit

DT = 0.01  # RK4 step (s)
SUBSTEPS = 2  # RK4 steps per control step of 0.02 s
GRAVITY = -9.8
CART_MASS = 1.0
HINGE_FRICTION = 0.000002


# Minimax coefficients of fdlibm's __kernel_sin / __kernel_cos (Sun Microsystems, 1993), accurate
# to 1 ulp on [-pi/4, pi/4]. Poles that have not failed stay within ±0.63 rad, so the libm call
# (which costs ~15 ns, and 32 of them per control step) is only the fallback.
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_POLY_RANGE = 0.785


@jit(inline="always")
def sin(x):
    """sin(x) within 1 ulp: fdlibm's polynomial on |x| ≤ 0.785, libm beyond."""
    if not abs(x) <= _POLY_RANGE:
        return np.sin(x)
    z = x * x
    return x + z * x * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))


@jit(inline="always")
def cos(x):
    """cos(x) within 1 ulp: fdlibm's polynomial on |x| ≤ 0.785, libm beyond."""
    if not abs(x) <= _POLY_RANGE:
        return np.cos(x)
    z = x * x
    return 1.0 - (0.5 * z - z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))


@jit(inline="always")
def accelerations(force, th1, th1d, th2, th2d, phys):
    """(ẍ, θ̈1, θ̈2) for the applied ``force``; ``phys`` = (m1, m2, l1, l2), l the half-lengths."""
    m1, m2, l1, l2 = phys
    c1 = cos(th1)
    s1 = sin(th1)
    gs1 = GRAVITY * s1
    c2 = cos(th2)
    s2 = sin(th2)
    gs2 = GRAVITY * s2
    ml1 = l1 * m1
    ml2 = l2 * m2
    t1 = HINGE_FRICTION * th1d / ml1
    t2 = HINGE_FRICTION * th2d / ml2
    fi1 = (ml1 * th1d * th1d * s1) + (0.75 * m1 * c1 * (t1 + gs1))
    fi2 = (ml2 * th2d * th2d * s2) + (0.75 * m2 * c2 * (t2 + gs2))
    mi1 = m1 * (1 - (0.75 * c1 * c1))
    mi2 = m2 * (1 - (0.75 * c2 * c2))
    xacc = (force + fi1 + fi2) / (mi1 + mi2 + CART_MASS)
    th1acc = -0.75 * (xacc * c1 + gs1 + t1) / l1
    th2acc = -0.75 * (xacc * c2 + gs2 + t2) / l2
    return xacc, th1acc, th2acc


@jit(inline="always")
def control_step(force, state, phys, acc, vel):
    """Advance L systems by one 0.02 s control step: two RK4 steps of ``DT``, force held.

    ``force`` [L] (N); ``state`` [6, L] (rows x, ẋ, θ1, θ̇1, θ2, θ̇2), updated in place; ``phys``
    as for ``accelerations``; ``acc`` [3, 4, L] and ``vel`` [3, 3, L] are work arrays (no
    allocation per step). The L systems advance stage by stage in lockstep: their dependency
    chains are independent, so the processor overlaps them. Per system, the arithmetic is
    ``dpole.cpp``'s ``rk4`` operation by operation (intermediate cart positions
    are not formed: no slope depends on x).
    """
    hh = DT * 0.5
    h6 = DT / 6.0
    lanes = force.shape[0]
    for _ in range(SUBSTEPS):
        for n in range(lanes):  # slope at the start
            acc[0, 0, n], acc[1, 0, n], acc[2, 0, n] = accelerations(
                force[n], state[2, n], state[3, n], state[4, n], state[5, n], phys)
        for stage in range(3):  # the two midpoint estimates, then the end point
            h = DT if stage == 2 else hh
            for n in range(lanes):
                xd, t1, t1d = state[1, n], state[2, n], state[3, n]
                t2, t2d = state[4, n], state[5, n]
                if stage == 0:  # positions move with the state's own velocities
                    p1, p2 = t1d, t2d
                else:  # ... then with the previous estimate's velocities
                    p1, p2 = vel[1, stage - 1, n], vel[2, stage - 1, n]
                vel[0, stage, n] = xd + h * acc[0, stage, n]
                vel[1, stage, n] = t1d + h * acc[1, stage, n]
                vel[2, stage, n] = t2d + h * acc[2, stage, n]
                acc[0, stage + 1, n], acc[1, stage + 1, n], acc[2, stage + 1, n] = accelerations(
                    force[n], t1 + h * p1, vel[1, stage, n], t2 + h * p2, vel[2, stage, n],
                    phys)
        for n in range(lanes):
            a, v = acc, vel
            x, xd, t1, t1d, t2, t2d = (state[0, n], state[1, n], state[2, n], state[3, n],
                                       state[4, n], state[5, n])
            # the C++ accumulates the two midpoint slopes (dym += dyt) before combining
            state[0, n] = x + h6 * (xd + v[0, 2, n] + 2.0 * (v[0, 1, n] + v[0, 0, n]))
            state[1, n] = xd + h6 * (a[0, 0, n] + a[0, 3, n] + 2.0 * (a[0, 2, n] + a[0, 1, n]))
            state[2, n] = t1 + h6 * (t1d + v[1, 2, n] + 2.0 * (v[1, 1, n] + v[1, 0, n]))
            state[3, n] = t1d + h6 * (a[1, 0, n] + a[1, 3, n] + 2.0 * (a[1, 2, n] + a[1, 1, n]))
            state[4, n] = t2 + h6 * (t2d + v[2, 2, n] + 2.0 * (v[2, 1, n] + v[2, 0, n]))
            state[5, n] = t2d + h6 * (a[2, 0, n] + a[2, 3, n] + 2.0 * (a[2, 2, n] + a[2, 1, n]))
