"""swarm/Foraging: sensors on hand-made scenes, motion and collisions, energy, food, early end,
seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

import es_tasks
from es_tasks import EvalConditions
from es_tasks.policies import initial_genome, num_params
from es_tasks.swarm import world
from es_tasks.swarm.foraging import ArenaParams, make

SPEC = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}
PARAMS = ArenaParams()
P = PARAMS.vector()
R = PARAMS.radius


@pytest.fixture(scope="module")
def task():
    return es_tasks.make("swarm/Foraging")


def _scene(positions, headings, energy=None, blue=None, red=None):
    n = len(positions)
    return (
        np.array(positions, dtype=float).reshape(n, 2),
        np.array(headings, dtype=float),
        np.ones(n) if energy is None else np.array(energy, dtype=float),
        np.zeros(n, bool) if blue is None else np.array(blue),
        np.zeros(n, bool) if red is None else np.array(red),
    )


def _sense(i, scene, nest=(2.5, 2.5)):
    out = np.empty(world.N_OBS)
    world.sense(i, *scene, nest[0], nest[1], P, out)
    return out


def test_registered_with_paper_settings(task):
    assert "swarm/Foraging" in es_tasks.names()
    assert (task.obs_dim, task.act_dim) == (19, 4)
    assert num_params(task.settings["policy"], 19, 4) == 476
    s = task.settings
    assert (s["episodes"], s["popsize"], s["total_steps"], s["normalise"]) == (6, 40, 1.5e6, False)
    assert s["action_noise"] == 0.0
    # the authors' lineage: 1.5e6 evaluation episodes of 1000 steps, 20 post-evaluation episodes
    assert (s["budget_unit"], s["max_steps"], s["post_eval_episodes"]) == ("episodes", 1000, 20)
    with pytest.raises(ValueError, match="unknown options"):
        make(robot_count=3)


def test_arena_calibrated_to_the_authors_simulator():
    p = ArenaParams()
    assert (p.robots, p.side, p.nest_radius) == (10, 5.0, 0.4)  # the paper
    assert (p.cell, p.grid, p.grid**2) == (0.25, 20, 400)  # cforaging.cpp: world / 20
    assert (p.radius, p.axle) == (0.085, 0.104)  # robot-env.cpp's MarXbot
    assert p.max_speed * p.dt == pytest.approx(0.05)  # 500 mm/s at 100 ms: 5 cm per step
    assert p.energy_steps == 100 and p.start_half_width == 0.5 and p.end_when_exhausted
    with pytest.raises(ValueError, match="does not divide"):
        make(cell=0.3)


# --- sensors on hand-made scenes ------------------------------------------------------------
def test_infrared_sees_walls_by_their_nearest_point():
    ir = slice(world.IR0, world.IR0 + 8)
    facing_right = _sense(0, _scene([(R + 0.05, 2.5)], [0.0]))
    np.testing.assert_allclose(facing_right[ir], [0, 0, 0, 0, 0.5, 0, 0, 0])  # wall behind
    facing_up = _sense(0, _scene([(R + 0.05, 2.5)], [math.pi / 2]))
    np.testing.assert_allclose(facing_up[ir], [0, 0, 0.5, 0, 0, 0, 0, 0])  # wall on the left
    corner = _sense(0, _scene([(R + 0.03, R + 0.03)], [0.0]))
    np.testing.assert_allclose(corner[ir], [0, 0, 0, 0, 0.7, 0, 0.7, 0])  # behind and right
    touching = _sense(0, _scene([(PARAMS.side - R, 2.5)], [0.0]))
    np.testing.assert_allclose(touching[ir], [1, 0, 0, 0, 0, 0, 0, 0])
    assert not _sense(0, _scene([(2.5, 2.5)], [0.3]))[ir].any()


def test_infrared_sees_other_robots_in_their_sector():
    ir = slice(world.IR0, world.IR0 + 8)
    d = 2 * R + 0.02
    a = (2.0, 2.0)
    b = (2.0 + d * math.cos(math.pi / 4), 2.0 + d * math.sin(math.pi / 4))
    scene = _scene([a, b], [0.0, 0.0])
    np.testing.assert_allclose(_sense(0, scene)[ir], [0, 0.8, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(_sense(1, scene)[ir], [0, 0, 0, 0, 0, 0.8, 0, 0])
    far = _scene([a, (2.0 + 2 * R + 0.15, 2.0)], [0.0, 0.0])
    assert not _sense(0, far)[ir].any()
    for bearing, sector in ((math.radians(22.4), 0), (math.radians(22.6), 1)):
        near = _scene([a, (2.0 + d * math.cos(bearing), 2.0 + d * math.sin(bearing))], [0, 0])
        assert _sense(0, near)[world.IR0 + sector] > 0.7


def test_ground_sensors_front_and_rear_over_the_nest():
    g = slice(world.GROUND0, world.GROUND0 + 2)
    np.testing.assert_array_equal(_sense(0, _scene([(2.5, 2.5)], [1.0]))[g], [1, 1])
    edge = (2.5 + PARAMS.nest_radius + 0.1, 2.5)  # centre outside, 0.15 m sensors reach in
    np.testing.assert_array_equal(_sense(0, _scene([edge], [math.pi]))[g], [1, 0])
    np.testing.assert_array_equal(_sense(0, _scene([edge], [0.0]))[g], [0, 1])
    np.testing.assert_array_equal(_sense(0, _scene([(1.0, 1.0)], [0.0]))[g], [0, 0])


def _camera(viewer_heading, other_xy, other_heading, blue, red):
    scene = _scene([(1.0, 2.5), other_xy], [viewer_heading, other_heading],
                   blue=[False, blue], red=[False, red])
    return _sense(0, scene)[world.CAMERA0 : world.CAMERA0 + 8].reshape(4, 2)  # [sector, colour]


def test_camera_sees_the_lit_half_facing_it():
    full = 2 * math.asin(R / 0.5) / (math.pi / 2)  # a whole disc at 0.5 m, as a sector fraction
    front = (1.5, 2.5)
    cam = _camera(0.0, front, math.pi, blue=True, red=False)  # faces the viewer: blue half seen
    np.testing.assert_allclose(cam, [[0, full], [0, 0], [0, 0], [0, 0]])
    assert not _camera(0.0, front, math.pi, blue=False, red=True).any()  # red half hidden
    np.testing.assert_allclose(_camera(0.0, front, 0.0, blue=False, red=True),
                               [[full, 0], [0, 0], [0, 0], [0, 0]])
    assert not _camera(0.0, front, 0.0, blue=True, red=False).any()
    assert not _camera(0.0, front, 1.0, blue=False, red=False).any()  # LEDs off
    left = (1.0, 3.0)
    np.testing.assert_allclose(_camera(0.0, left, 3 * math.pi / 2, True, False)[1], [0, full])
    assert not _camera(0.0, (2.1, 2.5), math.pi, True, True).any()  # beyond the 1 m range


def test_camera_splits_a_robot_seen_side_on():
    half = math.asin(R / 0.5) / (math.pi / 2)
    # viewer turned 45° left: its front/right sector boundary lies on the line to the other robot
    cam = _camera(math.pi / 4, (1.5, 2.5), math.pi / 2, blue=True, red=True)
    expected = np.zeros((4, 2))
    expected[0, world.BLUE] = half  # the other's front half (+y side) is left of the line
    expected[3, world.RED] = half  # its rear half falls in the viewer's right sector
    np.testing.assert_allclose(cam, expected, atol=1e-12)


def test_battery_reads_the_energy():
    scene = _scene([(1.0, 1.0), (3.0, 3.0)], [0.0, 0.0], energy=[0.37, 1.0])
    assert _sense(0, scene)[world.BATTERY] == 0.37


# --- motion, collisions, energy, food -------------------------------------------------------
def test_differential_drive_kinematics():
    pos, heading = np.array([[2.0, 2.0]]), np.array([0.5])
    assert world.move(0, 1.0, 1.0, pos, heading, P)
    np.testing.assert_allclose(pos[0], [2.0 + 0.05 * math.cos(0.5), 2.0 + 0.05 * math.sin(0.5)])
    assert world.move(0, -1.0, 1.0, pos, heading, P)  # spin in place
    np.testing.assert_allclose(pos[0], [2.0 + 0.05 * math.cos(0.5), 2.0 + 0.05 * math.sin(0.5)])
    assert heading[0] == pytest.approx(0.5 + 2 * 0.5 * 0.1 / PARAMS.axle)
    pos, heading = np.array([[2.0, 2.0]]), np.array([0.0])
    world.move(0, 0.5, 1.0, pos, heading, P)  # an arc to the left
    dphi = 0.5 * 0.5 * 0.1 / PARAMS.axle
    rc = 0.75 * 0.5 * 0.1 / dphi
    np.testing.assert_allclose(pos[0], [2.0 + rc * math.sin(dphi), 2.0 + rc * (1 - math.cos(dphi))])


def test_blocked_moves_leave_the_pose_unchanged():
    pos, heading = np.array([[R + 0.01, 2.0], [3.0, 3.0]]), np.array([math.pi, 0.0])
    assert not world.move(0, 1.0, 0.9, pos, heading, P)  # into the wall
    np.testing.assert_array_equal(pos[0], [R + 0.01, 2.0])
    assert heading[0] == math.pi
    pos = np.array([[2.0, 2.0], [2.0 + 2 * R + 0.02, 2.0]])
    assert not world.move(0, 1.0, 1.0, pos, np.array([0.0, 0.0]), P)  # into the other robot


def _step(actions, state, nest=(2.5, 2.5)):
    pos, heading, ticks, carried, blue, red, food, counters = state
    world.world_step(np.asarray(actions, float), pos, heading, ticks, carried, blue, red, food,
                     nest[0], nest[1], P, PARAMS.energy_steps, counters)


def _state(positions, ticks=None, carried=None):
    n = len(positions)
    return [
        np.array(positions, float).reshape(n, 2),
        np.zeros(n),
        np.full(n, 100, np.int64) if ticks is None else np.array(ticks, np.int64),
        np.zeros(n, np.int64) if carried is None else np.array(carried, np.int64),
        np.zeros(n, bool),
        np.zeros(n, bool),
        np.ones((PARAMS.grid, PARAMS.grid), bool),
        np.zeros(4, np.int64),
    ]


def test_energy_depletes_outside_the_nest_and_resets_inside():
    state = _state([(0.5, 0.5), (2.5, 2.5)], ticks=[100, 40])
    stay = np.zeros((2, 4))
    for t in range(1, 121):
        exhausted = world.world_step(stay, *state[:7], 2.5, 2.5, P, 100, state[7])
        assert state[2][0] == 100 - t  # −0.01 per 100 ms step, no floor (as the later code)
        assert state[2][1] == 100  # in the nest: reset to 1
        assert exhausted == (t >= 100)  # robot 0 runs out after 100 steps away
    scene = _scene(state[0], state[1], energy=state[2] / 100)
    assert _sense(0, scene)[world.BATTERY] == pytest.approx(-0.2)
    state[0][0] = (2.3, 2.5)  # carried into the nest
    _step(stay, state)
    assert state[2][0] == 100


def test_food_is_taken_with_energy_and_counts_when_delivered():
    state = _state([(0.6, 0.6), (1.1, 0.6)], ticks=[100, 0], carried=[0, 0])
    stay = np.zeros((2, 4))
    _step(stay, state)
    assert list(state[3]) == [1, 0]  # robot 1 has no energy: it takes nothing
    assert not state[6][2, 2] and state[6][4, 2]  # cell (0.5-0.75, 0.5-0.75) emptied
    _step(stay, state)
    assert state[3][0] == 1  # an empty cell gives nothing more
    counters = state[7]
    assert counters[world.COLLECTED] == 1 and counters[world.DELIVERED] == 0
    state[3][0] = 5
    state[0][0] = (2.6, 2.4)  # into the nest with 5 items: delivered, then the nest cell's
    _step(stay, state)  # item is taken (cforaging.cpp's order) …
    assert counters[world.DELIVERED] == 5 and state[3][0] == 1
    assert counters[world.COLLECTED] == 2
    _step(stay, state)  # … and delivered at the next step at home
    assert counters[world.DELIVERED] == 6 and state[3][0] == 0
    assert counters[world.COLLECTED] == 2


def test_food_never_exceeds_one_item_per_cell():
    state = _state([(0.1, 0.1)])
    g, cell = PARAMS.grid, PARAMS.cell
    for _sweep in range(2):
        for cx in range(g):
            for cy in range(g):
                state[0][0] = ((cx + 0.5) * cell, (cy + 0.5) * cell)
                state[2][0] = 100
                _step(np.zeros((1, 4)), state, nest=(-9.0, -9.0))
        assert state[7][world.COLLECTED] == 400  # the second sweep finds every cell empty
    assert not state[6].any()


def _bumper_genome(n):
    """All robots drive forward at full speed with a slight left turn, LEDs on."""
    g = np.zeros(n, np.float32)
    g[10:14] = [8.0, 6.0, 5.0, 5.0]  # biases of the four output units (after 10 hidden ones)
    return g


def test_no_robot_ever_overlaps_a_wall_or_another_robot(task):
    n = num_params(SPEC, 19, 4)
    rng = np.random.default_rng(0)
    randoms = [initial_genome(SPEC, 19, 4, rng) * 4 for _ in range(2)]
    genomes = np.stack([_bumper_genome(n), *randoms])
    result, rec = task.trace(genomes, SPEC, episode_seeds=np.arange(3), max_steps=250)
    pos = rec["pos"]  # [k, e, T + 1, N, 2]
    assert pos.min() >= R and pos.max() <= PARAMS.side - R
    d = np.linalg.norm(pos[..., :, None, :] - pos[..., None, :, :], axis=-1)
    d[..., np.arange(10), np.arange(10)] = np.inf
    assert d.min() >= 2 * R
    assert result.behaviour[0, :, 3].min() > 0.05  # the bumpers did push against things
    moved = np.linalg.norm(pos[:, :, -1] - pos[:, :, 0], axis=-1)
    assert moved.max() > 1.0


def test_food_counts_only_when_delivered_to_the_nest(task):
    n = num_params(SPEC, 19, 4)
    rng = np.random.default_rng(1)
    randoms = [initial_genome(SPEC, 19, 4, rng) * 4 for _ in range(3)]
    genomes = np.stack([_bumper_genome(n), *randoms])
    seeds = np.arange(4)
    result, rec = task.trace(genomes, SPEC, episode_seeds=seeds, max_steps=400)
    collected, delivered = result.behaviour[..., 0], result.behaviour[..., 1]
    assert np.all(delivered <= collected) and np.all(collected <= 400)
    assert collected.max() > 20 and delivered.max() > 0
    np.testing.assert_array_equal(result.episode_returns, delivered)
    np.testing.assert_array_equal(rec["delivered"][..., -1], delivered)
    _, _, nests = task.initial_conditions(seeds)
    gain = np.diff(rec["delivered"], axis=-1)  # [k, e, T]
    in_nest = np.linalg.norm(rec["pos"][:, :, 1:] - nests[None, :, None, None, :], axis=-1) < 0.4
    assert np.all(gain >= 0)
    assert np.all(in_nest.any(axis=-1)[gain > 0])  # deliveries happen only with a robot home


def test_energy_in_episodes_follows_the_nest(task):
    n = num_params(SPEC, 19, 4)
    result, rec = task.trace(_bumper_genome(n)[None], SPEC, episode_seeds=[5], max_steps=300)
    _, _, nests = task.initial_conditions([5])
    t_end = result.episode_steps[0, 0]
    energy = rec["energy"][0, 0, : t_end + 1]  # [T + 1, N]
    inside = np.linalg.norm(rec["pos"][0, 0, : t_end + 1] - nests[0], axis=-1) < 0.4
    np.testing.assert_allclose(energy[1:][inside[1:]], 1.0)
    outside = ~inside[1:]
    assert outside.any()
    drop = (energy[:-1] - energy[1:])[outside]
    np.testing.assert_allclose(drop, 0.01, atol=1e-12)  # linear, no floor
    np.testing.assert_allclose(rec["obs"][0, 0, :t_end, :, world.BATTERY], energy[:-1])


def test_an_episode_ends_when_every_robot_is_exhausted():
    """cforaging.cpp: done at the first step at which no robot has energy left."""
    n = num_params(SPEC, 19, 4)
    still = make(nest_radius=0.05)  # no robot starts this close to the nest centre
    idle = still.evaluate(np.zeros((1, n)), SPEC, EvalConditions(  # no robot moves
        episode_seeds=np.arange(8), noise_keys=[0], max_steps=400))
    np.testing.assert_array_equal(idle.episode_steps, 100)  # the 100th step away is the last
    genomes = _bumper_genome(n)[None]  # out to the walls, once none is wedged in the nest
    seeds = np.array([5, 6])
    ended, rec = make().trace(genomes, SPEC, episode_seeds=seeds, max_steps=400)
    full, rec_full = make(end_when_exhausted=False).trace(genomes, SPEC, episode_seeds=seeds,
                                                          max_steps=400)
    np.testing.assert_array_equal(full.episode_steps, 400)
    t_end = ended.episode_steps[0]
    assert np.all((t_end >= 100) & (t_end < 400))
    for j, t in enumerate(t_end):
        energy = rec_full["energy"][0, j]  # [T + 1, N]
        assert np.all(energy[t] <= 0) and np.any(energy[t - 1] > 0)  # the first such step
        np.testing.assert_array_equal(rec["pos"][0, j, : t + 1], rec_full["pos"][0, j, : t + 1])
        np.testing.assert_array_equal(rec["pos"][0, j, t:], np.broadcast_to(
            rec["pos"][0, j, t], rec["pos"][0, j, t:].shape))  # the final state repeats
        assert not rec["obs"][0, j, t:].any()
    # the robots deliver nothing once all are exhausted, so the rewards agree
    np.testing.assert_array_equal(ended.episode_returns, full.episode_returns)
    assert ended.info["robot_steps"] == 10 * t_end.sum()
    alone = make().evaluate(genomes, SPEC, EvalConditions(episode_seeds=seeds, noise_keys=[0],
                                                          max_steps=400))
    np.testing.assert_array_equal(alone.episode_steps, ended.episode_steps)


def test_initial_conditions_and_determinism(task):
    seeds = np.arange(20)
    pos, _, nests = task.initial_conditions(seeds)
    assert np.all((nests >= 1.0) & (nests <= 4.0))
    assert np.all(np.abs(pos - nests[:, None, :]) <= 0.5 + 1e-12)
    d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + np.eye(10) * 9
    assert d.min() > 2 * R
    again = task.initial_conditions(seeds[3:5])
    np.testing.assert_array_equal(again[0], pos[3:5])
    rng = np.random.default_rng(2)
    genomes = np.stack([initial_genome(SPEC, 19, 4, rng) * 3 for _ in range(4)])
    kw = {"episode_seeds": np.arange(3), "noise_keys": np.arange(4), "max_steps": 100}
    a = task.evaluate(genomes, SPEC, EvalConditions(**kw))
    b = task.evaluate(genomes, SPEC, EvalConditions(**kw))
    np.testing.assert_array_equal(a.behaviour, b.behaviour)
    alone = task.evaluate(genomes[1:2], SPEC, EvalConditions(**{**kw, "noise_keys": [1]}))
    np.testing.assert_array_equal(alone.behaviour[0], a.behaviour[1])
    np.testing.assert_array_equal(a.episode_steps, 100)  # a step is a team step
    assert a.info["robot_steps"] == 4 * 3 * 10 * 100


def test_observation_sums_cover_every_robot_step(task):
    rng = np.random.default_rng(3)
    genomes = np.stack([initial_genome(SPEC, 19, 4, rng) * 3 for _ in range(2)])
    seeds = np.arange(2)
    result, rec = task.trace(genomes, SPEC, episode_seeds=seeds, max_steps=60)
    full = task.evaluate(genomes, SPEC, EvalConditions(
        episode_seeds=seeds, noise_keys=[0, 1], max_steps=60, obs_sample_probability=1.0))
    np.testing.assert_array_equal(full.obs_count, 2 * 60 * 10)
    np.testing.assert_allclose(full.obs_sum, rec["obs"].sum(axis=(1, 2, 3)), rtol=1e-12)
    noisy = task.evaluate(genomes, SPEC, EvalConditions(
        episode_seeds=seeds, noise_keys=[0, 1], max_steps=60, action_noise=0.5))
    assert not np.array_equal(noisy.behaviour, result.behaviour)
