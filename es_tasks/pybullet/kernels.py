"""The arithmetic of one PyBullet control step as compiled numba code: observation, reward
terms, termination, and the next action of a feed-forward policy.

:meth:`BulletWalker._calc_state` and :meth:`BulletWalker.step` are the readable reference;
the functions here compute the same numbers, operation by operation, so that
:class:`~es_tasks.pybullet.episode.FastEpisodes` costs one compiled call per step instead of
dozens of Python float operations (the Python around ``stepSimulation`` was 40–60 % of a
step; docs/speed.md). What makes them bit-identical:

- Python float arithmetic and numba's (fastmath off) are both IEEE double operations; libm's
  sin, cos, atan2 are the same functions; float32 values are rounded the same way;
- means are :func:`numpy_sum` (NumPy's pairwise order) over the same values;
- NumPy's 2-vector ``dot`` and 3 × 3 ``dot`` go to BLAS, whose kernels may fuse a multiply
  and an add (OpenBLAS does on FMA CPUs). :func:`blas_modes` finds out, by comparing with
  NumPy, whether this machine's BLAS computes them fused, plainly, or in neither of the two
  ways (then the fast path is not used at all);
- NumPy 2 rounds ``float32 + Python float`` in float32 (NEP 50): the Humanoid's height test
  (its reference height is a Python float) runs in float32, the others' in float64;
- Python's ``min``/``max`` and NumPy's ``minimum``/``maximum`` are reproduced with their
  NaN behaviour (:func:`py_max`, :func:`np_maximum`).

The alive and fall rules and the reward functions are those of :mod:`~es_tasks.pybullet.robots`
and :mod:`~es_tasks.pybullet.rewards`, chosen by a code (:data:`ALIVE_CODES`,
:data:`REWARD_CODES`); a rule without a code keeps the Python path.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from es_tasks._jit import jit
from es_tasks.normaliser import normalise_into
from es_tasks.policies.feedforward import _forward
from es_tasks.pybullet import rewards, robots
from es_tasks.pybullet.pairwise import numpy_sum_array

TARGET_X, TARGET_Y = 1e3, 0.0  # as world.TARGET_X, TARGET_Y (0 - y is 0.0 - y)
DT = 0.0165 / 4 * 4  # world.DT (TIMESTEP * FRAME_SKIP)
LIMIT_F32 = float(np.float32(0.99))
HUMANOID_FEET_STEPS = rewards.FEET_STEPS

# alive rules (robots.py) and fall rules; 0: none
ALIVE_CODES = {robots._upright: 1, robots._cheetah: 2, robots._ant: 3, robots._humanoid: 4}
FALL_CODES = {None: 0, robots.cheetah_es_fallen: 1}
REWARD_CODES = {
    rewards.rl_reward: 0,
    rewards.progress_reward: 1,
    rewards.half_cheetah_es: 2,
    rewards.ant_es: 3,
    rewards.humanoid_es_table3: 4,
    rewards.humanoid_es_feet_cost: 5,
}
PYTHON_REWARD = -1  # the reward is computed in Python from the terms
# humanoid_es ("text"): all but the heading cost here (into ep[EP_REWARD], not the total); the
# heading needs NumPy's arctan2 (SIMD, not libm's), applied to the episode's angles at its end
HEADING_REWARD = 6

# layout of the float64 episode array ``ep``
EP_INITIAL_Z, EP_POTENTIAL, EP_TOTAL, EP_STEPS, EP_TORSO_X, EP_TORSO_Y = range(6)
EP_ANGLE, EP_DIST, EP_REWARD, EP_SIZE = 6, 7, 8, 9
# layout of the float64 terms array (StepTerms' fields, in order)
(T_ALIVE, T_PROGRESS, T_ELECTRICITY, T_LIMIT_COST, T_AT_LIMIT, T_MEAN_SQ, T_ANGLE,
 T_EXCESS, T_SIZE) = range(9)  # fmt: skip


@intrinsic
def fma(typingctx, a, b, c):
    """a·b + c rounded once (LLVM's ``llvm.fma.f64``), as a fused BLAS kernel computes it."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fnty = ir.FunctionType(double, [double, double, double])
        fn = builder.module.declare_intrinsic("llvm.fma", [double], fnty)
        return builder.call(fn, args)

    return sig, codegen


@jit(inline="always")
def py_max(a, b):
    """Python's ``max(a, b)`` on floats: ``b`` only when ``b > a`` (NaN ``a`` stays)."""
    return b if b > a else a


@jit(inline="always")
def py_min(a, b):
    """Python's ``min(a, b)`` on floats: ``b`` only when ``b < a``."""
    return b if b < a else a


@jit(inline="always")
def np_clip(v, low, high):
    """``np.minimum(np.maximum(v, low), high)``: NaN propagates."""
    if v != v:
        return v
    return min(max(v, low), high)


@jit(inline="always")
def dot2(a: float, b: float, fused: bool) -> float:
    """``np.array([a, b]).dot([a, b])`` as this machine's BLAS computes it."""
    if fused:
        return 0.0 + fma(b, b, a * a)
    return 0.0 + (a * a + b * b)


@jit(inline="always")
def gemv_row(a0: float, a1: float, a2: float, x0: float, x1: float, x2: float,
             fused: bool) -> float:  # fmt: skip
    """One row of ``np.dot(matrix 3×3, vector 3)`` as this machine's BLAS computes it."""
    if fused:
        return fma(a2, x2, fma(a0, x0, a1 * x1))
    return (a0 * x0 + a1 * x1) + a2 * x2


@jit()
def probe(values: np.ndarray, fused_dot: bool, fused_rot: bool, out: np.ndarray) -> None:
    """dot2 of values[i, 0:2] into out[i, 0]; the heading rotation of values[i, 3:6] by
    yaw values[i, 2] into out[i, 1:4] (for :func:`blas_modes`)."""
    for i in range(values.shape[0]):
        out[i, 0] = dot2(values[i, 0], values[i, 1], fused_dot)
        yaw = values[i, 2]
        c, s = math.cos(-yaw), math.sin(-yaw)
        x0, x1, x2 = values[i, 3], values[i, 4], values[i, 5]
        out[i, 1] = gemv_row(c, -s, 0.0, x0, x1, x2, fused_rot)
        out[i, 2] = gemv_row(s, c, 0.0, x0, x1, x2, fused_rot)
        out[i, 3] = gemv_row(0.0, 0.0, 1.0, x0, x1, x2, fused_rot)


@functools.lru_cache(maxsize=1)
def blas_modes() -> tuple[bool, bool] | None:
    """(fused dot, fused rotation) matching NumPy's BLAS here, or None if no mode matches."""
    rng = np.random.default_rng(12345)
    n = 256
    values = np.empty((n, 6))
    values[:, 0] = -rng.normal(size=n) * 10.0 ** rng.uniform(-3, 1, n)  # 0 - y
    values[:, 1] = 1e3 - rng.normal(size=n) * 10.0 ** rng.uniform(-3, 2, n)  # 1000 - x
    values[:, 2] = rng.uniform(-4, 4, n)
    values[:, 3:] = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 1, (n, 3))
    dots = np.array([np.array([a, b]).dot(np.array([a, b])) for a, b in values[:, :2]])
    rotated = np.empty((n, 3))
    for i, (yaw, *speed) in enumerate(values[:, 2:].tolist()):
        cos, sin = math.cos(-yaw), math.sin(-yaw)
        rotated[i] = np.dot(np.array([[cos, -sin, 0], [sin, cos, 0], [0, 0, 1]]), speed)
    modes = []
    for column, expected in ((slice(0, 1), dots[:, None]), (slice(1, 4), rotated)):
        found = None
        for fused in (True, False):
            out = np.empty((n, 4))
            probe(values, fused, fused, out)
            if np.array_equal(out[:, column], expected):
                found = fused
                break
        if found is None:
            return None
        modes.append(found)
    return modes[0], modes[1]


