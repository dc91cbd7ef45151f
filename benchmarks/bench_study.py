"""A study's throughput where episodes are cheap: N double-pole runs through es-experiment
against the same runs one after another in one process on one core.

The paper's heaviest cells are its cheapest episodes (the long double pole: 1e10 steps a run,
50 runs per algorithm). A study runs several runs on one pool of evaluators; this measures
what that costs against the middleware-free loop (``es_optimizer.run.local``, the code the
nodes run, pinned to one core), side by side in one invocation:

- (a) every run of the study in this process, one after another, on one core;
- (b) the same study through ``es-experiment --parallel P --evaluators E`` (real optimizer,
  evaluator and recorder processes, real DDS on localhost, real bags), while a sampler reads
  the CPU time of its optimizer and recorder processes from /proc;
- (c) the same study through ``es-experiment --parallel P --in-process`` (no evaluator pool:
  each run's optimizer evaluates its own candidates, a run per core, with its recorder);
- (d) the machine's own ceiling: (a)'s loop in P processes at once, each pinned to a core
  and taking every P-th run, no ROS at all (on a VM whose vCPUs share physical cores, or
  under a neighbour's load, two cores give less than twice one).

It prints each one's env-steps/s and its ratio to (a) (issue target: ≥ 1.6 on two cores), the
optimizer's and the recorder's CPU per generation, and whether every run gave the same
fitness in all (it must). No assertion on time: the machine is shared and noisy.

    .venv/bin/python benchmarks/bench_study.py [--runs 4] [--steps 20000000] [--parallel 2]
        [--evaluators 2] [--algorithm openai_es] [--modes pool,in-process,ceiling]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from proc_cpu import read_stat  # noqa: E402

from es_optimizer.bag.reader import read_run  # noqa: E402
from es_optimizer.evolve_cli import read_params  # noqa: E402
from es_optimizer.run.config import PARAMETERS, resolve  # noqa: E402
from es_optimizer.run.local import evolve_locally  # noqa: E402
from es_optimizer.study.spec import run_id  # noqa: E402
from es_tasks import task_for  # noqa: E402

PARAMS = REPO / "params/double_pole.yaml"
PROBLEM = "double_pole"
#: What the per-process CPU sampler looks for in a process's command line.
ROLES = {"optimizer": "es_optimizer.optimizer_node", "recorder": "es_optimizer.recorder_node",
         "run host": "es_optimizer.run_host"}
#: Seconds between the sampler's scans of /proc (each scan costs CPU the study lacks).
SAMPLE_S = 0.5


def run_overrides(steps: int) -> dict:
    """Every run's overrides: a reduced budget and no final test (neither side pays one)."""
    return {"total_steps": steps, "final_test_episodes": 0}


def in_process(algorithm: str, seeds: list[int], steps: int,
               core: int | None = None) -> tuple[float, int, dict]:
    """CPU seconds, env-steps and per-run fitness rows of the runs done here on one core
    (``core``; None: the lowest this process may use)."""
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores) if core is None else core})
    try:
        total_s, total_steps, fitness = 0.0, 0, {}
        for seed in seeds:
            values = {spec.name: spec.default for spec in PARAMETERS}
            values.update(read_params(PARAMS))
            values.update(run_overrides(steps), algorithm=algorithm, seed=seed)
            task = task_for(values["task"], yaml.safe_load(values["task_options"]) or {})
            t0 = time.process_time()
            run = evolve_locally(resolve(values, task), task)
            total_s += time.process_time() - t0
            total_steps += run[-1].row.steps_used
            fitness[run_id(PROBLEM, algorithm, "base", seed)] = [
                (float(g.fitness.max()), float(g.fitness.mean()), g.row.steps_used)
                for g in run]
        return total_s, total_steps, fitness
    finally:
        os.sched_setaffinity(0, cores)


def _ceiling_worker(args: tuple[str, list[int], int, int]) -> tuple[int, dict]:
    _, _, fitness = in_process(*args)
    return sum(rows[-1][2] for rows in fitness.values()), fitness


def ceiling(algorithm: str, seeds: list[int], steps: int,
            parallel: int) -> tuple[float, int, dict]:
    """Wall seconds, env-steps and fitness rows of (a)'s loop in ``parallel`` processes at
    once, one per core, each taking every ``parallel``-th run."""
    cores = sorted(os.sched_getaffinity(0))
    shares = [(algorithm, seeds[i::parallel], steps, cores[i % len(cores)])
              for i in range(parallel) if seeds[i::parallel]]
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(len(shares)) as pool:
        parts = pool.map(_ceiling_worker, shares)
    wall = time.perf_counter() - t0
    fitness = {name: [row[:2] for row in rows]
               for _, part in parts for name, rows in part.items()}
    return wall, sum(steps for steps, _ in parts), fitness


