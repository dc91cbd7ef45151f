"""The controller node runs a saved policy on topics (real processes, real DDS): from a run
directory, or from a bag alone (bin outputs included); its watchdog sends the safe command
when observations stop; observations of the wrong size are refused and it runs on."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from rclpy.serialization import serialize_message
from std_msgs.msg import Empty, Float64MultiArray

from conftest import REPO
from es_evaluators.controller_node import SENSOR_QOS
from es_optimizer.bag.recording import BEST, Recording
from es_optimizer.controller import Controller, load_policy_source
from es_optimizer.ros import convert, spinning
from es_optimizer.run.records import BestPolicy
from es_optimizer.storage.policy_file import load_best_policy, save_policy
from es_tasks.base import Normaliser
from es_tasks.policies import initial_genome, make_policy

RECURRENT = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}
BINS = {"type": "feedforward", "hidden": [8], "output": "bins", "bins": 10, "init": "normc"}


def saved_policy(tmp_path, spec, obs_dim, act_dim, normalise: bool, bounds=None) -> BestPolicy:
    rng = np.random.default_rng(3)
    genome = initial_genome(spec, obs_dim, act_dim, rng) + rng.normal(0, 0.5, size=1)
    genome = genome.astype(np.float32)
    meta = {"run_id": "r", "generation": 4, "task": "test/Task", "policy": spec,
            "obs_dim": obs_dim, "act_dim": act_dim, "fitness": 1.5, "normalise": normalise}
    mean, std = (rng.normal(size=obs_dim), rng.uniform(0.5, 2, obs_dim)) if normalise else (None,
                                                                                        None)
    save_policy(tmp_path, meta, genome, mean, std, *(bounds or (None, None)))
    return load_best_policy(tmp_path)


def test_recurrent_controller_keeps_state_and_resets(tmp_path):
    saved = saved_policy(tmp_path, RECURRENT, 3, 1, normalise=False)
    controller = Controller(saved)
    reference = make_policy(RECURRENT, 3, 1, saved.genome[None])
    reference.reset(())
    obs = np.random.default_rng(0).normal(size=(6, 3))
    first = [controller.act(o) for o in obs]
    np.testing.assert_array_equal(first, [reference.act(o[None])[0] for o in obs])
    controller.reset()
    np.testing.assert_array_equal([controller.act(o) for o in obs], first)  # state restarted
    assert not np.array_equal(first[0], first[1])  # and it is a state that matters


def test_normaliser_and_bins_are_applied(tmp_path):
    low, high = np.array([-1.0, -0.4]), np.array([1.0, 0.4])
    saved = saved_policy(tmp_path, BINS, 4, 2, normalise=True, bounds=(low, high))
    controller = Controller(saved)
    obs = np.array([10.0, -3.0, 0.2, 7.0])
    clipped = np.clip((obs - saved.normaliser.mean) / saved.normaliser.std, -5, 5)
    expected = make_policy(BINS, 4, 2, saved.genome[None], low, high).act(clipped[None])[0]
    np.testing.assert_array_equal(controller.act(obs), expected)
    levels = low[:, None] + np.arange(10) * (high - low)[:, None] / 9
    assert all(np.isclose(levels[j], controller.act(obs)[j]).any() for j in range(2))
    with pytest.raises(ValueError, match="observation has 3 values, the policy expects 4"):
        controller.act(np.zeros(3))


def bins_policy() -> BestPolicy:
    """A bin-output policy whose bounds differ per joint (so that they visibly matter)."""
    rng = np.random.default_rng(8)
    genome = (initial_genome(BINS, 5, 3, rng) + rng.normal(0, 0.3, 1)).astype(np.float32)
    return BestPolicy(
        run_id="bagged", generation=6, task="mujoco/Hopper", task_options={},
        policy_spec=BINS, obs_dim=5, act_dim=3, genome=genome,
        normaliser=Normaliser(rng.normal(size=5), rng.uniform(0.5, 2, 5)), fitness=3.25,
        behaviour_names=("x_displacement",), behaviour=np.array([0.5]),
        action_low=np.array([-1.0, -0.4, -0.2]), action_high=np.array([1.0, 0.4, 0.6]))


def test_policy_message_round_trips_with_its_action_bounds():
    best = bins_policy()
    msg = convert.policy_msg(best, now_s=12.5)
    for back in (convert.policy_from_msg(msg), BestPolicy.from_message(msg)):
        np.testing.assert_array_equal(back.action_low, best.action_low)
        np.testing.assert_array_equal(back.action_high, best.action_high)
        np.testing.assert_array_equal(back.genome, best.genome)
        np.testing.assert_array_equal(back.normaliser.std, best.normaliser.std)
        assert (back.task, back.policy_spec, back.obs_dim, back.act_dim, back.stamp) == (
            best.task, best.policy_spec, 5, 3, 12.5)
    unbounded = convert.policy_from_msg(convert.policy_msg(
        BestPolicy(**{**best.state_dict(), "action_low": None, "action_high": None}), 0.0))
    assert unbounded.action_low is None and unbounded.action_high is None


def bag_with(tmp_path, best: BestPolicy):
    """A bag as the recorder writes it, holding two /es/best messages (the later wins)."""
    recording = Recording(tmp_path / "runs", run_id=best.run_id)
    worse = BestPolicy(**{**best.state_dict(), "generation": 2, "fitness": 1.0})
    for t, policy in enumerate((worse, best)):
        recording.feed(BEST, serialize_message(convert.policy_msg(policy, float(t))), t + 1)
    recording.close()
    return tmp_path / "runs" / best.run_id / "bag"


def robot(ros_env, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    return context, Node("robot", context=context)


def stop(node: Node, context: rclpy.Context, proc: subprocess.Popen) -> None:
    """End a test's robot node and the controller process."""
    node.destroy_node()
    rclpy.shutdown(context=context)
    proc.terminate()
    proc.wait(timeout=10)


