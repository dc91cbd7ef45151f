"""The foraging arena: robots, sensors, motion, energy and food, for one system (episode).

Everything here is a numba function on plain arrays so that the fused simulator
(``es_tasks.swarm.rollout``) and the tests on hand-made scenes call the very same code.

Frame: the arena is the square [0, side]², walls on its four edges; headings are radians
counter-clockwise from +x, kept in [0, 2π). Relative bearings are measured from the robot's
heading, counter-clockwise.

Observation of a robot (19 values, in this order):

- ``0-7`` infrared: 8 sectors of 45° centred on bearings 0°, 45°, …, 315° (front, front-left,
  left, back-left, back, back-right, right, front-right). An obstacle contributes
  ``1 − gap / ir_range`` (0 beyond the range, 1 at contact) to the sector holding the bearing
  of its nearest point; a sector reports the largest contribution. Obstacles: each wall
  (nearest point: the perpendicular foot; gap = centre distance − radius) and each other
  robot (nearest point on the line of centres; gap = centre distance − 2 radius).
- ``8-9`` ground: two ground sensors at ``ground_offset`` in front of and behind the centre
  along the heading; 1 where that point is over the grey nest, else 0.
- ``10-17`` camera: 4 sectors of 90° centred on 0° (front), 90° (left), 180° (back), 270°
  (right), two colours each, index ``10 + 2 · sector + colour`` with colour 0 = red, 1 = blue.
  Each other robot within ``camera_range`` (centre distance) is a disc whose front half shows
  its blue LED and rear half its red LED (the half-rings, when lit). The value is the angle
  that lit halves subtend inside the sector, as seen from the robot's centre, divided by the
  sector's 90° and capped at 1. A robot's own body hides its far side; robots do not occlude
  one another.
- ``18`` battery: the energy level in [0, 1].

Actions (tanh outputs in [−1, 1]): ``0, 1`` left and right wheel speed × ``max_speed``;
``2`` blue front LED on when > 0; ``3`` red rear LED on when > 0. LEDs set in a step are seen by
the others in the next step.

A world step, robot after robot in index order: move (exact differential-drive arc over
``dt``); a move that would overlap a wall or another robot (at its current position) is not
made at all — position and heading stay — so no robot ever overlaps anything. Then energy: in
the nest (centre within the nest radius) it is reset to 1, outside it drops by 0.01 (one tick of
``energy_steps`` = 100) per 100 ms step, down to 0. Then food: with energy > 0 the robot takes
the food of the 0.25 m cell under its centre, if any (one item per cell, 400 in all, a robot
carries any number). Then delivery: in the nest everything carried is delivered.
"""

from __future__ import annotations

import math

import numpy as np

from es_tasks._jit import jit

N_OBS = 19
N_ACT = 4
IR0, GROUND0, CAMERA0, BATTERY = 0, 8, 10, 18
N_IR, N_CAM = 8, 4
RED, BLUE = 0, 1

# indices of the parameter vector (see es_tasks.swarm.foraging.ArenaParams)
SIDE, RADIUS, AXLE, MAX_SPEED, DT, IR_RANGE, CAM_RANGE, NEST_R, GROUND_OFFSET, CELL = range(10)
N_PARAMS = 10

# counters of one episode
DELIVERED, COLLECTED, BLOCKED, IN_NEST = range(4)

TWO_PI = 2.0 * math.pi


@jit(inline="always")
def wrap_angle(a):
    """``a`` in [0, 2π)."""
    a = a - TWO_PI * math.floor(a / TWO_PI)
    return 0.0 if a >= TWO_PI else a


@jit(inline="always")
def ir_sector(relative_bearing):
    """The infrared sector (0-7) holding ``relative_bearing``."""
    return int(wrap_angle(relative_bearing + math.pi / N_IR) / (TWO_PI / N_IR)) % N_IR


