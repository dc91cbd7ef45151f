"""Observation → command latency of the controller for the Humanoid policy (prints, never
asserts).

    .venv/bin/python benchmarks/bench_controller.py [--observations 2000] [--no-dds]

The policy is the paper's Humanoid network (376 observations, 256-256 hidden, 17 outputs:
166,673 parameters, normalised inputs), a random genome; the observations are real ones of
mujoco/Humanoid (v4 observation) under random actions. On one core (BLAS threads pinned to 1
before numpy loads):

- in process: ``Controller.act`` (size and finiteness checks, normaliser, network) against
  the bare network call on an already normalised row, the same observations, this process;
- over DDS (unless ``--no-dds``): the round trip robot → controller node → robot of one
  Float64MultiArray, against the round trip through an echo node (the same QoS, the same
  message, no policy) in the same run: the difference is what the controller adds, of which
  the in-process figure is the network's share. Both nodes run as their own processes.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402 - the thread pinning must precede numpy
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from es_optimizer.controller import Controller  # noqa: E402
from es_optimizer.storage.policy_file import load_best_policy, save_policy  # noqa: E402
from es_tasks.gym_env import make_env  # noqa: E402
from es_tasks.normaliser import normalise  # noqa: E402
from es_tasks.policies import initial_genome, num_params  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TASK, OPTIONS = "mujoco/Humanoid", {"observation": "v4", "reward": "v4"}
SPEC = {"type": "feedforward", "hidden": [256, 256], "output": "linear", "init": "normc"}

ECHO = """
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from es_evaluators.controller_node import SENSOR_QOS
from es_optimizer.ros import dds
dds.init()
node = Node("echo")
pub = node.create_publisher(Float64MultiArray, "/bench/command", SENSOR_QOS)
node.create_subscription(Float64MultiArray, "/bench/state", pub.publish, SENSOR_QOS)
rclpy.spin(node)
"""


def humanoid_policy(run_dir: Path) -> tuple[object, np.ndarray]:
    """A random Humanoid policy saved as a run's files, and real observations [m, 376]."""
    env = make_env(TASK, max_steps=1000, **OPTIONS)
    rng = np.random.default_rng(0)
    obs_dim, act_dim = env.task.obs_dim, env.task.act_dim
    genome = initial_genome(SPEC, obs_dim, act_dim, rng)
    observations = []
    obs, _ = env.reset(seed=1)
    for _ in range(300):
        observations.append(obs)
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset(seed=len(observations))
    observations = np.array(observations)
    meta = {"run_id": "bench", "generation": 0, "task": TASK, "task_options": OPTIONS,
            "policy": SPEC, "obs_dim": obs_dim, "act_dim": act_dim, "fitness": 0.0,
            "normalise": True}
    save_policy(run_dir, meta, genome, observations.mean(0), observations.std(0) + 1e-2,
                env.task.action_low, env.task.action_high)
    return load_best_policy(run_dir), observations


def timed(fn, inputs: np.ndarray, repeats: int) -> np.ndarray:
    """Seconds per call of ``fn`` on each of ``repeats`` inputs (cycling through them)."""
    out = np.empty(repeats)
    for i in range(repeats):
        x = inputs[i % len(inputs)]
        t0 = time.perf_counter()
        fn(x)
        out[i] = time.perf_counter() - t0
    return out


def line(label: str, seconds: np.ndarray) -> str:
    us = seconds * 1e6
    return (f"{label:<44} median {np.median(us):8.1f} us   p99 {np.percentile(us, 99):8.1f} us"
            f"   max {us.max():8.1f} us")


def in_process(best, observations: np.ndarray, repeats: int) -> float:
    controller = Controller(best)
    normalised = np.array([normalise(o, best.normaliser) for o in observations])
    policy = controller.policy
    bare = timed(lambda x: policy.act(x[None, :]), normalised, repeats)
    full = timed(controller.act, observations, repeats)
    print(line("network alone (policy.act, normalised row)", bare))
    print(line("Controller.act (checks + normaliser + net)", full))
    print(f"  ratio Controller.act / network alone: {np.median(full) / np.median(bare):.2f}")
    return float(np.median(full))


def round_trips(command: list[str], observations: np.ndarray, repeats: int,
                env: dict) -> np.ndarray:
    """Seconds from publishing an observation on /bench/state to receiving the command on
    /bench/command, through the node ``command`` starts."""
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from es_evaluators.controller_node import SENSOR_QOS
    from es_optimizer.ros import dds, spinning
    from es_optimizer.ros.convert import packed

    proc = subprocess.Popen(command, env=env, cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.STDOUT)
    context = rclpy.Context()
    dds.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = Node("bench_robot", context=context)
    got: list[float] = []
    node.create_subscription(Float64MultiArray, "/bench/command",
                             lambda _m: got.append(time.perf_counter()), SENSOR_QOS)
    pub = node.create_publisher(Float64MultiArray, "/bench/state", SENSOR_QOS)
    try:
        if not spinning.spin_until(node, 60, lambda: pub.get_subscription_count() > 0
                                   and node.count_publishers("/bench/command") > 0):
            raise RuntimeError(f"{command[-1]} did not come up")
        spinning.spin_until(node, 1.0)
        out = np.empty(repeats)
        for i in range(repeats + 50):  # the first 50 warm the path up
            msg = Float64MultiArray()
            msg.data = packed(observations[i % len(observations)], np.float64)
            count = len(got)
            t0 = time.perf_counter()
            pub.publish(msg)
            if not spinning.spin_until(node, 5, lambda c=count: len(got) > c):
                raise RuntimeError("no command within 5 s")
            if i >= 50:
                out[i - 50] = got[-1] - t0
        return out
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.terminate()
        proc.wait(timeout=10)


def over_dds(run_dir: Path, observations: np.ndarray, repeats: int, in_process_s: float
             ) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(100 + os.getpid() % 100),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", RMW_IMPLEMENTATION="rmw_fastrtps_cpp")
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE",)})
    echo = round_trips([sys.executable, "-c", ECHO], observations, repeats, env)
    controller = round_trips(
        [sys.executable, "-m", "es_evaluators.controller_node", "--ros-args", "-p",
         f"policy:={run_dir}", "-p", "observation_topic:=/bench/state", "-p",
         "action_topic:=/bench/command", "-p", "watchdog_s:=0.0"],
        observations, repeats, env)
    print(line("DDS round trip through an echo node", echo))
    print(line("DDS round trip through the controller node", controller))
    added = np.median(controller) - np.median(echo)
    print(f"  the controller adds {added * 1e6:.1f} us to the round trip (median), "
          f"{added / in_process_s:.2f} x its in-process Controller.act; ratio controller / "
          f"echo round trip: {np.median(controller) / np.median(echo):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observations", type=int, default=2000)
    parser.add_argument("--no-dds", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp)
        best, observations = humanoid_policy(run_dir)
        n = num_params(SPEC, best.obs_dim, best.act_dim)
        print(f"{TASK} {OPTIONS}: {best.obs_dim} observations -> {best.act_dim} commands, "
              f"{n} parameters; {args.observations} observations; one BLAS thread")
        in_process_s = in_process(best, observations, args.observations)
        if not args.no_dds:
            over_dds(run_dir, observations, min(args.observations, 1000), in_process_s)


if __name__ == "__main__":
    main()
