"""The optimizer at scale, by simulation: the real optimizer node against 8–256 load evaluators.

The evaluators are a load generator, not evaluators: nodes of the ``load`` family
(:mod:`es_tasks.load`) whose evaluation is a sleep of the real task's measured time
(Humanoid, λ = 500: 0.44 s per candidate; the long double pole: 0.017 s per candidate of
50 episodes; both with full-length episodes), many nodes per process
(``benchmarks/load_pool.py``), so that one machine can offer the optimizer hundreds of them.
For each evaluator count and problem it runs a few generations of the real optimizer node
(``python -m es_optimizer.optimizer_node`` with the problem's params file, task ``load/…``,
separate processes, real DDS on localhost, a random ROS_DOMAIN_ID, no recorder) and reports,
over the generations after the first ``WARM_UP``:

- the generation period: the mean of the optimizer's ``generation_wall_s``, a generation's
  start to the next one's, which means the same at every ``pipeline_depth`` (the statistics'
  stamps are shown beside it: at depth > 1 they bunch up, several post-evaluations finishing
  at once);
- two ideals: the work divided evenly, W / N (W: every candidate's and post-evaluation
  episode's sleep), and the schedule's own critical path (the largest first-round lease, as the
  real ``LeaseBook`` grants them, plus the largest post-evaluation chunk, as the real
  ``PostEvalSchedule`` splits them), which no optimizer can beat with this lease protocol;
- the overhead share 1 − (W / N) / period, and the share beyond the schedule
  1 − schedule / period;
- the optimizer process's own CPU seconds per generation (``/proc/<pid>/stat``), so that its
  cost is told apart from a machine overloaded by hundreds of evaluator threads, and the
  evaluator processes' CPU use;
- the leases per second and the RequestWork + SubmitResults calls per second it served
  (counted by the load evaluators: a lease is one of each, a refused request one RequestWork);

then fits ``period(N) = schedule(N) + S + c · calls(N)`` (S: serial seconds per generation;
c: optimizer seconds per call served; calls(N): the RequestWork + SubmitResults + Evaluate
calls of a generation, measured) and projects the speed-up to 1,000 evaluators (docs/scaling.md
states the model and the figures). With ``--profile DIR`` the optimizer runs under cProfile
(slower: the profile shows where its time goes, not how long it takes) and a summary by
category is printed.

    .venv/bin/python benchmarks/bench_scale.py [--evaluators 8,32,128,256]
        [--problems humanoid,double_pole] [--quick] [--profile DIR] [--episode-steps S]
        [--processes 16] [--no-pin] [overrides name:=value ...]
    .venv/bin/python benchmarks/bench_scale.py --measure   # the real tasks' seconds per step

No assertion on time: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import math
import os
import pstats
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_system import values_of  # noqa: E402

from es_optimizer.dispatch.leases import LeaseBook  # noqa: E402
from es_optimizer.evaluation import evaluate  # noqa: E402
from es_optimizer.evolve_cli import parameter_override, parse_overrides, read_params  # noqa: E402
from es_optimizer.run.config import RunConfig, resolve  # noqa: E402
from es_optimizer.run.evolution import Evolution  # noqa: E402
from es_optimizer.run.post_eval import PostEvalSchedule, post_eval_conditions  # noqa: E402
from es_optimizer.run.work import work_of  # noqa: E402
from es_tasks import task_for  # noqa: E402
from es_tasks.load import LoadTask  # noqa: E402

#: Generations left out of the timing: discovery, service clients settling, first leases.
WARM_UP = 1
EVALUATOR_COUNTS = (8, 32, 128, 256)
PROJECTED = (1, 8, 32, 128, 256, 512, 1000)
#: Wall seconds of timed generations to aim at per case (keeps a full run near 10 minutes).
TIMED_SECONDS = 15.0


@dataclass(frozen=True)
class Problem:
    params: Path
    task: str  # the load task
    real_task: str  # what it stands in for
    overrides: dict[str, str] = field(default_factory=dict)


PROBLEMS = {
    "humanoid": Problem(REPO / "params/humanoid.yaml", "load/Humanoid", "mujoco/Humanoid",
                        {"popsize": "500"}),
    "double_pole": Problem(REPO / "params/double_pole.yaml", "load/DoublePole",
                           "cartpole/LongDoublePole"),
}


# --- the problem as the optimizer sees it ------------------------------------------------


@dataclass
class Setting:
    """One problem's resolved run configuration, its load task and the work of a generation."""

    problem: Problem
    overrides: dict[str, str]
    config: RunConfig
    task: LoadTask
    num_ids: int

    @property
    def candidate_s(self) -> float:
        return self.task.seconds_for(1, self.config.episodes, self.config.max_steps)

    @property
    def episode_s(self) -> float:
        return self.task.seconds_for(1, 1, self.config.max_steps)

    @property
    def work_s(self) -> float:
        """W: evaluator seconds of one generation, post-evaluation included."""
        return self.num_ids * self.candidate_s + self.config.post_eval_episodes * self.episode_s

    def schedule(self, evaluators: int) -> tuple[float, int, int]:
        """(critical path in seconds, leases, post-evaluation chunks) of one generation on
        ``evaluators`` idle evaluators, leases granted by the real lease book."""
        book = LeaseBook(list(range(self.num_ids)), self.config.lease_timeout_s)
        sizes = []
        while (lease := book.grant(f"e{len(sizes)}", 2**31 - 1, evaluators, 0.0)) is not None:
            sizes.append(len(lease.candidate_ids))
        rounds = math.ceil(len(sizes) / evaluators)  # 1 with this lease book
        training = rounds * max(sizes) * self.candidate_s
        post = 0.0
        chunks = 0
        if self.config.post_eval_episodes:
            split = PostEvalSchedule(post_eval_conditions(self.config, 0, None), evaluators,
                                     self.config.lease_timeout_s).chunks
            chunks = len(split)
            post = max(len(c) for c in split) * self.episode_s
        return training + post, len(sizes), chunks