@jit()
def _sector_overlap(a0, a1, sector):
    """Angle of [a0, a1] (a1 − a0 ≤ π, within [−π, 3π)) inside camera ``sector``."""
    lo = sector * (TWO_PI / N_CAM) - math.pi / N_CAM
    hi = lo + TWO_PI / N_CAM
    total = 0.0
    for shift in (-TWO_PI, 0.0, TWO_PI):
        total += max(0.0, min(a1, hi + shift) - max(a0, lo + shift))
    return total


@jit()
def _add_blob(cam, a0, a1, colour):
    for s in range(N_CAM):
        cam[s, colour] += _sector_overlap(a0, a1, s)


@jit()
def sense(i, pos, heading, energy, blue, red, nest_x, nest_y, p, out):
    """Write robot ``i``'s 19 observations into ``out`` (see the module doc).

    ``pos`` [N, 2], ``heading`` [N], ``energy`` [N] in [0, 1], ``blue``/``red`` [N] LED states,
    ``p`` the parameter vector.
    """
    n = pos.shape[0]
    x, y, phi = pos[i, 0], pos[i, 1], heading[i]
    r = p[RADIUS]
    side = p[SIDE]
    ir_range = p[IR_RANGE]
    for s in range(N_OBS):
        out[s] = 0.0
    # infrared: walls (left, right, bottom, top) by their perpendicular foot
    for w in range(4):
        if w == 0:
            gap, direction = x - r, math.pi
        elif w == 1:
            gap, direction = side - r - x, 0.0
        elif w == 2:
            gap, direction = y - r, 1.5 * math.pi
        else:
            gap, direction = side - r - y, 0.5 * math.pi
        if gap < ir_range:
            s = ir_sector(direction - phi)
            out[IR0 + s] = max(out[IR0 + s], 1.0 - max(gap, 0.0) / ir_range)
    cam = np.zeros((N_CAM, 2))
    for j in range(n):
        if j == i:
            continue
        dx, dy = pos[j, 0] - x, pos[j, 1] - y
        d = math.sqrt(dx * dx + dy * dy)
        bearing = math.atan2(dy, dx)
        gap = d - 2.0 * r
        if gap < ir_range:
            s = ir_sector(bearing - phi)
            out[IR0 + s] = max(out[IR0 + s], 1.0 - max(gap, 0.0) / ir_range)
        if d > p[CAM_RANGE] or not (blue[j] or red[j]):
            continue
        # the disc j subtends [beta - alpha, beta + alpha] (relative to i's heading)
        beta = wrap_angle(bearing - phi)
        alpha = math.asin(min(r / d, 1.0))
        lo, hi = beta - alpha, beta + alpha
        hj = heading[j]
        # colour at the lo edge: the tangent point there has radius direction bearing-alpha-pi/2
        first = BLUE if math.cos(bearing - alpha - 0.5 * math.pi - hj) > 0.0 else RED
        second = RED if first == BLUE else BLUE
        # the front/rear boundary points of j: at most one is on the visible arc
        nx, ny = -math.sin(hj), math.cos(hj)
        side_dot = -(nx * dx + ny * dy)  # n_j . (p_i - p_j)
        split = False
        qx, qy = 0.0, 0.0
        if side_dot > r:
            split, qx, qy = True, pos[j, 0] + r * nx, pos[j, 1] + r * ny
        elif -side_dot > r:
            split, qx, qy = True, pos[j, 0] - r * nx, pos[j, 1] - r * ny
        lit_first = blue[j] if first == BLUE else red[j]
        lit_second = blue[j] if second == BLUE else red[j]
        if split:
            gamma = math.atan2(qy - y, qx - x) - phi
            gamma = beta + (wrap_angle(gamma - beta + math.pi) - math.pi)
            gamma = min(max(gamma, lo), hi)
            if lit_first:
                _add_blob(cam, lo, gamma, first)
            if lit_second:
                _add_blob(cam, gamma, hi, second)
        elif lit_first:
            _add_blob(cam, lo, hi, first)
    for s in range(N_CAM):
        for c in range(2):
            out[CAMERA0 + 2 * s + c] = min(cam[s, c] / (TWO_PI / N_CAM), 1.0)
    # ground sensors in front of and behind the centre
    g = p[GROUND_OFFSET]
    nr2 = p[NEST_R] * p[NEST_R]
    for k in range(2):
        sign = 1.0 if k == 0 else -1.0
        gx = x + sign * g * math.cos(phi) - nest_x
        gy = y + sign * g * math.sin(phi) - nest_y
        out[GROUND0 + k] = 1.0 if gx * gx + gy * gy < nr2 else 0.0
    out[BATTERY] = energy[i]