class CpuSampler(threading.Thread):
    """The largest CPU time seen per process of each role (optimizer, recorder) in the
    session ``session`` (the study's: other studies on the machine do not count)."""

    def __init__(self, session: int) -> None:
        super().__init__(daemon=True)
        self.session = session
        self.seen: dict[tuple[str, int], float] = {}
        self.stop = threading.Event()
        self.own_cpu = 0.0  # what the scans cost (the study's processes lacked it)

    def run(self) -> None:
        while not self.stop.wait(SAMPLE_S):
            for entry in Path("/proc").iterdir():
                if entry.name.isdigit():
                    self._sample(entry)
            self.own_cpu = time.thread_time()

    def _sample(self, entry: Path) -> None:
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            return
        role = next((r for r, module in ROLES.items() if module in command), None)
        stat = None if role is None else read_stat(entry.name)
        if stat is None or stat[0] != self.session:  # another study's process
            return
        cpu = stat[1]
        key = (role, int(entry.name))
        self.seen[key] = max(self.seen.get(key, 0.0), cpu)

    def total(self, role: str) -> float:
        return sum(cpu for (r, _), cpu in self.seen.items() if r == role)


def study(algorithm: str, seeds: list[int], steps: int, parallel: int,
          pool: list[str]) -> tuple[float, int, int, dict, CpuSampler]:
    """Wall seconds, env-steps, generations and fitness rows of the same runs as a study
    (``pool``: es-experiment's evaluator arguments)."""
    root = Path(tempfile.mkdtemp(prefix="bench_study_"))
    spec = {"name": "bench", "problems": {PROBLEM: {"params": str(PARAMS),
                                                    "overrides": run_overrides(steps)}},
            "algorithms": [algorithm], "seeds": len(seeds)}
    (root / "bench.yaml").write_text(yaml.safe_dump(spec))
    t0 = time.perf_counter()
    experiment = subprocess.Popen(
        [str(REPO / ".venv/bin/es-experiment"), str(root / "bench.yaml"), "--studies-dir",
         str(root), "--parallel", str(parallel), *pool], cwd=REPO,
        stdout=subprocess.DEVNULL, start_new_session=True)
    sampler = CpuSampler(experiment.pid)
    sampler.start()
    if experiment.wait() != 0:
        raise SystemExit(f"bench_study: es-experiment failed ({experiment.returncode}); "
                         f"see {root}/bench/logs")
    wall = time.perf_counter() - t0
    sampler.stop.set()
    sampler.join()
    total_steps, generations, fitness = 0, 0, {}
    for seed in seeds:
        name = run_id(PROBLEM, algorithm, "base", seed)
        rows = read_run(root / "bench/runs" / name / "bag", arrays=False).rows
        total_steps += rows[-1].steps_used
        generations += len(rows)
        fitness[name] = [(r.fitness_best, r.fitness_mean) for r in rows]
    return wall, total_steps, generations, fitness, sampler


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--steps", type=int, default=20_000_000)
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("--evaluators", type=int, default=2)
    parser.add_argument("--algorithm", default="openai_es")
    parser.add_argument("--modes", default="pool,in-process,ceiling",
                        help="what to time against one core, comma-separated: pool "
                        "(--evaluators E), in-process (--in-process), ceiling (no ROS)")
    args = parser.parse_args()
    pools = {"pool": ["--evaluators", str(args.evaluators)], "in-process": ["--in-process"]}
    modes = args.modes.split(",")
    unknown = [m for m in modes if m not in (*pools, "ceiling")]
    if unknown:
        parser.error(f"--modes {args.modes!r}: unknown {unknown}; expected pool, in-process, "
                     f"ceiling")
    seeds = list(range(1, args.runs + 1))
    base_s, base_steps, base_fitness = in_process(args.algorithm, seeds, args.steps)
    base_fitness = {name: [row[:2] for row in rows] for name, rows in base_fitness.items()}
    base_rate = base_steps / base_s
    print(f"{args.runs} double-pole runs ({args.algorithm}, paper protocol, {args.steps:.0e} "
          f"steps each, no final test)")
    print(f"one process, one core : {base_s:8.1f} CPU s  ({base_rate:10.0f} env-steps/s)")
    for mode in modes:
        if mode == "ceiling":
            wall, steps, fitness = ceiling(args.algorithm, seeds, args.steps, args.parallel)
            print(f"the same loop, {args.parallel} processes at once (no ROS): {wall:8.1f} s "
                  f"wall ({steps / wall:10.0f} env-steps/s); ratio "
                  f"{steps / wall / base_rate:5.2f}: the machine's ceiling; fitness identical: "
                  f"{fitness == base_fitness}")
            continue
        wall, steps, generations, fitness, cpu = study(args.algorithm, seeds, args.steps,
                                                       args.parallel, pools[mode])
        rate = steps / wall
        print(f"es-experiment --parallel {args.parallel} {' '.join(pools[mode])}: "
              f"{wall:8.1f} s wall ({rate:10.0f} env-steps/s); ratio {rate / base_rate:5.2f} "
              f"(target >= 1.6 on 2 cores); fitness identical to one process: "
              f"{fitness == base_fitness}")
        for role in ROLES:
            if cpu.total(role) > 0:
                print(f"    {role} CPU per generation: "
                      f"{1000 * cpu.total(role) / generations:6.2f} ms ({cpu.total(role):.1f} "
                      f"s over {generations} generations, start-up included)")
        print(f"    (this benchmark's CPU sampler: {cpu.own_cpu:.1f} s)")


if __name__ == "__main__":
    main()
