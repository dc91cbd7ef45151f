"""sim_bridge + controller as separate processes over real DDS reproduce the in-process return
of a policy: exactly in lock-step (one step per command), and in real time within the
tolerance docs/deploy.md states.

The reference is the task's step-by-step env stepped in this process by the same Controller
core, and the batch evaluation of the same genome, episode seed and normaliser with no action
noise (the double pole's batch divides once at the end, so there it agrees up to rounding).
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

import es_tasks
from conftest import REPO
from es_optimizer.controller import Controller
from es_optimizer.ros import services, spinning
from es_optimizer.ros.qos import volatile
from es_optimizer.run.records import BestPolicy
from es_optimizer.storage.policy_file import load_best_policy, save_policy
from es_tasks import EvalConditions
from es_tasks.gym_env import make_env
from es_tasks.policies import initial_genome

RECURRENT = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}
FEEDFORWARD = {"type": "feedforward", "hidden": [16], "output": "tanh", "init": "normc"}
BINS = {"type": "feedforward", "hidden": [16], "output": "bins", "bins": 10, "init": "normc"}


def save_run_policy(run_dir: Path, task_name: str, options: dict, spec: dict,
                    normalise: bool, seed: int = 3, scale: float = 0.5) -> BestPolicy:
    """A random policy of ``spec`` for the task, saved as a run's best_policy files."""
    task = es_tasks.make(task_name, **options)
    rng = np.random.default_rng(seed)
    genome = initial_genome(spec, task.obs_dim, task.act_dim, rng)
    genome = (genome + rng.normal(0, scale, genome.size)).astype(np.float32)
    mean, std = ((rng.normal(0, 0.3, task.obs_dim), rng.uniform(0.5, 2, task.obs_dim))
                 if normalise else (None, None))
    meta = {"run_id": "deploy-test", "generation": 7, "task": task_name, "task_options": options,
            "policy": spec, "obs_dim": task.obs_dim, "act_dim": task.act_dim, "fitness": 0.0,
            "normalise": normalise}
    run_dir.mkdir(parents=True, exist_ok=True)
    save_policy(run_dir, meta, genome, mean, std, task.action_low, task.action_high)
    if hasattr(task, "close"):
        task.close()
    return load_best_policy(run_dir)


def in_process_rewards(best: BestPolicy, max_steps: int, seed: int) -> list[float]:
    """The rewards of episode ``seed`` with the env and the controller in this process."""
    env = make_env(best.task, max_steps=max_steps, **best.task_options)
    controller = Controller(best)
    try:
        obs, _ = env.reset(seed=seed)
        rewards = []
        while True:
            obs, reward, terminated, truncated, _ = env.step(
                controller.act(np.asarray(obs, np.float64).ravel()))
            rewards.append(reward)
            if terminated or truncated:
                return rewards
    finally:
        env.close()


def batch_return(best: BestPolicy, max_steps: int, seed: int) -> tuple[float, int]:
    """(return, steps) of the batch evaluation of episode ``seed``, no action noise."""
    task = es_tasks.make(best.task, **best.task_options)
    conditions = EvalConditions(np.array([seed]), np.array([0]), max_steps, 0.0,
                                best.normaliser, 0.0)
    result = task.evaluate(best.genome[None], best.policy_spec, conditions)
    if hasattr(task, "close"):
        task.close()
    return float(result.episode_returns[0, 0]), int(result.episode_steps[0, 0])


