"""The ROS-free cores of deployment: the policy's sources, the controller's checks, the joint
map, the watchdog, the simulator bridge and the robot view of the tasks (no ROS here)."""

from __future__ import annotations

import numpy as np
import pytest

from es_evaluators.bridge import CommandError, SimBridge
from es_evaluators.deploy import JointStateMap, Watchdog, joint_list, parse_command
from es_optimizer.controller import (
    Controller,
    DeployError,
    ObservationError,
    load_policy_source,
)
from es_optimizer.run.records import BestPolicy
from es_optimizer.storage.policy_file import load_best_policy, save_best_policy
from es_tasks.gym_env import make_env
from es_tasks.policies import initial_genome
from es_tasks.robot_io import control_period, joint_reader, observation_joints

BINS = {"type": "feedforward", "hidden": [8], "output": "bins", "bins": 5, "init": "normc"}


def best_policy(spec=BINS, obs_dim=4, act_dim=2, bounds=True) -> BestPolicy:
    genome = initial_genome(spec, obs_dim, act_dim, np.random.default_rng(0))
    return BestPolicy(run_id="r", generation=1, task="mujoco/Swimmer", task_options={},
                      policy_spec=spec, obs_dim=obs_dim, act_dim=act_dim, genome=genome,
                      normaliser=None, fitness=0.5, behaviour_names=(), behaviour=np.zeros(0),
                      action_low=-np.ones(act_dim) if bounds else None,
                      action_high=np.ones(act_dim) if bounds else None)


def test_best_policy_files_keep_the_bounds_and_old_records_still_load(tmp_path):
    best = best_policy()
    save_best_policy(tmp_path, best)  # the record's own bounds
    back = load_best_policy(tmp_path)
    np.testing.assert_array_equal(back.action_low, best.action_low)
    old = {k: v for k, v in best.state_dict().items() if k not in ("action_low", "action_high")}
    assert BestPolicy(**old).action_low is None  # a checkpoint written before the fields


def test_policy_sources_and_their_one_line_errors(tmp_path):
    best = best_policy()
    save_best_policy(tmp_path, best)
    for source in (tmp_path, tmp_path / "best_policy.yaml"):
        loaded, where = load_policy_source(source)
        np.testing.assert_array_equal(loaded.genome, best.genome)
        assert where.endswith(str(source))
    (tmp_path / "other.yaml").write_text("a: 1\n")
    for source, message in ((tmp_path / "nope", "no such file or directory"),
                            (tmp_path / "other.yaml", "expected a file named best_policy.yaml"),
                            (tmp_path / "empty", "is not a rosbag2 bag")):
        if source.name == "empty":
            source.mkdir()
        with pytest.raises(DeployError, match=message):
            load_policy_source(source)


def test_controller_refuses_what_it_cannot_run():
    with pytest.raises(DeployError, match="bin outputs but no action bounds"):
        Controller(best_policy(bounds=False))
    short = best_policy()
    short = BestPolicy(**{**short.state_dict(), "genome": short.genome[:-1]})
    with pytest.raises(DeployError, match="genome has"):
        Controller(short)
    controller = Controller(best_policy())
    with pytest.raises(ObservationError, match="non-finite values at indices \\[2\\]"):
        controller.act(np.array([0.0, 1.0, np.inf, 0.0]))


def test_joint_map_reorders_and_names_what_is_missing():
    joints = JointStateMap(position=("b", "a"), velocity=("a",), effort=("c",))
    obs = joints.observation(["a", "b", "c"], [1.0, 2.0, 3.0], [10.0, 20.0, 30.0],
                             [-1.0, -2.0, -3.0])
    np.testing.assert_array_equal(obs, [2.0, 1.0, 10.0, -3.0])
    with pytest.raises(ObservationError, match="lacks joint\\(s\\) c"):
        joints.observation(["a", "b"], [1, 2], [1, 2], [1, 2])
    with pytest.raises(ObservationError, match="1 velocity values for 3 joint names"):
        joints.observation(["a", "b", "c"], [1, 2, 3], [1], [1, 2, 3])
    assert joint_list(" a, b ,,c ") == ("a", "b", "c")
    np.testing.assert_array_equal(parse_command("", 2), [0.0, 0.0])
    with pytest.raises(DeployError, match="expected 2"):
        parse_command("1,x", 2)