@jit()
def observe(
    vals, nj: int, nl: int, base_slot: int, floor_x: float, floor_y: float,
    lower: np.ndarray, span: np.ndarray, feet_seen: np.ndarray, ep: np.ndarray,
    fused_dot: bool, fused_rot: bool, raw: np.ndarray, obs: np.ndarray,
) -> int:  # fmt: skip
    """``BulletWalker._calc_state`` on the reads ``vals``: one flat tuple of floats, pybullet's
    tuples unpacked as they come (the fewest Python operations per step): (position, speed)
    of each of the ``nj`` joints, (x, y, z) of each of the ``nl`` links' centres of mass, the
    torso's position, roll-pitch-yaw and velocity, then 1.0 or 0.0 for each foot on the floor.

    Writes the unclipped float32 values as doubles to ``raw``, the clipped observation to
    ``obs``, the torso (x, y), angle to target and distance to ``ep``; returns the number of
    joints at a limit.
    """
    t = 2 * nj + 3 * nl  # start of the torso block
    px, py, pz = vals[t], vals[t + 1], vals[t + 2]
    roll, pitch, yaw = vals[t + 3], vals[t + 4], vals[t + 5]
    n_parts = nl + (1 if base_slot >= 0 else 0) + 1
    xs = np.empty(n_parts)
    ys = np.empty(n_parts)
    k = 0
    for i in range(nl):
        if i == base_slot:
            xs[k], ys[k] = px, py
            k += 1
        xs[k], ys[k] = vals[2 * nj + 3 * i], vals[2 * nj + 3 * i + 1]
        k += 1
    if base_slot >= nl:
        xs[k], ys[k] = px, py
        k += 1
    xs[k], ys[k] = floor_x, floor_y
    x = numpy_sum_array(xs, 0, n_parts) / n_parts
    y = numpy_sum_array(ys, 0, n_parts) / n_parts
    ep[EP_TORSO_X], ep[EP_TORSO_Y] = px, py
    ty, tx = TARGET_Y - y, TARGET_X - x
    ep[EP_DIST] = math.sqrt(dot2(ty, tx, fused_dot))
    angle = math.atan2(ty, tx) - yaw
    ep[EP_ANGLE] = angle
    cos, sin = math.cos(-yaw), math.sin(-yaw)
    s0, s1, s2 = vals[t + 6], vals[t + 7], vals[t + 8]
    vx = gemv_row(cos, -sin, 0.0, s0, s1, s2, fused_rot)
    vy = gemv_row(sin, cos, 0.0, s0, s1, s2, fused_rot)
    vz = gemv_row(0.0, 0.0, 1.0, s0, s1, s2, fused_rot)
    raw[0] = np.float32(pz - ep[EP_INITIAL_Z])
    raw[1] = np.float32(math.sin(angle))
    raw[2] = np.float32(math.cos(angle))
    raw[3] = np.float32(0.3 * vx)
    raw[4] = np.float32(0.3 * vy)
    raw[5] = np.float32(0.3 * vz)
    raw[6] = np.float32(roll)
    raw[7] = np.float32(pitch)
    at_limit = 0
    for j in range(nj):
        p = np.float32(2 * (vals[2 * j] - lower[j]) / span[j] - 1.0)
        raw[8 + 2 * j] = p
        raw[9 + 2 * j] = np.float32(0.1 * vals[2 * j + 1])
        if abs(np.float64(p)) > LIMIT_F32:
            at_limit += 1
    for f in range(feet_seen.shape[0]):
        raw[8 + 2 * nj + f] = np.float32(feet_seen[f])
    for c in range(raw.shape[0]):
        obs[c] = np_clip(np.float32(raw[c]), np.float32(-5), np.float32(5))
    return at_limit


