"""A burst of large requests: round trips of concurrent Evaluate calls, Fast DDS's heartbeat
period as the default (3 s) and as es_ros2's profile sets it (0.1 s). Prints, never asserts.

    .venv/bin/python benchmarks/bench_burst.py [--processes 5] [--nodes 2] [--rounds 8]

What a post-evaluation does at scale: one client sends the same Humanoid genome (166,673
float32, 667 KB) to ``processes × nodes`` load evaluators at once (``benchmarks/load_pool.py``:
real evaluator nodes whose evaluation sleeps; ten episodes of ten steps, 44 ms), and waits for
every answer; ``rounds`` bursts. A lost fragment of a RELIABLE
sample is resent only after the writer's next periodic heartbeat, so with the default the
round trips that lose one take 3 s more. Each setting runs in fresh processes (Fast DDS reads
the profile when DDS starts), in the same benchmark run: the baseline names a profile equal to
es_ros2's but for the period, Fast DDS's default. The double pole's genome (165 floats, one
packet) is timed too, as the case without fragments.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from es_optimizer.ros import dds  # noqa: E402

#: (task, options, policy) per case: the Humanoid genome of params/humanoid.yaml (166,673
#: float32, 667 KB: fragmented) and the double pole's (params/double_pole.yaml: 165, one packet).
CASES = {
    "humanoid": ("load/Humanoid", {"observation": "v4"},
                 {"type": "feedforward", "hidden": [256, 256], "output": "linear",
                  "init": "normc"}),
    "double_pole": ("load/DoublePole", {},
                    {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}),
}


def fastdds_default_profile(directory: Path) -> Path:
    """es_ros2's profile with the heartbeat period put back to Fast DDS's default, 3 s."""
    text = dds.PROFILE.read_text()
    period = "<sec>0</sec>\n        <nanosec>100000000</nanosec>"
    if period not in text:
        raise SystemExit(f"bench_burst: {dds.PROFILE} no longer states the 0.1 s period")
    path = directory / "fastdds_default_heartbeat.xml"
    path.write_text(text.replace(period, "<sec>3</sec>\n        <nanosec>0</nanosec>"))
    return path


def measure(processes: int, nodes: int, rounds: int) -> dict:
    """Start the evaluator pools, time the bursts; round trips in seconds per case."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from es_interfaces.srv import Evaluate
    from es_optimizer.ros import convert
    from es_optimizer.ros.qos import SERVICE
    from es_tasks import policies, task_for
    from es_tasks.base import EvalConditions

    scratch = Path(tempfile.mkdtemp(prefix="bench_burst_"))
    pools = [subprocess.Popen(
        [sys.executable, str(REPO / "benchmarks/load_pool.py"), "--nodes", str(nodes),
         "--events", str(scratch / f"pool{i}.npz")], stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL) for i in range(processes)]
    dds.init()
    node = rclpy.create_node("bench_burst")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        clients = {}
        deadline = time.monotonic() + 120.0
        while len(clients) < processes * nodes or not all(
                c.service_is_ready() for c in clients.values()):
            if time.monotonic() > deadline:
                raise SystemExit(f"bench_burst: {len(clients)} of {processes * nodes} "
                                 f"evaluators found in 120 s")
            executor.spin_once(timeout_sec=0.1)
            for name, _ in node.get_node_names_and_namespaces():
                if name.startswith("load_evaluator") and name not in clients:
                    clients[name] = node.create_client(Evaluate, f"/{name}/evaluate",
                                                       qos_profile=SERVICE)
        conditions = EvalConditions(episode_seeds=np.arange(10), noise_keys=np.array([1]),
                                    max_steps=10, action_noise=0.0, normaliser=None)
        results = {}
        for case, (name, options, spec) in CASES.items():
            task = task_for(name, options)
            size = policies.num_params(spec, task.obs_dim, task.act_dim)
            times = []
            for _ in range(rounds):
                genome = np.random.default_rng().random(size, dtype=np.float32)
                sent = [(time.monotonic(), client.call_async(convert.evaluate_request(
                    name, options, spec, genome, conditions)))
                    for client in clients.values()]
                waiting = dict(enumerate(sent))
                while waiting:
                    executor.spin_once(timeout_sec=0.01)
                    for i, (t0, future) in list(waiting.items()):
                        if future.done():
                            times.append(time.monotonic() - t0)
                            del waiting[i]
                            if not future.result().ok:
                                raise SystemExit(f"bench_burst: an evaluation failed: "
                                                 f"{future.result().error}")
            results[case] = {"floats": size, "times": times}
        return results
    finally:
        for pool in pools:
            pool.send_signal(2)
        for pool in pools:
            pool.wait(timeout=30)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def run_setting(profile: Path, args: argparse.Namespace) -> dict:
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
               ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    out = subprocess.run(
        [sys.executable, __file__, "--measure", "--processes", str(args.processes), "--nodes",
         str(args.nodes), "--rounds", str(args.rounds)],
        env=env, capture_output=True, text=True, timeout=1800)
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if out.returncode != 0 or not lines:
        raise SystemExit(f"bench_burst: the measurement failed ({out.returncode}): "
                         f"{out.stderr.strip().splitlines()[-1:]}")
    return json.loads(lines[-1])


def summary(times: list[float]) -> str:
    t = np.asarray(times)
    return (f"median {np.median(t) * 1e3:7.1f} ms  p90 {np.quantile(t, 0.9) * 1e3:7.1f} ms  "
            f"max {t.max() * 1e3:7.1f} ms  over 1 s: {np.mean(t > 1.0):5.1%}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--processes", type=int, default=5)
    parser.add_argument("--nodes", type=int, default=2, help="evaluator nodes per process")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    for name in ("processes", "nodes", "rounds"):
        if getattr(args, name) < 1:
            print(f"bench_burst: --{name} must be >= 1, got {getattr(args, name)}",
                  file=sys.stderr)
            return 2
    if args.measure:
        print(json.dumps(measure(args.processes, args.nodes, args.rounds)))
        return 0
    count = args.processes * args.nodes
    print(f"bench_burst: {count} evaluators in {args.processes} processes, {args.rounds} "
          f"bursts of {count} concurrent Evaluate calls per case", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        settings = {"Fast DDS default (3 s)": fastdds_default_profile(Path(scratch)),
                    "es_ros2 profile (0.1 s)": dds.PROFILE}
        measured = {label: run_setting(profile, args) for label, profile in settings.items()}
    for case in CASES:
        floats = next(iter(measured.values()))[case]["floats"]
        print(f"{case} genome, {floats} float32:")
        for label, results in measured.items():
            print(f"  {label:24s} {summary(results[case]['times'])}")
        base, ours = (np.quantile(m[case]["times"], 0.9) for m in measured.values())
        print(f"  p90 ratio default / profile: {base / ours:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