def setting_of(problem: Problem, extra: dict[str, str], episode_steps: int) -> Setting:
    overrides = {**problem.overrides, "task": problem.task, **extra}
    values = values_of(read_params(problem.params), overrides)
    options = yaml.safe_load(values["task_options"]) or {}
    if episode_steps:
        options["episode_steps"] = episode_steps
    values["task_options"] = overrides["task_options"] = yaml.safe_dump(
        options, default_flow_style=True).strip()
    task = task_for(values["task"], options)
    config = resolve(values, task)
    plan = Evolution(config, task).plan()
    return Setting(problem, overrides, config, task, len(plan.candidate_ids))


# --- processes ---------------------------------------------------------------------------


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pinned(cores: set[int] | None):
    return None if cores is None else (lambda: os.sched_setaffinity(0, cores))


@dataclass
class Measured:
    evaluators: int
    rows: list[dict]  # one per generation: stats fields and CPU readings at its arrival
    events: np.ndarray  # [m, 2]: time.time() of each work request, 1 if it got a lease
    profile: Path | None
    start: dict  # readings when the optimizer process started (stamp, received, CPU)


def run_case(setting: Setting, evaluators: int, generations: int, processes: int,
             pin: bool, profile_dir: Path | None, scratch: Path,
             evaluator_args: list[str]) -> Measured:
    """Run the optimizer node against ``evaluators`` load evaluators; what it published."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from es_interfaces.msg import GenerationStats
    from es_optimizer.ros import dds, names
    from es_optimizer.ros.qos import STREAM

    cores = sorted(os.sched_getaffinity(0))
    optimizer_cores = {cores[-1]} if pin and len(cores) > 1 else None
    other_cores = set(cores[:-1]) if optimizer_cores else None
    domain = random.SystemRandom().randint(1, 200)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               RMW_IMPLEMENTATION="rmw_fastrtps_cpp", PYTHONUNBUFFERED="1")
    case = scratch / f"{setting.task.name.split('/')[1].lower()}_{evaluators}"
    case.mkdir(parents=True)
    count = min(processes, evaluators)
    # capacity = the fair share: without it the first evaluator to ask, before the others'
    # heartbeats are heard, leases the whole generation 0 (share = λ / 1) and its lease
    # expires after lease_timeout_s; with it every lease is what the steady state grants.
    share = math.ceil(setting.num_ids / evaluators)
    evaluator_args = ["--ros-args", "-p", f"capacity:={share}", *evaluator_args]
    per = [evaluators // count + (1 if i < evaluators % count else 0) for i in range(count)]
    pools = []
    for i, nodes in enumerate(per):
        log = open(case / f"pool{i}.log", "w")  # noqa: SIM115 - closed with the process
        pools.append((subprocess.Popen(
            [sys.executable, str(REPO / "benchmarks/load_pool.py"), "--nodes", str(nodes),
             "--events", str(case / f"pool{i}.npz"), *evaluator_args], env=env, stdout=log,
            stderr=subprocess.STDOUT, preexec_fn=pinned(other_cores)), log))
    deadline = time.monotonic() + 120.0
    while any("nodes up" not in (case / f"pool{i}.log").read_text() for i in range(count)):
        if time.monotonic() > deadline or any(p.poll() is not None for p, _ in pools):
            _stop(pools)
            raise SystemExit(f"bench_scale: evaluator pools did not start; see {case}")
        time.sleep(0.2)

    run_id = "scale"
    params = {**setting.overrides, "max_generations": str(generations), "run_id": run_id,
              "runs_dir": str(case / "runs"), "log_interval_s": "1000",
              "wait_for_recorder": "false", "final_test_episodes": "0"}
    args = ["--params-file", str(setting.problem.params)]
    for name, value in params.items():
        args += parameter_override(name, value)
    profile = case / "optimizer.prof" if profile_dir is not None else None
    prefix = ["-m", "cProfile", "-o", str(profile)] if profile else []
    command = [sys.executable, *prefix, "-m", "es_optimizer.optimizer_node", "--ros-args", *args]
    rows: list[dict] = []
    pids = [p.pid for p, _ in pools]
    context = Context()
    dds.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    monitor = rclpy.create_node("bench_scale_monitor", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor)
    optimizer_log = open(case / "optimizer.log", "w")  # noqa: SIM115
    start = {"stamp": time.time(), "received": time.time(), "optimizer_cpu": 0.0,
             "pool_cpu": sum(cpu_seconds(p) for p in pids)}
    optimizer = subprocess.Popen(command, env=env, stdout=optimizer_log,
                                 stderr=subprocess.STDOUT, preexec_fn=pinned(optimizer_cores))

    def on_stats(msg: GenerationStats) -> None:
        if msg.run_id == run_id:
            rows.append({"generation": msg.generation, "received": time.time(),
                         "stamp": msg.stamp.sec + 1e-9 * msg.stamp.nanosec,
                         "wall_s": msg.generation_wall_s, "eval_seconds": msg.eval_seconds,
                         "alive": msg.evaluators_alive, "optimizer_cpu": cpu_seconds(
                             optimizer.pid), "pool_cpu": sum(cpu_seconds(p) for p in pids)})

    monitor.create_subscription(GenerationStats, names.STATS, on_stats, STREAM)
    try:
        limit = time.monotonic() + 30.0 + 2.0 * generations * (setting.schedule(evaluators)[0]
                                                               + 1.0)
        while optimizer.poll() is None:
            executor.spin_once(timeout_sec=0.1)
            if time.monotonic() > limit:  # report what arrived: a collapse is a result
                print(f"  the optimizer took too long ({len(rows)} of {generations} "
                      f"generations); stopped it (logs in {case})", flush=True)
                optimizer.send_signal(signal.SIGINT)
                optimizer.wait(timeout=30)
                break
        end = time.monotonic() + 1.0
        while time.monotonic() < end and len(rows) < generations:
            executor.spin_once(timeout_sec=0.1)
    finally:
        optimizer_log.close()
        _stop(pools)
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown(context=context)
    if optimizer.returncode not in (0, 130):
        tail = (case / "optimizer.log").read_text().splitlines()[-1:]
        print(f"  the optimizer exited with {optimizer.returncode}: {' | '.join(tail)}",
              flush=True)
    parts = [np.load(path) for i in range(count) if (path := case / f"pool{i}.npz").exists()]
    if len(parts) < count:
        print(f"  {count - len(parts)} evaluator processes did not stop in time: their calls "
              f"are not counted", flush=True)
    events = np.concatenate([np.zeros((0, 2))] + [np.stack([p["time"], p["leased"]], axis=1)
                                                   for p in parts])
    rows.sort(key=lambda r: r["generation"])
    (case / "rows.yaml").write_text(yaml.safe_dump(rows))
    return Measured(evaluators, rows, events[np.argsort(events[:, 0])], profile, start)


def _stop(pools: list) -> None:
    for proc, _ in pools:
        proc.send_signal(signal.SIGINT)
    for proc, log in pools:
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


# --- analysis ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Point:
    """The steady-state figures of one (problem, evaluator count)."""

    evaluators: int
    generations: int
    period_s: float  # generation_wall_s: a generation's start to the next one's, any depth
    stats_period_s: float  # stats stamp to stats stamp (at pipeline_depth > 1 they bunch up)
    even_s: float  # W / N
    schedule_s: float  # critical path of the lease protocol
    optimizer_cpu_s: float  # per generation
    pool_cpu_per_s: float  # evaluator processes, CPU seconds per second
    leases: float  # per generation
    refused: float  # RequestWork calls answered without a lease, per generation
    chunks: int  # post-evaluation Evaluate calls per generation
    steady: bool = True  # False: too few generations arrived; counted from the start

    @property
    def calls(self) -> float:
        """Calls the optimizer served (RequestWork, SubmitResults) or made (Evaluate) per
        generation."""
        return 2 * self.leases + self.refused + self.chunks

    @property
    def overhead(self) -> float:
        return 1.0 - self.even_s / self.period_s

    @property
    def beyond_schedule(self) -> float:
        return 1.0 - self.schedule_s / self.period_s

    @property
    def optimizer_share(self) -> float:
        return self.optimizer_cpu_s / self.period_s


def point_of(setting: Setting, m: Measured) -> Point | None:
    """The steady state after the warm-up, or the generations that arrived counted from the
    optimizer's start when too few did (marked: not a steady state); None if none did."""
    rows = m.rows
    if not rows:
        return None
    warm_up = WARM_UP if len(rows) > WARM_UP else 0
    first = rows[warm_up - 1] if warm_up else m.start
    last = rows[-1]
    gens = len(rows) - warm_up
    span = last["stamp"] - first["stamp"]
    inside = (m.events[:, 0] >= first["stamp"]) & (m.events[:, 0] < last["stamp"])
    leases = float(m.events[inside, 1].sum())
    schedule, _, chunks = setting.schedule(m.evaluators)
    return Point(
        evaluators=m.evaluators, generations=gens,
        period_s=float(np.mean([r["wall_s"] for r in rows[warm_up:]])),
        stats_period_s=span / gens,
        even_s=setting.work_s / m.evaluators, schedule_s=schedule,
        optimizer_cpu_s=(last["optimizer_cpu"] - first["optimizer_cpu"]) / gens,
        pool_cpu_per_s=(last["pool_cpu"] - first["pool_cpu"]) / (last["received"]
                                                                 - first["received"]),
        leases=leases / gens, refused=(inside.sum() - leases) / gens, chunks=chunks,
        steady=bool(warm_up))


