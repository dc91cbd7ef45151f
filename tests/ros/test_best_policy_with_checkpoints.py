"""The run's best-policy files are written with its checkpoints: between two checkpoints an
improvement is published (``/es/best``, the bag) but its files wait, so after a crash they
name the policy of the checkpoint the run resumes from; the last generation always has both.
A real optimizer node evaluating in its own process, stepped generation by generation as
its loop steps them."""

from __future__ import annotations

import time

import rclpy

from conftest import isolated_ros_env
from es_optimizer.dispatch.here import evaluate_generation, judge_here
from es_optimizer.evolve_cli import parameter_override
from es_optimizer.optimizer_node import OptimizerNode
from es_optimizer.storage.checkpoint import load
from es_optimizer.storage.policy_file import load_best_policy

GENERATIONS = 8


def _node(tmp_path) -> OptimizerNode:
    overrides = {"task": "cartpole/LongDoublePole", "protocol": "paper", "popsize": "6",
                 "episodes": "3", "max_steps": "60", "post_eval_episodes": "4",
                 "policy": "{type: recurrent, hidden: 4, output: tanh, init: xavier}",
                 "max_generations": str(GENERATIONS), "checkpoint_interval_s": "1000.0",
                 "evaluate_in_process": "true", "record_in_process": "true",
                 "run_id": "files", "runs_dir": str(tmp_path)}
    args = ["--ros-args"]
    for name, value in overrides.items():
        args += parameter_override(name, value)
    return OptimizerNode(args)


def test_best_policy_files_are_written_with_the_checkpoints(tmp_path):
    rclpy.init(domain_id=int(isolated_ros_env()["ROS_DOMAIN_ID"]))
    node = None
    try:
        node = _node(tmp_path)
        driver, run_dir = node.driver, node.run_dir
        improved_between = 0
        while not driver.over:
            work = driver.next_work(time.monotonic())
            node.out.generation(work)
            evaluate_generation(driver.current, node.task)
            driver.conclude(time.monotonic())
            node.finish_generation(judge_here(driver.post_evaluation(), node.task,
                                              node.config.policy))
            run_dir.writes.flush()
            saved = load_best_policy(run_dir.path)
            checkpointed = load(run_dir.checkpoint_path)["best"]["generation"]
            assert saved.generation == checkpointed  # the files agree with the checkpoint
            best = driver.run.best
            improved_between += best.generation == work.generation != checkpointed
        assert improved_between > 0  # an improvement waited for a checkpoint
        assert work.generation == GENERATIONS - 1
        assert saved.generation == driver.run.best.generation  # the last generation has both
    finally:
        if node is not None:
            node.run_dir.writes.close(raise_failure=False)
            node.destroy_node()
        rclpy.shutdown()
