"""``es-experiment study.yaml``: every run of a study through the ROS system, on one pool.

Expands the study (es_optimizer.study.spec) into runs, starts one pool of evaluator processes
per simulator family the runs need (``--evaluators`` each, default one per core) and keeps
``--parallel`` runs going at once, each an optimizer and a recorder process on the same DDS
domain: the evaluators serve whichever run has candidates waiting, and a run's results do not
depend on which others share the pool. The next run starts when one is about to end
(:data:`EARLY_START_S`), so that its start-up does not leave the pool idle. Everything lands
in ``studies/<name>/runs/<run_id>/``. With ``--in-process`` there is no pool: each run's
optimizer evaluates its own candidates (``evaluate_in_process``) and writes its own bag
(``record_in_process``), a run per core as the authors ran them, for tasks whose episodes are
cheaper than the messages that carry them (the long double pole); each core has a run host
(es_optimizer.run_host) that takes one run after another, keeping its imports and compiled
kernels. The results and the bags are the same.

Run again after an interruption (Ctrl-C, or SIGKILL of this process: its children follow it)
and it skips the finished runs and resumes the interrupted ones from their checkpoints — except
runs of an algorithm that cannot resume (PPO: its envs' mid-episode states are not
checkpointed), which start again from the beginning in a cleared run directory.
While it runs, ``studies/<name>/status.html`` shows each run's state, progress, best so far,
ETA and learning curve so far (es_optimizer.study.status), and reloads itself in a browser.
``--shard i/k`` runs every k-th run starting at the i-th, so k head machines split a study
without talking to each other; ``--scale`` multiplies every run's budget (reduced studies).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

import es_tasks
from es_optimizer.evolve_cli import (
    POLL_S,
    STOP_GRACE_S,
    clean_shared_memory,
    node_command,
    parameter_override,
    read_params,
    resolve_evaluators,
    run_environment,
    start_logged,
    stop,
)
from es_optimizer.ppo.options import ALGORITHM as PPO
from es_optimizer.ros.foreign import use_own_ros
from es_optimizer.study.run_hosts import HostPool, RunHost
from es_optimizer.study.spec import RunSpec, Study, StudyError, load_study, shard
from es_optimizer.study.status import RunInput, StatusPage

COMPLETE = "complete.yaml"
#: Algorithms whose runs do not resume from a checkpoint (the node refuses ``resume``).
NOT_RESUMABLE = frozenset({PPO})
PROGRESS_RE = re.compile(r"steps ([0-9.e+]+)/([0-9.e+]+)")
#: Default seconds between rewrites of the status page (also rewritten as runs start and end).
STATUS_INTERVAL_S = 10.0
#: A run expected to end within this many seconds (from its progress so far) no longer counts
#: against ``--parallel``: the next run starts beside it, so that the next run's start-up — its
#: processes, their discovery, its recorder's first acknowledgement: ~6 s here under load —
#: and the first one's end (its last acknowledgement, its processes stopping: ~3 s) overlap
#: instead of leaving the pool idle between them.
EARLY_START_S = 10.0


@dataclass
class Running:
    """A started run. A ``resumed`` one is paced from its first progress line of this sitting
    (``first_progress``: budget used, monotonic time), as it began with earlier sittings' work
    done; a new one from its start."""

    spec: RunSpec
    optimizer: subprocess.Popen
    recorder: subprocess.Popen | None  # None: the optimizer records its own run
    log: Path
    started: float
    resumed: bool = False
    log_start: int = 0  # the log's size before this sitting (earlier sittings append to it)
    first_progress: tuple[float, float] | None = None


@dataclass
class Ending:
    """A run whose optimizer exited (with ``rc``, at monotonic ``at``), its recorder closing
    the bag: the run is done, or failed, once the recorder has stopped."""

    run: Running
    rc: int
    at: float

    def recorder_stopped(self) -> bool:
        """Whether the recorder has exited (killed once it ignored SIGINT for the grace)."""
        recorder = self.run.recorder
        if recorder is None:
            return True
        if recorder.poll() is None and time.monotonic() - self.at > STOP_GRACE_S:
            recorder.kill()
            recorder.wait()
        return recorder.poll() is not None


def run_state(run_dir: Path) -> str:
    """done | partial (a checkpoint to resume) | new."""
    if (run_dir / COMPLETE).is_file():
        return "done"
    return "partial" if (run_dir / "checkpoint.pkl").is_file() else "new"


def family_of_params(path: Path) -> str:
    return es_tasks.family_of(str(read_params(path)["task"]))


def resumable(spec: RunSpec) -> bool:
    return spec.overrides.get("algorithm", spec.algorithm) not in NOT_RESUMABLE


def start_run(spec: RunSpec, runs_dir: Path, env: dict[str, str],
              host: RunHost | None = None) -> Running:
    """Start ``spec``'s recorder and optimizer processes, or (``--in-process``) its optimizer
    alone on a free run ``host``, evaluating its own candidates and writing its own bag: a new
    run, or the interrupted one resumed from its checkpoint, or — for an algorithm that cannot
    resume — the interrupted one started again from nothing (its partial directory would hold
    a second run's bag)."""
    run_dir = runs_dir / spec.run_id
    resume = run_state(run_dir) == "partial"
    if resume and not resumable(spec):
        print(f"es-experiment: run {spec.run_id} ({spec.algorithm}) cannot resume; starting "
              f"it again", flush=True)
        shutil.rmtree(run_dir)
        resume = False
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    recorder = None if host is not None else start_logged(node_command(
        "es_optimizer.recorder_node", ["-p", f"runs_dir:={runs_dir}", "-p",
                                       f"run_id:={spec.run_id}"]), env, logs / "recorder.log")
    ros_args = ["--params-file", str(spec.params_file)]
    values = {**spec.overrides, "run_id": spec.run_id, "runs_dir": str(runs_dir),
              "wait_for_recorder": True, "resume": resume, "log_interval_s": 5.0}
    if host is not None:
        values.update(evaluate_in_process=True, record_in_process=True, wait_for_recorder=False)
    for name, value in values.items():
        ros_args += parameter_override(name, value)
    log = logs / "optimizer.log"
    log_start = log.stat().st_size if log.is_file() else 0
    optimizer = (host.submit(ros_args, log) if host is not None else
                 start_logged(node_command("es_optimizer.optimizer_node", ros_args), env, log))
    return Running(spec, optimizer, recorder, log, time.monotonic(), resume,
                   log_start)


def progress_of(log: Path, start: int = 0) -> tuple[float, float]:
    """(budget used, budget) from the last progress line of an optimizer log, after its first
    ``start`` bytes."""
    try:
        with open(log, "rb") as handle:
            handle.seek(max(start, os.path.getsize(log) - 4096))
            tail = handle.read().decode(errors="replace")
    except OSError:
        return 0.0, 0.0
    found = PROGRESS_RE.findall(tail)
    return (float(found[-1][0]), float(found[-1][1])) if found else (0.0, 0.0)


def ending_soon(run: Running, now: float) -> bool:
    """Whether ``run`` is expected to end within :data:`EARLY_START_S` at the pace its
    progress lines show this sitting."""
    used, budget = progress_of(run.log, run.log_start)
    if used <= 0 or budget <= 0:
        return False  # no progress line yet
    if used >= budget:
        return True
    if run.first_progress is None:
        run.first_progress = (used, now) if run.resumed else (0.0, run.started)
    used0, since = run.first_progress
    if used <= used0:
        return False  # no pace yet
    return (now - since) * (budget - used) / (used - used0) < EARLY_START_S


def start_pools(families: set[str], count: int, env: dict[str, str],
                logs: Path) -> list[subprocess.Popen]:
    logs.mkdir(parents=True, exist_ok=True)
    return [start_logged(node_command(f"es_evaluators.{family}_evaluator", []), env,
                         logs / f"{family}_evaluator_{i}.log")
            for family in sorted(families) for i in range(count)]


def execute(study: Study, runs: list[RunSpec], study_dir: Path, parallel: int,
            evaluators: int, network: bool, log_interval_s: float = 10.0,
            status_interval_s: float = STATUS_INTERVAL_S, in_process: bool = False) -> int:
    """Run ``runs`` (``evaluators`` per family in one pool, or none: ``in_process``), at most
    ``parallel`` at once; the exit code: 0 when every run finished, 1 when one failed, 130 on
    Ctrl-C."""
    runs_dir = study_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo = [r for r in runs if run_state(runs_dir / r.run_id) != "done"]
    print(f"es-experiment: study {study.name}: {len(runs)} runs in this shard, "
          f"{len(runs) - len(todo)} already done, {len(todo)} to run "
          f"({sum(run_state(runs_dir / r.run_id) == 'partial' and resumable(r) for r in todo)}"
          f" to resume); "
          f"{parallel} at once", flush=True)
    if not todo:
        return 0
    env = run_environment(network)
    clean_shared_memory("es-experiment")
    families = {family_of_params(r.params_file) for r in todo}
    pool = [] if in_process else start_pools(families, evaluators, env, study_dir / "logs")
    hosts = HostPool(parallel, env, study_dir / "logs") if in_process else None
    served = (f"each run evaluates in its own optimizer (--in-process), on {parallel} run "
              f"host(s)" if in_process else
              f"{evaluators} evaluator(s) per family {sorted(families)}")
    print(f"es-experiment: {served} on ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}; logs in "
          f"{study_dir / 'logs'}", flush=True)
    pending, running, failed, done = list(todo), [], [], len(runs) - len(todo)
    ending: list[Ending] = []  # optimizer exited, recorder finishing its bag
    t0, last = time.monotonic(), -1e9
    status = LiveStatus(StatusPage(study_dir, study.name), runs_dir, runs)
    print(f"es-experiment: live status in {status.page.path}", flush=True)
    try:
        while pending or running or ending:
            changed = False
            for run in list(running):
                rc = run.optimizer.poll()
                if rc is None:
                    continue
                running.remove(run)
                changed = True
                if run.recorder is not None and run.recorder.poll() is None:
                    run.recorder.send_signal(signal.SIGINT)  # it closes the bag; reaped below
                ending.append(Ending(run, rc, time.monotonic()))
            for end in [e for e in ending if e.recorder_stopped()]:
                ending.remove(end)
                if end.rc == 0:
                    done += 1
                    (runs_dir / end.run.spec.run_id / COMPLETE).write_text(yaml.safe_dump(
                        {"run_id": end.run.spec.run_id,
                         "wall_s": round(end.at - end.run.started, 1)}))
                else:
                    failed.append(end.run.spec.run_id)
                    print(f"es-experiment: run {end.run.spec.run_id} failed (exit {end.rc}); "
                          f"see {end.run.log}", flush=True)
            now = time.monotonic()
            if hosts is not None:  # a run per free host, which has started already
                while pending and (host := hosts.free_host()) is not None:
                    running.append(start_run(pending.pop(0), runs_dir, env, host))
                    changed = True
            else:
                while pending and sum(not ending_soon(r, now) for r in running) < parallel:
                    running.append(start_run(pending.pop(0), runs_dir, env))
                    changed = True
            if now - last >= log_interval_s:
                last = now
                print(status_line(runs_dir, runs, running, done, failed, now - t0), flush=True)
            if changed or now - status.written >= status_interval_s:
                status.write(running, failed,
                             status_line(runs_dir, runs, running, done, failed, now - t0))
            time.sleep(POLL_S)
    except KeyboardInterrupt:
        print("\nes-experiment: interrupted; run the same command again to resume",
              flush=True)
        if hosts is not None:
            stop(hosts.processes())  # a host's run in progress checkpoints, then it ends
        else:
            stop([r.optimizer for r in running] + [r.recorder for r in running]
                 + [e.run.recorder for e in ending] + pool)
        status.write(running, failed, "interrupted; run the same command again to resume",
                     final=True)
        return 130
    stop(pool)
    if hosts is not None:
        hosts.close(STOP_GRACE_S)
    line = status_line(runs_dir, runs, [], done, failed, time.monotonic() - t0)
    status.write([], failed, line, final=True)
    print(line, flush=True)
    print(f"es-experiment: report with: es-report {study_dir}", flush=True)
    return 1 if failed else 0


class LiveStatus:
    """The study's status page as this loop sees the runs; a page that cannot be written is
    reported, and the study goes on."""

    def __init__(self, page: StatusPage, runs_dir: Path, runs: list[RunSpec]) -> None:
        self.page, self.runs_dir, self.runs = page, runs_dir, runs
        self.written = -1e9  # monotonic time of the last write
        self._reported: set[str] = set()

    def inputs(self, running: list[Running], failed: list[str],
               final: bool = False) -> list[RunInput]:
        """Every run's state (a running run is ``interrupted`` on a final page) and the
        running runs' progress."""
        live = {r.spec.run_id: r for r in running}
        out = []
        for spec in self.runs:
            run = live.get(spec.run_id)
            if run is not None:
                used, budget = progress_of(run.log)
                out.append(RunInput(spec.run_id, "interrupted" if final else "running", used,
                                    budget, run.started))
            elif spec.run_id in failed:
                out.append(RunInput(spec.run_id, "failed"))
            else:
                state = run_state(self.runs_dir / spec.run_id)
                out.append(RunInput(spec.run_id, "done" if state == "done" else "new"))
        return out

    def write(self, running: list[Running], failed: list[str], headline: str,
              final: bool = False) -> None:
        self.written = time.monotonic()
        try:
            self.page.write(self.inputs(running, failed, final), headline, final)
        except Exception as exc:  # the study matters more than its page
            message = f"{type(exc).__name__}: {exc}"
            if message not in self._reported:
                self._reported.add(message)
                print(f"es-experiment: status page {self.page.path} not written: {message}",
                      flush=True)


def status_line(runs_dir: Path, runs: list[RunSpec], running: list[Running], done: int,
                failed: list[str], elapsed: float) -> str:
    """runs done / total, the running runs' progress, and an ETA from the budget done so far."""
    parts = []
    used_total = budget_total = 0.0
    for run in running:
        used, budget = progress_of(run.log)
        used_total, budget_total = used_total + used, budget_total + budget
        parts.append(f"{run.spec.run_id} {100 * used / budget:.0f}%" if budget else
                     f"{run.spec.run_id} starting")
    share = (done + (used_total / budget_total if budget_total else 0.0) * len(running)) / \
        max(1, len(runs))
    eta = f", ETA {elapsed * (1 - share) / share / 60:.1f} min" if share > 0.01 else ""
    return (f"[study] {done}/{len(runs)} runs done{f', {len(failed)} failed' if failed else ''}"
            f"; {elapsed / 60:.1f} min{eta}" + (f" | {', '.join(parts)}" if parts else ""))


def parse_shard(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)/(\d+)", text)
    if not m or not 1 <= int(m[1]) <= int(m[2]):
        raise argparse.ArgumentTypeError(f"--shard must look like i/k with 1 <= i <= k, "
                                         f"got {text!r}")
    return int(m[1]), int(m[2])


def main(argv: list[str] | None = None) -> int:
    use_own_ros("es-experiment")
    parser = argparse.ArgumentParser(prog="es-experiment", description=__doc__.split("\n\n")[0])
    parser.add_argument("study", type=Path, help="study file, e.g. studies/table1.yaml")
    parser.add_argument("--scale", type=float, default=None,
                        help="multiply every run's budget (default: the study's budget_scale)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="at most this many replications per problem (reduced studies)")
    parser.add_argument("--parallel", type=int, default=os.cpu_count() or 1,
                        help="runs at once (default: one per core); the next run starts "
                        f"when one is expected to end within {EARLY_START_S:g} s, so that its "
                        "start-up overlaps that end (with --in-process: as soon as a run "
                        "host, one per run at once, is free)")
    parser.add_argument("--evaluators", type=int, default=None,
                        help="evaluator processes per simulator family (default: one per core)")
    parser.add_argument("--in-process", action="store_true",
                        help="no evaluator processes: each run's optimizer evaluates its own "
                        "candidates, one run per core (cheap episodes: the double pole)")
    parser.add_argument("--shard", type=parse_shard, default=(1, 1), help="i/k: this machine "
                        "runs every k-th run starting at the i-th")
    parser.add_argument("--studies-dir", type=Path, default=Path("studies"),
                        help="where studies/<name>/ goes (default: studies)")
    parser.add_argument("--network", action="store_true",
                        help="let DDS discovery leave this machine (evaluators elsewhere)")
    parser.add_argument("--status-interval", type=float, default=STATUS_INTERVAL_S,
                        metavar="S", help="seconds between rewrites of studies/<name>/status.html"
                        f" (default {STATUS_INTERVAL_S:g}; also rewritten as runs start and end)")
    parser.add_argument("--dry-run", action="store_true", help="list the runs and their state")
    args = parser.parse_args(argv)
    resolve_evaluators(parser, args)
    if args.parallel < 1:
        parser.error(f"--parallel must be >= 1, got {args.parallel}")
    if args.evaluators < 1 and not args.in_process:
        parser.error(f"--evaluators must be >= 1, got {args.evaluators} (--in-process: "
                     f"none, each run evaluates its own candidates)")
    if not args.status_interval > 0:
        parser.error(f"--status-interval must be > 0 seconds, got {args.status_interval}")
    if args.seeds is not None and args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    try:
        study = load_study(args.study, args.scale)
        runs = study.runs(read_params)
        if args.seeds is not None:
            runs = [r for r in runs if r.seed <= args.seeds]
        index, count = args.shard
        runs = shard(runs, index - 1, count)
    except (StudyError, KeyError) as exc:
        raise SystemExit(f"es-experiment: {exc.args[0] if exc.args else exc}") from exc
    study_dir = args.studies_dir / study.name
    if args.dry_run:
        for run in runs:
            print(f"{run_state(study_dir / 'runs' / run.run_id):8} {run.run_id}  {run.overrides}")
        return 0
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # stop the children as on Ctrl-C
    return execute(study, runs, study_dir, args.parallel, args.evaluators, args.network,
                   status_interval_s=args.status_interval, in_process=args.in_process)


if __name__ == "__main__":
    sys.exit(main())