def start_controller(tmp_path, ros_env, *params: str) -> tuple[subprocess.Popen, object]:
    log = tmp_path / "controller.log"
    args = [a for p in params for a in ("-p", p)]
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "es_evaluators.controller_node",
                                 "--ros-args", *args], env=ros_env, cwd=REPO, stdout=out,
                                stderr=subprocess.STDOUT)
    return proc, log


def test_controller_node_over_dds(tmp_path, ros_env, monkeypatch):
    saved = saved_policy(tmp_path, RECURRENT, 3, 1, normalise=True)
    proc, log = start_controller(tmp_path, ros_env, f"policy:={tmp_path}", "watchdog_s:=0.0")
    context, node = robot(ros_env, monkeypatch)
    actions: list[float] = []
    node.create_subscription(Float64MultiArray, "/controller/action",
                             lambda m: actions.append(list(m.data)), SENSOR_QOS)
    pub = node.create_publisher(Float64MultiArray, "/controller/observation", SENSOR_QOS)
    reset = node.create_publisher(Empty, "/controller/reset", SENSOR_QOS)
    try:
        assert spinning.spin_until(node, 30, lambda: pub.get_subscription_count() > 0
                                   and reset.get_subscription_count() > 0), log.read_text()
        observations = np.random.default_rng(1).normal(size=(4, 3))
        for stage in range(2):  # one episode, a reset, the same episode again
            for o in observations:
                count = len(actions)
                pub.publish(Float64MultiArray(data=o.tolist()))
                assert spinning.spin_until(node, 10, lambda c=count: len(actions) > c)
            if stage == 0:
                reset.publish(Empty())
                time.sleep(0.5)
        pub.publish(Float64MultiArray(data=[1.0, 2.0]))  # wrong length: refused, logged
        spinning.spin_until(node, 2.0)
    finally:
        stop(node, context, proc)
    expected = Controller(saved)
    first = [expected.act(o).tolist() for o in observations]
    assert actions == first + first
    text = log.read_text()
    assert "running the best policy of r from run directory" in text
    assert "observation refused: observation has 2 values, the policy expects 3" in text


def test_controller_from_a_bag_alone_with_watchdog_and_wrong_sizes(tmp_path, ros_env,
                                                                   monkeypatch):
    """A bin-output policy from nothing but a bag (its last /es/best): the bounds travel in
    the message. When observations stop, the safe command goes out once; observations of the
    wrong size are refused with the reason and the node keeps serving."""
    best = bins_policy()
    bag = bag_with(tmp_path, best)
    loaded, source = load_policy_source(bag)
    assert source == f"bag {bag}" and loaded.generation == 6
    proc, log = start_controller(tmp_path, ros_env, f"policy:={bag}", "watchdog_s:=0.4",
                                 "safe_command:=0.0,0.1,-0.1", "action_topic:=/robot/command",
                                 "observation_topic:=/robot/state")
    context, node = robot(ros_env, monkeypatch)
    commands: list[tuple[float, list[float]]] = []
    node.create_subscription(Float64MultiArray, "/robot/command",
                             lambda m: commands.append((time.monotonic(), list(m.data))),
                             SENSOR_QOS)
    pub = node.create_publisher(Float64MultiArray, "/robot/state", SENSOR_QOS)
    observations = np.random.default_rng(2).normal(0, 2, size=(5, 5))
    try:
        assert spinning.spin_until(node, 30, lambda: pub.get_subscription_count() > 0
                                   and node.count_publishers("/robot/command") > 0
                                   and proc.poll() is None), log.read_text()
        spinning.spin_until(node, 1.0)  # no observation yet: the watchdog is not armed
        assert commands == []
        for o in observations:
            count = len(commands)
            pub.publish(Float64MultiArray(data=o.tolist()))
            assert spinning.spin_until(node, 10, lambda c=count: len(commands) > c)
        last_observation = time.monotonic()
        assert spinning.spin_until(node, 10, lambda: len(commands) > len(observations))
        safe_at, safe = commands[len(observations)]
        spinning.spin_until(node, 1.0)  # once, not again and again
        count = len(commands)
        for wrong in ([1.0, 2.0], [0.0] * 6, [float("nan")] * 5):
            pub.publish(Float64MultiArray(data=wrong))
        pub.publish(Float64MultiArray(data=observations[0].tolist()))  # still serving
        assert spinning.spin_until(node, 10, lambda: len(commands) > count), log.read_text()
    finally:
        stop(node, context, proc)
    expected = Controller(best)
    assert [c for _, c in commands[: len(observations)]] == [
        expected.act(o).tolist() for o in observations]
    levels = [np.linspace(lo, hi, 10) for lo, hi in zip(best.action_low, best.action_high,
                                                        strict=True)]
    for _, command in commands[: len(observations)]:  # each command on its joint's own bins
        assert all(np.isclose(levels[j], command[j]).any() for j in range(3))
    assert safe == [0.0, 0.1, -0.1]
    assert safe_at - last_observation >= 0.4
    assert len(commands) == len(observations) + 2  # the observations, one safe, one more
    assert commands[-1][1] == expected.act(observations[0]).tolist()
    text = log.read_text()
    assert f"running the best policy of bagged from bag {bag}" in text
    assert "watchdog: no observation for" in text and "[0.0, 0.1, -0.1]" in text
    assert "observation refused: observation has 2 values, the policy expects 5" in text
    assert "observations resumed after" in text
    assert proc.returncode in (0, -15)