@dataclass(frozen=True)
class Model:
    """period(N) = schedule(N) + serial_s + call_s · calls(N)."""

    serial_s: float
    call_s: float

    @classmethod
    def fit(cls, points: list[Point]) -> Model:
        excess = np.array([p.period_s - p.schedule_s for p in points])
        calls = np.array([p.calls for p in points])
        if len(points) == 1:
            return cls(float(excess[0]), 0.0)
        a = np.stack([np.ones_like(calls), calls], axis=1)
        (serial, per_call), *_ = np.linalg.lstsq(a, excess, rcond=None)
        return cls(max(0.0, float(serial)), max(0.0, float(per_call)))


def projected_calls(setting: Setting, points: list[Point], evaluators: int) -> float:
    """calls(N) beyond the measured points: 2 per lease and 1 per post-evaluation chunk, as
    the protocol grants them, plus refused requests per evaluator and generation as measured at
    the largest count (idle evaluators poll)."""
    _, leases, chunks = setting.schedule(evaluators)
    largest = max(points, key=lambda p: p.evaluators)
    return 2 * leases + chunks + largest.refused / largest.evaluators * evaluators


def report(name: str, setting: Setting, points: list[Point]) -> None:
    c = setting.config
    print(f"\n== {name}: {setting.task.name} standing in for {setting.problem.real_task} "
          f"(popsize {c.popsize}, {setting.num_ids} ids × {c.episodes} episodes of "
          f"{setting.task.steps_per_episode(c.max_steps)} steps, post-eval "
          f"{c.post_eval_episodes} episodes; {setting.candidate_s:.4g} s per candidate, "
          f"W = {setting.work_s:.4g} evaluator-s per generation)")
    print(f"{'N':>5} {'gens':>4} {'period':>8} {'stats':>8} {'W/N':>8} {'sched':>8} "
          f"{'ovh %':>6} {'>sch %':>6} {'optCPU':>7} {'opt %':>6} {'evCPU/s':>7} "
          f"{'leases/s':>8} {'calls/s':>8} {'leases':>6} {'refused':>7}")
    for p in points:
        print(f"{p.evaluators:5d} {p.generations:4d} {p.period_s:8.3f} {p.stats_period_s:8.3f} "
              f"{p.even_s:8.3f} {p.schedule_s:8.3f} {100 * p.overhead:6.1f} "
              f"{100 * p.beyond_schedule:6.1f} {p.optimizer_cpu_s:7.3f} "
              f"{100 * p.optimizer_share:6.1f} {p.pool_cpu_per_s:7.2f} "
              f"{p.leases / p.period_s:8.1f} {(2 * p.leases + p.refused) / p.period_s:8.1f} "
              f"{p.leases:6.0f} {p.refused:7.0f}" + ("" if p.steady else
                                                      "  (no steady state: from the start)"))
    steady = [p for p in points if p.steady]
    if not steady:
        print("no steady state reached: no model")
        return
    model = Model.fit(steady)
    print(f"model: period(N) = schedule(N) + {model.serial_s:.4f} s + {1e3 * model.call_s:.3f} "
          f"ms × calls(N)  (fitted on N = {', '.join(str(p.evaluators) for p in steady)})")
    print(f"{'N':>5} {'period':>8} {'speed-up':>8} {'ideal':>8} {'efficiency':>10}")
    one = setting.work_s
    for n in PROJECTED:
        schedule = setting.schedule(n)[0]
        period = schedule + model.serial_s + model.call_s * projected_calls(setting, steady, n)
        print(f"{n:5d} {period:8.3f} {one / period:8.1f} {one / schedule:8.1f} "
              f"{one / period / n:10.3f}")


