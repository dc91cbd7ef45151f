"""End-to-end speed of the ROS 2 system against the same generations in one process.

For a params file (default: HalfCheetah, popsize 40) it runs G generations twice:
  (a) in one process pinned to one core: Evolution.plan → evaluate every candidate →
      conclude → post-evaluate, the very code the nodes run, without any middleware;
  (b) an optimizer node and N evaluator nodes (separate processes, real DDS, localhost),
      or, with ``--in-process``, an optimizer node evaluating in its own process
      (``evaluate_in_process``) and writing its own bag (``record_in_process``), no other
      node: es-experiment --in-process's run. Then the wall time of a generation outside its
      evaluation, measured in the node itself, less the same in (a) (the loop's planning,
      conclusion and statistics), is what the node adds to the loop (publications, the bag,
      the files).
It prints the speed-up (a)/(b) over the generations after the first two (warm-up: JIT
caches, noise tables, simulator start-up; (b)'s wall time from the generations' stamps),
the share of (b)'s wall time not spent inside evaluation, 1 − Σ eval_seconds / (N · wall),
and the CPU the optimizer and the recorder
processes spent per generation over those generations (from /proc, between the generations'
stamps: start-up left out). Both runs must give the same fitness
(best and mean of every generation), which the script checks. No assertion on time: the
machine is shared and noisy.

    .venv/bin/python benchmarks/bench_system.py [--params params/halfcheetah.yaml]
        [--generations 11] [--evaluators 2 | --in-process] [overrides name:=value ...]
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
#: Generations left out of the timing: JIT caches, noise tables and simulators start up.
WARM_UP = 2
sys.path.insert(0, str(REPO))

from proc_cpu import CpuTrace  # noqa: E402

from es_optimizer.bag.reader import read_run  # noqa: E402
from es_optimizer.evolve_cli import (  # noqa: E402
    parameter_override,
    parse_overrides,
    read_params,
)
from es_optimizer.run.config import PARAMETERS, resolve  # noqa: E402
from es_optimizer.run.local import evolve_locally  # noqa: E402
from es_tasks import family_of, task_for  # noqa: E402


def values_of(params: dict, overrides: dict[str, str]) -> dict:
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update(params)
    types = {spec.name: spec.type for spec in PARAMETERS}
    for name, text in overrides.items():  # a string parameter keeps its text (YAML mappings)
        values[name] = text if types.get(name) is str else yaml.safe_load(text)
    return values


def in_process(values: dict, generations: int) -> tuple[list[tuple[float, float]],
                                                        list[tuple[float, float]]]:
    """Per-generation (wall, evaluation) seconds and (best, mean) fitness of the
    middleware-free run."""
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    try:
        return _in_process(values, generations)
    finally:
        os.sched_setaffinity(0, cores)  # the node processes started later inherit the mask


def _in_process(values: dict, generations: int) -> tuple[list[tuple[float, float]],
                                                         list[tuple[float, float]]]:
    task = task_for(values["task"], yaml.safe_load(values["task_options"]) or {})
    run = evolve_locally(resolve(values, task), task, generations)
    return ([(g.wall_s, g.row.eval_seconds) for g in run],
            [(float(g.fitness.max()), float(g.fitness.mean())) for g in run])


def distributed(params_path: Path, overrides: dict[str, str], generations: int,
                evaluators: int, family: str) -> tuple[list[dict], dict[str, CpuTrace]]:
    """Per-generation rows (from the recorded bag) of the same run done by an optimizer node,
    ``evaluators`` evaluator nodes and a recorder (none with ``evaluate_in_process``: the
    optimizer records its run), and the CPU traces of the optimizer and the recorder."""
    runs = Path(tempfile.mkdtemp(prefix="bench_system_"))
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 200)), PYTHONUNBUFFERED="1")
    here = overrides.get("evaluate_in_process") == "true"
    commands = [[f"es_evaluators.{family}_evaluator"]] * evaluators
    if not here:
        commands.insert(0, ["es_optimizer.recorder_node", "--ros-args", "-p",
                            f"runs_dir:={runs}", "-p", "run_id:=bench"])
    procs = [subprocess.Popen([sys.executable, "-m", *command], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for command in commands]
    traces = {} if here else {"recorder": CpuTrace(procs[0].pid)}
    args = ["--params-file", str(params_path)]
    recording = {"record_in_process": "true"} if here else {"wait_for_recorder": "true"}
    for name, value in {**overrides, "max_generations": str(generations), "run_id": "bench",
                        "runs_dir": str(runs), "log_interval_s": "1000", **recording}.items():
        args += parameter_override(name, value)
    try:
        optimizer = subprocess.Popen([sys.executable, "-m", "es_optimizer.optimizer_node",
                                      "--ros-args", *args], env=env)
        traces["optimizer"] = CpuTrace(optimizer.pid)
        for trace in traces.values():
            trace.start()
        if optimizer.wait() != 0:
            raise SystemExit(f"bench_system: the optimizer failed ({optimizer.returncode})")
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)  # the recorder finalises its last piece
            proc.wait()
    return [row.__dict__ for row in read_run(runs / "bench/bag", arrays=False).rows], traces


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", type=Path, default=REPO / "params/halfcheetah.yaml")
    parser.add_argument("--generations", type=int, default=11)
    parser.add_argument("--evaluators", type=int, default=2)
    parser.add_argument("--in-process", action="store_true",
                        help="no evaluator nodes: the optimizer evaluates in its own process")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_intermixed_args()
    overrides = parse_overrides(args.overrides)
    if args.in_process:
        args.evaluators, overrides["evaluate_in_process"] = 0, "true"
    values = values_of(read_params(args.params), overrides)
    family = family_of(values["task"])

    times, fitness = in_process(values, args.generations)
    rows, traces = distributed(args.params, overrides, args.generations, args.evaluators,
                               family)
    same = fitness == [(r["fitness_best"], r["fitness_mean"]) for r in rows]
    steady = slice(WARM_UP, None)
    base = sum(wall for wall, _ in times[steady])
    base_outside = base - sum(evaluation for _, evaluation in times[steady])
    # from the last warm-up generation's end to the last one's: a composed run publishes a
    # generation's statistics after its period ends (generation_wall_s), so their sum misses that
    wall = rows[-1]["stamp"] - rows[WARM_UP - 1]["stamp"]
    evals = sum(r["eval_seconds"] for r in rows[steady])
    steps = rows[-1]["steps_used"] - rows[WARM_UP - 1]["steps_used"]
    print(f"task {values['task']}, popsize {values.get('popsize')}, "
          f"{args.generations - WARM_UP} timed generations (+{WARM_UP} warm-up); identical "
          f"fitness in both runs: {same}")
    print(f"one process, one core : {base:8.3f} s  ({steps / base:10.0f} env-steps/s)")
    served = "optimizer in-process " if args.in_process else \
        f"{args.evaluators} evaluator nodes     "
    print(f"{served}: {wall:8.3f} s  ({steps / wall:10.0f} "
          f"env-steps/s, {(args.generations - WARM_UP) / wall:.2f} generations/s)")
    print(f"speed-up              : {base / wall:8.2f}  (target >= 1.9 with 2 evaluators)")
    timed = args.generations - WARM_UP
    if args.in_process:  # the evaluation's own time, measured in the same process
        print(f"not in evaluation     : {100 * (1 - evals / wall):8.1f} %  "
              f"({1000 * (wall - evals) / timed:.2f} ms a generation; the one-core loop's "
              f"own {1000 * base_outside / timed:.2f} ms: planning, conclusion, statistics)")
        print(f"the node adds         : {1000 * (wall - evals - base_outside) / timed:8.2f} ms "
              f"a generation (publications, the bag, files; target <= 2 ms)")
    else:
        print(f"not in evaluation     : {100 * (1 - evals / (args.evaluators * wall)):8.1f} %"
              f"  (target <= 5 %)")
    # CPU from the stamp of the last warm-up generation on
    for role, trace in traces.items():
        cpu = trace.between(rows[WARM_UP - 1]["stamp"], rows[-1]["stamp"])
        print(f"{role + ' CPU':22s}: {1000 * cpu / timed:8.2f} ms a generation (steady "
              f"state; {trace.samples[-1][1]:.1f} s in all, start-up included)")
        if args.in_process:  # its threads too (the run directory's writes), not wall time
            beyond = cpu - evals - base_outside
            print(f"{'  not in evaluation':22s}: {1000 * beyond / timed:8.2f} ms a generation "
                  f"beyond the one-core loop's own (target <= 2 ms)")


if __name__ == "__main__":
    main()