@jit(inline="always")
def _above(z64: float, z32: np.float32, use32: bool, threshold: float) -> bool:
    """``z > threshold``: in float64, or in float32 where ``z`` is NumPy's float32."""
    return z32 > np.float32(threshold) if use32 else z64 > threshold


@jit(inline="always")
def _alive(code: int, z64: float, z32: np.float32, use32: bool, pitch: float,
           feet: np.ndarray) -> float:  # fmt: skip
    """``RobotSpec.alive_bonus`` of the robots' rules (robots.py)."""
    if code == 1:  # _upright
        return 1.0 if _above(z64, z32, use32, 0.8) and abs(pitch) < 1.0 else -1.0
    if code == 2:  # _cheetah
        touching = feet[1] != 0 or feet[2] != 0 or feet[4] != 0 or feet[5] != 0
        return 1.0 if abs(pitch) < 1.0 and not touching else -1.0
    if code == 3:  # _ant
        return 1.0 if _above(z64, z32, use32, 0.26) else -1.0
    return 2.0 if _above(z64, z32, use32, 0.78) else -1.0  # _humanoid


@jit(inline="always")
def _reward(code: int, terms: np.ndarray, feet_now: np.ndarray, step: int) -> float:
    """The reward functions of :mod:`~es_tasks.pybullet.rewards`, in their order of sums."""
    progress, limit_cost = terms[T_PROGRESS], terms[T_LIMIT_COST]
    if code == 0:  # rl_reward (+ feet_collision 0.0)
        return terms[T_ALIVE] + progress + terms[T_ELECTRICITY] + limit_cost + 0.0
    if code == 1:  # progress_reward
        return progress
    if code == 2:  # half_cheetah_es
        return progress + limit_cost
    if code == 3:  # ant_es
        return progress + 0.01 + (-0.01 * terms[T_MEAN_SQ]) + limit_cost
    if code == HEADING_REWARD:  # humanoid_es before its last term, −0.1 · |heading|
        return progress + 0.75 + (-10.0 * terms[T_EXCESS]) + limit_cost
    angle = terms[T_ANGLE]
    angle_cost = (angle * angle) * -0.1
    if code == 4:  # humanoid_es_table3
        return progress + 0.75 + (-10.0 * terms[T_EXCESS]) + limit_cost + angle_cost
    # humanoid_es_feet_cost
    right, left = feet_now[0], feet_now[1]
    feet_cost = 0.0
    if right == 0.0 and left == 0.0:
        feet_cost -= 1.0
    if right > 0.0 and left > 0.0:
        feet_cost -= 0.33
    if step < HUMANOID_FEET_STEPS:
        progress = py_min(py_max(progress, -1.0), 1.0)
    return progress + 1.0 + feet_cost + limit_cost + angle_cost