# --- cProfile summary ---------------------------------------------------------------------

#: (category, substrings of "file:function" whose cumulative time it counts), most specific
#: first; a function is counted in the first category it matches.
CATEGORIES = (
    ("RequestWork callback", ("on_request_work",)),
    ("SubmitResults callback", ("on_submit_results",)),
    ("heartbeat callback", ("on_status",)),
    ("post-evaluation loop", ("spread.py:poll", "spread.py:ready", "spread.py:takers")),
    ("waiting in rcl_wait", ("wait_for_ready_callbacks", "_wait_for_ready_callbacks")),
    ("checkpoint", ("checkpoint",)),
    ("plan + conclude (algorithm)", ("evolution.py:plan", "evolution.py:conclude")),
)
DETAIL = ("offer_work", "grant", "release_holder", "alive", "admit", "submission", "check",
          "sign", "tick", "expire", "dead", "waiting", "service_is_ready", "__call__",
          "_take", "get_logger", "warning", "info", "ready",
          "create_client", "service_send_response", "keep_going")


def summarise_profile(path: Path) -> None:
    stats = pstats.Stats(str(path))
    table = stats.stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    total = max(ct for (_, _, name), (_, _, _, ct, _) in table.items() if name == "<module>")
    print(f"\ncProfile of the optimizer ({path}): {total:.2f} s in all")
    for label, keys in CATEGORIES:
        hits = [(k, v) for k, v in table.items()
                if any(s in f"{Path(k[0]).name}:{k[2]}" for s in keys)]
        cum = max((v[3] for _, v in hits), default=0.0)
        calls = max((v[1] for _, v in hits), default=0)
        print(f"  {label:30s} {cum:8.2f} s {100 * cum / total:5.1f} %  {calls:8d} calls")
    print("  inside those, by function (cumulative s, calls, µs per call):")
    for key, value in sorted(table.items(), key=lambda kv: -kv[1][3]):
        name = f"{Path(key[0]).name}:{key[2]}"
        if any(key[2] in (d, f"<built-in method rclpy._rclpy_pybind11.{d}>") for d in DETAIL) \
                and value[3] > 0.01 * total:
            print(f"    {name:45s} {value[3]:8.2f} s {value[1]:8d} "
                  f"{1e6 * value[3] / max(1, value[1]):8.1f}")
    print("  top 15 by own time:")
    for key, value in sorted(table.items(), key=lambda kv: -kv[1][2])[:15]:
        print(f"    {Path(key[0]).name}:{key[1]}:{key[2]:35s} {value[2]:8.2f} s "
              f"{value[1]:8d} calls")


