"""A PPO run through ``es-evolve`` (real processes, real DDS, real bag), and its policy on the
controller node."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from conftest import REPO, isolated_ros_env
from es_evaluators.controller_node import SENSOR_QOS
from es_optimizer.bag.reader import read_run
from es_optimizer.controller import Controller
from es_optimizer.ros import spinning
from es_optimizer.storage.policy_file import load_best_policy, load_policy
from es_tasks.policies import make_policy, num_params

BIN = Path(sys.prefix) / "bin"


def ppo_evolve(runs: Path, env: dict[str, str], *pool: str) -> str:
    """A two-update PPO run on PyBullet Hopper through es-evolve (``pool``: its evaluator
    arguments); its output."""
    result = subprocess.run(
        [str(BIN / "es-evolve"), "params/hopper_bullet.yaml", *pool,
         "algorithm:=ppo", "task_options:={reward: rl}", "total_steps:=4096",
         # the standard protocol's separate nets and VecNormalize (the paper's PyBullet PPO has
         # neither; tests/unit/ppo/test_ppo.py covers it)
         "protocol:=standard",
         "algorithm_options:={n_envs: 2, torch_threads: 1}", "log_interval_s:=0.0",
         f"runs_dir:={runs}", "run_id:=ppo"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    return out


def test_ppo_run_is_a_run_like_the_others(tmp_path, monkeypatch):
    runs = tmp_path / "runs"
    env = isolated_ros_env()
    out = ppo_evolve(runs, env, "--evaluators", "1")
    run_dir = runs / "ppo"
    for name in ("checkpoint.pkl", "best_policy.yaml", "best_policy.npz", "final_test.yaml",
                 "learning_curve.png", "config.yaml", "bag/metadata.yaml"):
        assert (run_dir / name).exists(), name
    assert "finished ppo: 2 generations, 4096 steps" in out

    record = read_run(run_dir / "bag")
    assert record.parameters["algorithm"] == "ppo" and record.incomplete == []
    assert [row.steps_used for row in record.rows] == [2048, 4096]
    assert all(np.isfinite(row.post_eval_fitness) for row in record.rows)
    assert record.rows[-1].post_eval_best == max(r.post_eval_fitness for r in record.rows)
    spec = record.best.policy_spec
    assert spec["hidden"] == [64, 64] and spec["output"] == "linear"
    assert record.best.genome.size == num_params(spec, 15, 3)
    assert record.best.normaliser is not None
    assert sorted(record.centres) == [0, 1]  # the mean policy of every update
    final = yaml.safe_load((run_dir / "final_test.yaml").read_text())
    assert record.final_test.fitness == final["fitness"]
    assert record.final_test.episodes == 3

    inspect = subprocess.run([str(BIN / "es-inspect"), str(run_dir / "bag")], capture_output=True,
                             text=True, timeout=120)
    assert inspect.returncode == 0 and "ppo" in inspect.stdout, inspect.stderr
    # es-test re-runs the final test from the run directory's files: the same numbers
    retest = subprocess.run([str(BIN / "es-test"), str(run_dir), "--no-write"],
                            capture_output=True, text=True, timeout=120)
    assert retest.returncode == 0, retest.stderr
    assert f"{final['fitness']:.6g} ±" in retest.stdout

    # the controller node runs the PPO policy's mean action
    saved = load_policy(run_dir)
    observation = np.random.default_rng(2).normal(size=15)
    x = np.clip((observation - saved["obs_mean"]) / saved["obs_std"], -5, 5)
    expected = make_policy(spec, 15, 3, saved["genome"][None]).act(x[None])[0]
    np.testing.assert_array_equal(Controller(load_best_policy(run_dir)).act(observation),
                                  expected)
    log = tmp_path / "controller.log"
    with open(log, "w") as stream:
        proc = subprocess.Popen([sys.executable, "-m", "es_evaluators.controller_node",
                                 "--ros-args", "-p", f"policy:={run_dir}"], env=env, cwd=REPO,
                                stdout=stream, stderr=subprocess.STDOUT)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = Node("robot", context=context)
    actions: list[list[float]] = []
    node.create_subscription(Float64MultiArray, "/controller/action",
                             lambda m: actions.append(list(m.data)), SENSOR_QOS)
    pub = node.create_publisher(Float64MultiArray, "/controller/observation", SENSOR_QOS)
    try:
        assert spinning.spin_until(node, 30, lambda: pub.get_subscription_count() > 0), \
            log.read_text()
        pub.publish(Float64MultiArray(data=observation.tolist()))
        assert spinning.spin_until(node, 10, lambda: len(actions) > 0), log.read_text()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.terminate()
        proc.wait(timeout=10)
    np.testing.assert_array_equal(actions[0], expected)
    text = log.read_text()
    assert "running the best policy of ppo from run directory" in text
    assert "(pybullet/Hopper" in text


def test_a_ppo_run_post_evaluated_in_its_optimizer_gives_the_same_numbers(tmp_path):
    """es-evolve --in-process: PPO trains in its own processes as always, and its
    post-evaluations and final test run in the optimizer instead of on an evaluator, on the
    same episodes: the numbers of the evaluator-served run."""
    ppo_evolve(tmp_path / "served", isolated_ros_env(), "--evaluators", "1")
    ppo_evolve(tmp_path / "here", isolated_ros_env(), "--in-process")
    served = read_run(tmp_path / "served" / "ppo" / "bag")
    here = read_run(tmp_path / "here" / "ppo" / "bag")
    assert [r.post_eval_fitness for r in here.rows] == [r.post_eval_fitness for r in served.rows]
    np.testing.assert_array_equal(here.final_test.episode_returns,
                                  served.final_test.episode_returns)
    assert [r.evaluators_alive for r in here.rows] == [0, 0]