@jit()
def step_terms(
    at_limit: int, pitch: float, raw: np.ndarray, obs: np.ndarray, action: np.ndarray,
    feet_seen: np.ndarray, feet_now: np.ndarray, ep: np.ndarray, costs: np.ndarray,
    codes: np.ndarray, work: np.ndarray, terms: np.ndarray,
) -> bool:  # fmt: skip
    """``BulletWalker.step`` after :func:`observe`: the terms (into ``terms``), the reward of
    code ``codes[2]`` (into ``ep``, added to the episode's total unless the code is
    :data:`PYTHON_REWARD`), the step count; then ``feet_seen`` takes ``feet_now``. Returns
    whether the episode ends.

    ``costs``: electricity, stall-torque and joints-at-limit weights; ``codes``: alive rule,
    fall rule, reward, whether a fall ends the episode, whether the height is float32.
    """
    alive_code, fall_code, reward_code, terminates, z32_height = (
        codes[0], codes[1], codes[2], codes[3], codes[4]
    )
    initial_z = ep[EP_INITIAL_Z]
    z64 = np.float64(obs[0]) + initial_z
    z32 = obs[0] + np.float32(initial_z)
    use32 = z32_height != 0
    alive = _alive(alive_code, z64, z32, use32, pitch, feet_seen)
    if fall_code == 0:
        fallen = terminates != 0 and alive < 0
    else:  # cheetah_es_fallen
        touching = feet_seen[1] > 0 or feet_seen[2] > 0 or feet_seen[4] > 0 or feet_seen[5] > 0
        low = z32 < np.float32(0.3) if use32 else z64 < 0.3
        fallen = low or abs(pitch) > 1.0 or touching
    finite = True
    for c in range(raw.shape[0]):
        if raw[c] != raw[c]:
            finite = False
    step = int(ep[EP_STEPS])
    ep[EP_STEPS] = step + 1
    potential_old = ep[EP_POTENTIAL]
    ep[EP_POTENTIAL] = -ep[EP_DIST] / DT
    n = action.shape[0]
    for i in range(n):
        work[i] = action[i] * action[i]
        work[n + i] = abs(action[i] * raw[9 + 2 * i])
        p = raw[8 + 2 * i]
        work[2 * n + i] = py_max(abs(py_min(py_max(p, -5.0), 5.0)) - 1.0, 0.0)
    mean_sq = numpy_sum_array(work, 0, n) / n
    mean_power = numpy_sum_array(work, n, 2 * n) / n
    electricity = costs[0] * mean_power
    electricity += costs[1] * mean_sq
    terms[T_ALIVE] = alive
    terms[T_PROGRESS] = ep[EP_POTENTIAL] - potential_old
    terms[T_ELECTRICITY] = electricity
    terms[T_LIMIT_COST] = costs[2] * at_limit
    terms[T_AT_LIMIT] = at_limit
    terms[T_MEAN_SQ] = mean_sq
    terms[T_ANGLE] = ep[EP_ANGLE]
    terms[T_EXCESS] = numpy_sum_array(work, 2 * n, 3 * n)
    if reward_code != PYTHON_REWARD:
        reward = _reward(reward_code, terms, feet_now, step)
        ep[EP_REWARD] = reward
        if reward_code != HEADING_REWARD:
            ep[EP_TOTAL] += reward
    for f in range(feet_now.shape[0]):
        feet_seen[f] = feet_now[f]
    return fallen or not finite