def test_watchdog_arms_on_the_first_observation_and_trips_once():
    dog = Watchdog(0.5)
    assert dog.poll(100.0) is None  # nothing observed yet: not armed
    dog.observed(1.0)
    assert dog.poll(1.4) is None
    assert dog.poll(1.6) == pytest.approx(0.6)
    assert dog.poll(5.0) is None  # once per silence
    assert dog.observed(6.0) == pytest.approx(5.0)
    dog.disarm()
    assert dog.poll(60.0) is None and dog.trips == 1
    assert Watchdog(0.0).poll(1e9) is None
    with pytest.raises(DeployError, match="watchdog_s"):
        Watchdog(-1.0)


@pytest.mark.parametrize("task", ["mujoco/Swimmer", "mujoco/HalfCheetah"])
def test_joint_state_is_the_observation_where_the_task_says_so(task):
    env = make_env(task, max_steps=20)
    reader = joint_reader(env.task)
    positions, velocities = observation_joints(env.task)
    joints = JointStateMap(positions, velocities)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(20):
        p, v = reader.read()
        np.testing.assert_array_equal(joints.observation(reader.names, p, v, []), obs)
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape))


def test_robot_views_of_the_other_tasks():
    hopper = make_env("pybullet/Hopper")
    try:
        assert joint_reader(hopper.task).names == ("thigh_joint", "leg_joint", "foot_joint")
        assert observation_joints(hopper.task) is None  # scaled, with body state and contacts
        assert control_period(hopper.task) == pytest.approx(0.0165)
    finally:
        hopper.close()
    pole = make_env("cartpole/LongDoublePole")
    assert joint_reader(pole.task) is None and control_period(pole.task) == pytest.approx(0.02)
    assert observation_joints(make_env("mujoco/Hopper").task) is None  # velocities clipped


def test_bridge_steps_like_the_env_and_refuses_bad_commands():
    bridge = SimBridge("mujoco/Swimmer", max_steps=3, first_seed=7)
    env = make_env("mujoco/Swimmer", max_steps=3)
    obs = bridge.reset()
    np.testing.assert_array_equal(obs, env.reset(seed=7)[0])
    with pytest.raises(CommandError, match="command has 1 values, mujoco/Swimmer takes 2"):
        bridge.step([0.0])
    with pytest.raises(CommandError, match="non-finite"):
        bridge.step([0.0, np.nan])
    for t in range(3):
        report = bridge.step([0.3, -0.2])
        values = dict(zip(report.names, report.values, strict=True))
        expected = env.step(np.array([0.3, -0.2]))
        np.testing.assert_array_equal(report.observation, expected[0])
        assert values["reward"] == expected[1] and values["steps"] == t + 1
        assert "x_displacement" in values and values["episode_seed"] == 7
    assert report.done and values["truncated"] == 1.0
    with pytest.raises(CommandError, match="no episode running"):
        bridge.step([0.0, 0.0])
    assert bridge.tick() is None


def test_bridge_real_time_holds_the_last_command_and_counts_stale_ticks():
    bridge = SimBridge("mujoco/Swimmer", max_steps=10, first_seed=1)
    lockstep = SimBridge("mujoco/Swimmer", max_steps=10, first_seed=1)
    bridge.reset()
    lockstep.reset()
    bridge.take_command([0.5, 0.5])
    first = bridge.tick()
    second = bridge.tick()  # no new command: the last one held, counted stale
    np.testing.assert_array_equal(first.observation, lockstep.step([0.5, 0.5]).observation)
    np.testing.assert_array_equal(second.observation, lockstep.step([0.5, 0.5]).observation)
    assert bridge.stale_commands == 1
    assert bridge.reset() is not None and bridge.stale_commands == 0
    assert bridge.episodes == 2 and bridge.env.episode_seed == 2