@pytest.mark.parametrize(("params", "message"), [
    (["policy:=/nonexistent/run"], "policy /nonexistent/run: no such file or directory"),
    (["input:=camera"], "parameter 'input' must be one of array, joint_state, got 'camera'"),
    (["safe_command:=1,2"], "safe_command '1,2': expected 3 finite comma-separated numbers"),
    (["input:=joint_state"], "input:=joint_state needs position_joints"),
])
def test_bad_settings_are_one_line_and_exit_2(tmp_path, ros_env, params, message):
    bag = bag_with(tmp_path, bins_policy())
    params = params if params[0].startswith("policy") else [f"policy:={bag}", *params]
    proc, log = start_controller(tmp_path, ros_env, *params)
    assert proc.wait(timeout=60) == 2, log.read_text()
    text = log.read_text()
    assert message in text and "Traceback" not in text, text


@pytest.mark.slow
def test_controller_runs_a_real_runs_bins_policy_from_its_bag_alone(tmp_path, ros_env,
                                                                    monkeypatch):
    """es-evolve on Swimmer (a bins network) for two generations; the controller node takes
    the policy from the bag alone (the run directory's files removed), with the bounds the
    optimizer put into /es/best, and commands as the in-process controller of the task."""
    import shutil

    import es_tasks

    runs = tmp_path / "runs"
    result = subprocess.run(
        [str(Path(sys.prefix) / "bin/es-evolve"), "params/swimmer.yaml", "--evaluators", "1",
         "popsize:=6", "episodes:=1", "post_eval_episodes:=2", "max_steps:=50",
         "max_generations:=2", "log_interval_s:=0.0", f"runs_dir:={runs}", "run_id:=swim"],
        cwd=REPO, env=ros_env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    bag = tmp_path / "bag"
    shutil.copytree(runs / "swim" / "bag", bag)
    shutil.rmtree(runs)
    best, _ = load_policy_source(bag)
    task = es_tasks.make("mujoco/Swimmer")
    assert best.policy_spec["output"] == "bins"
    np.testing.assert_array_equal(best.action_low, task.action_low)
    np.testing.assert_array_equal(best.action_high, task.action_high)
    proc, log = start_controller(tmp_path, ros_env, f"policy:={bag}", "watchdog_s:=0.0")
    context, node = robot(ros_env, monkeypatch)
    commands: list[list[float]] = []
    node.create_subscription(Float64MultiArray, "/controller/action",
                             lambda m: commands.append(list(m.data)), SENSOR_QOS)
    pub = node.create_publisher(Float64MultiArray, "/controller/observation", SENSOR_QOS)
    observations = np.random.default_rng(4).normal(size=(5, best.obs_dim))
    try:
        assert spinning.spin_until(node, 60, lambda: pub.get_subscription_count() > 0
                                   and node.count_publishers("/controller/action") > 0), (
            log.read_text())
        for o in observations:
            count = len(commands)
            pub.publish(Float64MultiArray(data=o.tolist()))
            assert spinning.spin_until(node, 10, lambda c=count: len(commands) > c)
    finally:
        stop(node, context, proc)
    expected = Controller(best)
    assert commands == [expected.act(o).tolist() for o in observations]