@jit()
def overlaps(i, x, y, pos, p):
    """Whether robot ``i`` at (x, y) would overlap a wall or another robot."""
    r = p[RADIUS]
    if x < r or x > p[SIDE] - r or y < r or y > p[SIDE] - r:
        return True
    min_d2 = 4.0 * r * r
    for j in range(pos.shape[0]):
        if j != i:
            dx, dy = x - pos[j, 0], y - pos[j, 1]
            if dx * dx + dy * dy < min_d2:
                return True
    return False


@jit()
def move(i, left, right, pos, heading, p):
    """Drive robot ``i`` with wheel commands in [−1, 1] for one step; False if blocked."""
    vl = left * p[MAX_SPEED]
    vr = right * p[MAX_SPEED]
    dt = p[DT]
    phi = heading[i]
    v = 0.5 * (vl + vr)
    dphi = (vr - vl) / p[AXLE] * dt
    if abs(dphi) < 1e-12:
        nx = pos[i, 0] + v * dt * math.cos(phi)
        ny = pos[i, 1] + v * dt * math.sin(phi)
    else:
        rc = v * dt / dphi  # signed radius of the arc
        nx = pos[i, 0] + rc * (math.sin(phi + dphi) - math.sin(phi))
        ny = pos[i, 1] - rc * (math.cos(phi + dphi) - math.cos(phi))
    if overlaps(i, nx, ny, pos, p):
        return False
    pos[i, 0] = nx
    pos[i, 1] = ny
    heading[i] = wrap_angle(phi + dphi)
    return True


@jit()
def world_step(actions, pos, heading, ticks, carried, blue, red, food, nest_x, nest_y, p,
               energy_steps, counters):
    """Apply ``actions`` [N, 4] for one step (see the module doc for the order of events).

    ``ticks`` [N] int energy in 1/energy_steps, ``carried`` [N] int items carried, ``food``
    [G, G] bool cells still holding food, ``counters`` [4] int (DELIVERED, COLLECTED, BLOCKED,
    IN_NEST robot-steps) accumulated.
    """
    n = pos.shape[0]
    for i in range(n):
        blue[i] = actions[i, 2] > 0.0
        red[i] = actions[i, 3] > 0.0
    nr2 = p[NEST_R] * p[NEST_R]
    cell = p[CELL]
    g = food.shape[0]
    for i in range(n):
        if not move(i, actions[i, 0], actions[i, 1], pos, heading, p):
            counters[BLOCKED] += 1
        dx, dy = pos[i, 0] - nest_x, pos[i, 1] - nest_y
        in_nest = dx * dx + dy * dy < nr2
        if in_nest:
            ticks[i] = energy_steps
            counters[IN_NEST] += 1
        elif ticks[i] > 0:
            ticks[i] -= 1
        if ticks[i] > 0:
            cx = min(int(pos[i, 0] / cell), g - 1)
            cy = min(int(pos[i, 1] / cell), g - 1)
            if food[cx, cy]:
                food[cx, cy] = False
                carried[i] += 1
                counters[COLLECTED] += 1
        if in_nest and carried[i] > 0:
            counters[DELIVERED] += carried[i]
            carried[i] = 0