@jit()
def act(
    obs: np.ndarray, sampled: bool, obs_sum: np.ndarray, obs_sumsq: np.ndarray,
    normalised: bool, mean: np.ndarray, std: np.ndarray, clip: float, ws: tuple, bs: tuple,
    tanh_output: bool, noise: np.ndarray, torque_scale: np.ndarray, action: np.ndarray,
    torques: np.ndarray,
) -> None:  # fmt: skip
    """One step of ``PybulletTask._episode`` before the simulator: the statistics of ``obs``
    (if sampled), the normalised input, the feed-forward policy's output plus ``noise`` into
    ``action`` and ``BulletWalker.apply``'s torques into ``torques``."""
    d = obs.shape[0]
    x = np.empty((1, 1, d))
    for c in range(d):
        v = np.float64(obs[c])
        if sampled:
            obs_sum[c] += v
            obs_sumsq[c] += v * v
        x[0, 0, c] = v
    if normalised:
        normalise_into(x[0, 0], mean, std, clip, x[0, 0])
    y = _forward(x, ws, bs, tanh_output)
    for a in range(action.shape[0]):
        action[a] = y[0, 0, a] + noise[a]
        torques[a] = torque_scale[a] * np_clip(action[a], -1.0, 1.0)


# layout of the int64 ``codes`` array of :func:`advance`
(C_ALIVE, C_FALL, C_REWARD, C_TERMINATES, C_Z32, C_JOINTS, C_LINKS, C_BASE_SLOT, C_FUSED_DOT,
 C_FUSED_ROT, C_TANH, C_NORMALISED, C_SIZE) = range(13)  # fmt: skip