# --- the real tasks' cost -------------------------------------------------------------------


def measure(seconds: float = 3.0) -> None:
    """Seconds per environment step of the real tasks, through the evaluators' own evaluate:
    generation 0 of the paper's protocol (short episodes: random policies fall at once), and
    for the double pole the LQR reference controller (long episodes)."""
    from es_tasks.cartpole.reference_controller import lqr_genome

    def timed(call) -> tuple[float, int]:
        call()  # warm-up: JIT, noise table
        t0, steps, runs = time.perf_counter(), 0, 0
        while time.perf_counter() - t0 < seconds or runs < 2:
            steps += int(call().steps.sum())
            runs += 1
        return (time.perf_counter() - t0) / steps, steps // runs

    for name, problem in PROBLEMS.items():
        values = values_of(read_params(problem.params), problem.overrides)
        task = task_for(values["task"], yaml.safe_load(values["task_options"]) or {})
        config = resolve(values, task)
        plan = Evolution(config, task).plan()
        work = work_of(config, plan)
        for k in (1, 2, 4):
            ids = plan.candidate_ids[:k]
            per_step, steps = timed(lambda ids=ids, t=task, w=work: evaluate(t, w, ids))
            print(f"{task.name}: lease of {k}, generation 0: {per_step:.3g} s per step "
                  f"({steps / k / config.episodes:.0f} steps per episode)")
        if name == "double_pole":
            from es_tasks import EvalConditions, make

            pole = make("cartpole/LongDoublePole")  # the LQR gains are for the default physics
            for k in (1, 2):
                genomes = np.stack([lqr_genome()] * k)
                conditions = EvalConditions(episode_seeds=np.arange(config.episodes),
                                            noise_keys=np.arange(k), max_steps=config.max_steps)
                per_step, steps = timed(lambda g=genomes, c=conditions, t=pole, s=config.policy:
                                        t.evaluate(g, s, c))
                print(f"{pole.name}: {k} × LQR controller: {per_step:.3g} s per step "
                      f"({steps / k / config.episodes:.0f} steps per episode)")