@dataclass
class Deployment:
    """A sim_bridge and a controller process, and a node here that runs their episodes."""

    tmp_path: Path
    ros_env: dict
    bridge_args: list[str]
    controller_args: list[str]
    observation_topic: str = "/sim_bridge/observation"
    procs: list[subprocess.Popen] = field(default_factory=list)
    steps: list[dict[str, float]] = field(default_factory=list)

    def start(self) -> Deployment:
        for name, module, args in (("bridge", "es_evaluators.sim_bridge_node", self.bridge_args),
                                   ("controller", "es_evaluators.controller_node",
                                    ["-p", f"observation_topic:={self.observation_topic}",
                                     "-p", "action_topic:=/sim_bridge/commands",
                                     *self.controller_args])):
            with open(self.tmp_path / f"{name}.log", "w") as out:
                self.procs.append(subprocess.Popen(
                    [sys.executable, "-m", module, "--ros-args", *args], env=self.ros_env,
                    cwd=REPO, stdout=out, stderr=subprocess.STDOUT))
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(self.ros_env["ROS_DOMAIN_ID"]))
        self.node = Node("orchestrator", context=self.context)
        # every step report kept until taken: a loaded machine let this listener fall more than
        # SENSOR_QOS's five reports behind the lock-step loop once (CI), and one went missing
        step_sub = self.node.create_subscription(Float64MultiArray, "/sim_bridge/step",
                                                 self._on_step, volatile(10_000))
        self.reset_bridge = self.node.create_client(Trigger, "/sim_bridge/reset")
        self.reset_controller = self.node.create_client(Trigger, "/controller/reset")
        node = self.node
        ready = spinning.spin_until(node, 60, lambda: self.dead() or (
            self.reset_bridge.service_is_ready() and self.reset_controller.service_is_ready()
            and step_sub.get_publisher_count() >= 1))
        assert ready and not self.dead(), self.logs()
        # matched both ways, not merely discovered: the controller's command writer (its
        # reset answer counts its readers) and the bridge's links (its reset declines until)
        connected = spinning.spin_until(node, 30, lambda: self.dead() or " 1 subscriber" in (
            self.call(self.reset_controller, resend=True)))
        assert connected and not self.dead(), self.logs()
        return self

    def dead(self) -> bool:
        return any(proc.poll() is not None for proc in self.procs)

    def _on_step(self, msg: Float64MultiArray) -> None:
        names = msg.layout.dim[0].label.split(",")
        self.steps.append(dict(zip(names, msg.data, strict=True)))

    def call(self, client, timeout: float = 20.0, resend: bool = False) -> str:
        """Call a Trigger service until it succeeds (the bridge declines while its controller
        is not connected both ways); its answer. Only an idempotent call may be re-sent when
        its answer is lost (the controller's reset; the bridge's would start two episodes)."""
        end = time.monotonic() + timeout
        while True:
            result = services.call(self.node, client, Trigger.Request(),
                                   max(end - time.monotonic(), 0.1),
                                   attempt_s=2.0 if resend else None)
            if result.success:
                return result.message
            if time.monotonic() > end:
                raise AssertionError(f"{result.message}\n{self.logs()}")
            spinning.spin_until(self.node, 0.1)

    def episode(self, timeout: float = 60.0) -> list[dict[str, float]]:
        """Reset the controller, then the bridge; the step reports of the episode this
        started (a real-time bridge was running one already) until it ends."""
        self.call(self.reset_controller, resend=True)
        message = self.call(self.reset_bridge)
        seed = int(re.search(r"seed (\d+)", message).group(1))

        def reports() -> list[dict[str, float]]:
            return [s for s in self.steps if s["episode_seed"] == seed]

        done = spinning.spin_until(self.node, timeout, lambda: bool(reports()) and (
            reports()[-1]["terminated"] or reports()[-1]["truncated"]))
        assert done, f"{message}; {len(reports())} steps\n{self.logs()}"
        return reports()

    def logs(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()}"
                         for p in sorted(self.tmp_path.glob("*.log")))

    def stop(self) -> None:
        if getattr(self, "node", None) is not None:
            self.node.destroy_node()
            rclpy.shutdown(context=self.context)
        for proc in self.procs:
            proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def deployment(tmp_path, ros_env, monkeypatch, bridge_args, controller_args,
               observation_topic: str = "/sim_bridge/observation") -> Deployment:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return Deployment(tmp_path, ros_env, bridge_args, controller_args, observation_topic)