# layout of the float64 ``consts`` array: floor (x, y), cost weights, normaliser clip, the
# robot's fixed reference height (used where codes[C_Z32], i.e. the spec has one)
K_FLOOR_X, K_FLOOR_Y, K_ELECTRICITY, K_STALL, K_LIMIT, K_CLIP, K_INITIAL_Z, K_SIZE = range(8)


@jit()
def advance(
    vals, consts: np.ndarray, codes: np.ndarray, geom: np.ndarray, feet: np.ndarray,
    ep: np.ndarray, scratch: np.ndarray, obs: np.ndarray, stats: np.ndarray,
    norm: np.ndarray, noise: np.ndarray, t: int, max_steps: int, ws: tuple, bs: tuple,
    sampled: bool,
) -> bool:  # fmt: skip
    """Control step ``t`` of an episode from the reads ``vals`` (see :func:`observe`): ``t``
    = 0 is the reset (:meth:`BulletWalker.reset` after its physics: the episode arrays
    cleared, the observation and potential), ``t`` > 0 the step after the ``t``-th
    ``stepSimulation`` (observation, terms, reward, termination); then, if the episode goes on
    (``t < max_steps``, not done), the action and torques of step ``t`` with the noise
    ``noise[t % CHUNK]`` (a block of :meth:`ActionNoise.chunk`).

    ``geom``: joint lower limits, ranges, torque scales [3, n]; ``feet``: contacts the
    observation sees, contacts after this step [2, feet]; ``scratch``: raw values [obs_dim],
    action [n], torques [n], terms, work [3 n]; ``stats``: observation sum, sum of squares;
    ``norm``: mean, std."""
    n, d = geom.shape[1], obs.shape[0]
    raw = scratch[:d]
    action = scratch[d : d + n]
    torques = scratch[d + n : d + 2 * n]
    terms = scratch[d + 2 * n : d + 2 * n + T_SIZE]
    work = scratch[d + 2 * n + T_SIZE : d + 5 * n + T_SIZE]
    nj, nl = codes[C_JOINTS], codes[C_LINKS]
    if t == 0:
        feet[:] = 0.0
        ep[:] = 0.0
        # the spec's reference height, else the torso's height at reset (raw[0] is then 0)
        ep[EP_INITIAL_Z] = consts[K_INITIAL_Z] if codes[C_Z32] != 0 else vals[2 * nj + 3 * nl + 2]
    at_limit = observe(
        vals, nj, nl, codes[C_BASE_SLOT], consts[K_FLOOR_X], consts[K_FLOOR_Y], geom[0],
        geom[1], feet[0], ep, codes[C_FUSED_DOT] != 0, codes[C_FUSED_ROT] != 0, raw, obs,
    )  # fmt: skip
    done = False
    if t == 0:
        ep[EP_POTENTIAL] = -ep[EP_DIST] / DT
        terms[T_AT_LIMIT] = at_limit
    else:
        torso = 2 * nj + 3 * nl
        for f in range(feet.shape[1]):
            feet[1, f] = vals[torso + 9 + f]
        pitch = vals[torso + 4]
        done = step_terms(
            at_limit, pitch, raw, obs, action, feet[0], feet[1], ep,
            consts[K_ELECTRICITY : K_LIMIT + 1], codes, work, terms,
        )  # fmt: skip
    if t < max_steps and not done:
        act(
            obs, sampled, stats[0], stats[1], codes[C_NORMALISED] != 0, norm[0], norm[1],
            consts[K_CLIP], ws, bs, codes[C_TANH] != 0, noise[t % noise.shape[0]], geom[2],
            action, torques,
        )  # fmt: skip
    return done