# --- main -----------------------------------------------------------------------------------


def counts(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected evaluator counts like 8,32,128,256, got "
                                         f"{text!r}")
    return values


def generations_for(setting: Setting, evaluators: int, quick: bool) -> int:
    period = setting.schedule(evaluators)[0] + 0.1
    timed = 2 if quick else min(20, max(2, math.ceil(TIMED_SECONDS / period)))
    return WARM_UP + timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--evaluators", type=counts, default=list(EVALUATOR_COUNTS))
    parser.add_argument("--problems", default="humanoid,double_pole",
                        help=f"comma-separated: {', '.join(PROBLEMS)}")
    parser.add_argument("--quick", action="store_true",
                        help="32 and 256 evaluators, 2 timed generations each")
    parser.add_argument("--generations", type=int, default=0,
                        help="generations per case, warm-up included (0: by time)")
    parser.add_argument("--episode-steps", type=int, default=0,
                        help="steps of every load episode (0: max_steps, full episodes)")
    parser.add_argument("--processes", type=int, default=16, help="evaluator processes")
    parser.add_argument("--wait-s", type=float, default=None,
                        help="the evaluators' wait_s parameter: longest pause between work "
                             "requests while idle (unset: the evaluator's default, 1.0)")
    parser.add_argument("--no-pin", action="store_true",
                        help="do not pin the optimizer to a core of its own")
    parser.add_argument("--profile", type=Path, default=None,
                        help="run the optimizer under cProfile; keep the profiles here")
    parser.add_argument("--measure", action="store_true",
                        help="measure the real tasks' seconds per step and exit")
    parser.add_argument("overrides", nargs="*", help="optimizer parameters, name:=value")
    args = parser.parse_intermixed_args()
    if args.measure:
        measure()
        return
    chosen = args.problems.split(",")
    unknown = [p for p in chosen if p not in PROBLEMS]
    if unknown:
        parser.error(f"unknown problem {unknown[0]!r}; expected one of {', '.join(PROBLEMS)}")
    for name, value in (("--processes", args.processes), ("--episode-steps",
                                                          args.episode_steps + 1)):
        if value < 1:
            parser.error(f"{name} must be >= {1 if name == '--processes' else 0}")
    if args.generations and args.generations <= WARM_UP:
        parser.error(f"--generations must be > {WARM_UP} (the warm-up), got {args.generations}")
    evaluator_counts = [32, 256] if args.quick else args.evaluators
    extra = parse_overrides(args.overrides)
    evaluator_args = [] if args.wait_s is None else ["-p", f"wait_s:={args.wait_s}"]
    scratch = Path(tempfile.mkdtemp(prefix="bench_scale_"))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    print(f"bench_scale: {os.cpu_count()} cores, optimizer pinned: {not args.no_pin}, "
          f"{args.processes} evaluator processes at most; scratch {scratch}")
    for name in chosen:
        setting = setting_of(PROBLEMS[name], extra, args.episode_steps)
        points = []
        for n in evaluator_counts:
            gens = args.generations or generations_for(setting, n, args.quick)
            t0 = time.monotonic()
            measured = run_case(setting, n, gens, args.processes, not args.no_pin,
                                args.profile, scratch, evaluator_args)
            point = point_of(setting, measured)
            if point is None:
                print(f"  {name}, {n} evaluators: no generation finished", flush=True)
            else:
                points.append(point)
            print(f"  {name}, {n} evaluators: {gens} generations in "
                  f"{time.monotonic() - t0:.0f} s", flush=True)
            if measured.profile is not None:
                args.profile.mkdir(parents=True, exist_ok=True)
                kept = args.profile / f"{name}_{n}.prof"
                measured.profile.replace(kept)
                summarise_profile(kept)
        if points:
            report(name, setting, points)


if __name__ == "__main__":
    main()