LOCKSTEP = [
    # task, options, spec, normalise, controller input, max_steps, episode seeds
    ("cartpole/LongDoublePole", {}, RECURRENT, True, "array", 200, (11, 12)),
    ("mujoco/HalfCheetah", {}, BINS, True, "joint_state", 100, (5,)),
    ("pybullet/Hopper", {"reward": "rl"}, FEEDFORWARD, True, "array", 150, (9,)),
]


@pytest.mark.parametrize(("task", "options", "spec", "normalise", "input_kind", "max_steps",
                          "seeds"), LOCKSTEP, ids=[c[0] for c in LOCKSTEP])
def test_lockstep_over_dds_reproduces_the_in_process_return(
        tmp_path, ros_env, monkeypatch, task, options, spec, normalise, input_kind, max_steps,
        seeds):
    run_dir = tmp_path / "run"
    best = save_run_policy(run_dir, task, options, spec, normalise)
    observation_topic = ("/sim_bridge/joint_states" if input_kind == "joint_state"
                         else "/sim_bridge/observation")
    # a ROS parameter value is YAML: the mapping travels as a quoted string
    options_args = (["-p", 'task_options:="{' + ", ".join(f"{k}: {v}" for k, v in
                                                        options.items()) + '}"']
                    if options else [])
    run = deployment(
        tmp_path, ros_env, monkeypatch,
        ["-p", f"task:={task}", *options_args, "-p", "mode:=lockstep",
         "-p", f"max_steps:={max_steps}", "-p", f"seed:={seeds[0]}"],
        ["-p", f"policy:={run_dir}", "-p", f"input:={input_kind}", "-p", "watchdog_s:=0.0"],
        observation_topic)
    try:
        run.start()
        episodes = [run.episode() for _ in seeds]
    finally:
        run.stop()
    for seed, steps in zip(seeds, episodes, strict=True):
        assert {s["episode_seed"] for s in steps} == {seed}
        expected = in_process_rewards(best, max_steps, seed)
        assert [s["reward"] for s in steps] == expected  # step for step, bit for bit
        assert steps[-1]["episode_return"] == sum(expected)
        batch, batch_steps = batch_return(best, max_steps, seed)
        assert batch_steps == len(steps)
        if task.startswith("cartpole/"):
            assert np.isclose(sum(expected), batch, rtol=1e-12)
        else:
            assert sum(expected) == batch
    if len(seeds) > 1:  # the reset restarted the recurrent state: different episodes differ
        assert [s["reward"] for s in episodes[0]] != [s["reward"] for s in episodes[1]] or (
            len(episodes[0]) != len(episodes[1]))
    text = run.logs()
    assert "observation refused" not in text and "command refused" not in text, text


def test_realtime_matches_lockstep_until_the_first_late_command(tmp_path, ros_env, monkeypatch):
    """At the task's own control period (HalfCheetah: 50 ms), every step whose command came
    in time is the in-process step, bit for bit: the rewards agree exactly up to the first
    stale tick (a command late, the previous one held), which the bridge counts and reports.
    After it the trajectories part (docs/deploy.md gives the measured rates)."""
    run_dir, max_steps = tmp_path / "run", 40
    best = save_run_policy(run_dir, "mujoco/HalfCheetah", {}, BINS, True)
    run = deployment(
        tmp_path, ros_env, monkeypatch,
        ["-p", "task:=mujoco/HalfCheetah", "-p", "mode:=realtime", "-p",
         f"max_steps:={max_steps}", "-p", "seed:=20"],
        ["-p", f"policy:={run_dir}", "-p", "watchdog_s:=0.0"])
    try:
        run.start()
        steps = run.episode()
    finally:
        run.stop()
    assert len(steps) == max_steps and steps[-1]["truncated"]  # HalfCheetah never falls
    stale = [int(s["stale_commands"]) for s in steps]
    assert stale == sorted(stale)
    in_time = next((i for i, n in enumerate(stale) if n), max_steps)  # before the first late
    expected = in_process_rewards(best, max_steps, int(steps[0]["episode_seed"]))
    assert [s["reward"] for s in steps][:in_time] == expected[:in_time]
    assert steps[0]["episode_seed"] == 21  # the episode after the one started at launch
