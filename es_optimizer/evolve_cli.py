"""``es-evolve params/X.yaml [--evaluators N | --in-process] [name:=value ...]``: one evolution
on this machine.

Starts the recorder, N evaluator processes of the task's simulator family (default: one per
core; none with ``--in-process``, where the optimizer evaluates every candidate itself) and
the optimizer, each a real ROS 2 node in its own process, on a DDS domain of their
own with discovery kept on localhost (``--network`` opts out, for evaluators on other
machines). Shows the optimizer's progress, stops every process at the end and leaves
``runs/<run_id>/`` with the bag, the checkpoint, the best policy and ``learning_curve.png``.
Ctrl-C stops everything and leaves a run that ``resume:=true run_id:=<id>`` continues.

es-evolve watches its children: SIGINT, SIGTERM and SIGHUP stop every child and print the
command that continues the run (exit 128 + the signal); a dead recorder, or the last local
evaluator dying, stops the run the same way (exit 4); an optimizer that ends abnormally ends
es-evolve with its code and the same hint; a refused configuration (exit 2) removes the run
directory that attempt created. :func:`supervise` says why each.
"""

from __future__ import annotations

import argparse
import functools
import os
import random
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import yaml

import es_tasks
from es_optimizer.ros import parent, shm
from es_optimizer.ros.foreign import use_own_ros
from es_optimizer.run.records import claim_run_id

STOP_GRACE_S = 15.0


def read_params(path: Path) -> dict:
    """The optimizer's parameters in a ROS 2 params file (its own block over ``/**``)."""
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise SystemExit(f"es-evolve: cannot read params file {path}: {exc}") from exc
    expected = "a mapping of node names to {ros__parameters: {name: value, ...}}"
    if not isinstance(data, dict):
        raise SystemExit(f"es-evolve: params file {path} must be {expected}; its top level is "
                         f"{type(data).__name__} {_short(data)}")
    merged: dict = {}
    for block in ("/**", "/**/optimizer", "optimizer", "/optimizer"):
        node = data.get(block) or {}
        values = (node.get("ros__parameters") or {}) if isinstance(node, dict) else node
        if not isinstance(values, dict):
            raise SystemExit(f"es-evolve: params file {path}: block {block!r} must be "
                             f"{{ros__parameters: {{name: value, ...}}}}, got {_short(node)}")
        merged.update(values)
    return merged


def _short(value: object, limit: int = 60) -> str:
    """``value`` as a one-line repr of at most ``limit`` characters, for error messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``name:=value`` pairs (the ROS 2 command-line syntax)."""
    out = {}
    for item in items:
        if ":=" not in item:
            raise SystemExit(f"es-evolve: override {item!r} must look like name:=value")
        name, value = item.split(":=", 1)
        out[name] = value
    return out


def parameter_override(name: str, value: object) -> list[str]:
    """``-p name:=value`` for rcl, which reads the value as YAML: a value that is itself YAML
    text for a string parameter (``task_options:='{reward: rl}'``) is quoted, so that rcl
    passes the text through instead of failing on a mapping."""
    if isinstance(value, str) and not value.lstrip().startswith(("{", "[")):
        text = value
    else:
        text = yaml.safe_dump(value, default_flow_style=True, width=2**16).strip()
        text = text.removesuffix("...").strip()
    return ["-p", f"{name}:={text}"]


def run_environment(network: bool) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if not network:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if "ROS_DOMAIN_ID" not in env:
        # A domain of its own: two runs on one machine must not share /es/request_work.
        env["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 200))
    env["PYTHONUNBUFFERED"] = "1"
    env[parent.VARIABLE] = str(os.getpid())  # its nodes stop when this process is gone
    return env


def clean_shared_memory(program: str) -> None:
    """Remove the Fast DDS shared-memory files no live process uses (es_optimizer.ros.shm)
    before any node starts, so that one a killed run left half-made cannot stall this one, and
    say how many went."""
    cleaning = shm.clean()
    if cleaning.removed_groups:
        print(f"{program}: {cleaning.summary()}", flush=True)


def node_command(module: str, ros_args: list[str]) -> list[str]:
    return [sys.executable, "-m", module, "--ros-args", *ros_args]


def _die_with_parent(parent: int | None = None) -> None:
    """In the child: receive SIGINT when the parent dies, even by SIGKILL (Linux), so that a
    killed es-evolve or es-experiment leaves no nodes behind (they checkpoint and stop).

    A parent that died between the fork and the ``prctl`` sends no signal: its child would
    run on, orphaned (seen under load: a study killed 0.5 s after it started a run's recorder
    and optimizer left both running). So the child checks that ``parent`` (its parent's pid,
    passed in before the fork) is still its parent, and ends before it starts otherwise."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGINT)  # PR_SET_PDEATHSIG
    except OSError:
        pass
    if parent is not None and os.getppid() != parent:
        os._exit(1)


def die_with_this_process() -> Callable[[], None]:
    """The ``preexec_fn`` of every child this process starts: :func:`_die_with_parent`, told
    this process's pid before the fork."""
    return functools.partial(_die_with_parent, os.getpid())


def start_logged(command: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    """Start ``command`` with its output appended to ``log`` (the child keeps the file)."""
    with open(log, "a") as out:
        return subprocess.Popen(command, env=env, stdout=out, stderr=subprocess.STDOUT,
                                preexec_fn=die_with_this_process())


def stop(processes: list[subprocess.Popen]) -> None:
    """SIGINT every process still running, then kill whatever ignores it."""
    for proc in processes:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_GRACE_S
    for proc in processes:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


#: The optimizer's exit code for a refused configuration (ConfigError, ParameterError).
EXIT_REFUSED = 2
#: es-evolve's exit code when a child it needs (the recorder, every evaluator) died mid-run.
EXIT_CHILD_DIED = 4
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
POLL_S = 0.2


class Stopped(Exception):  # noqa: N818 - a stop request, not an error
    """es-evolve received a stop signal: stop every child and print the resume hint."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _on_stop_signal(signum: int, _frame: object) -> None:
    """The first stop signal interrupts es-evolve; later ones are ignored, so that a second
    Ctrl-C or a SIGTERM while the children checkpoint cannot cut the stopping short."""
    for other in STOP_SIGNALS:
        signal.signal(other, signal.SIG_IGN)
    raise Stopped(signum)


def catch_stop_signals() -> None:
    """SIGINT, SIGTERM and SIGHUP all stop the run the same way: the default actions of
    SIGTERM and SIGHUP would end es-evolve at once and leave its children running (they only
    follow a *dead* parent, by PR_SET_PDEATHSIG), and a terminal's hang-up is a stop too."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_stop_signal)


def resume_hint(params: Path, overrides: list[str], run_id: str,
                in_process: bool = False) -> str:
    """The command that continues this run: the same params file, overrides (a resumed run
    refuses changed settings) and ``--in-process``, with run_id and resume:=true."""
    kept = [item for item in overrides if item.split(":=", 1)[0] not in ("run_id", "resume")]
    return shlex.join(["es-evolve", str(params), *(["--in-process"] if in_process else []),
                       *kept, f"run_id:={run_id}", "resume:=true"])


def describe_exit(code: int) -> str:
    """``exit code 3`` or ``killed by SIGKILL`` (Popen's negative return codes)."""
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def supervise(optimizer: subprocess.Popen, recorder: subprocess.Popen | None,
              evaluators: list[subprocess.Popen], logs: Path, hint: str, *,
              remote_evaluators: bool, family: str) -> int:
    """Wait for the optimizer while watching the other children; es-evolve's exit code.

    - The optimizer's own end decides: 0 is a finished run; 2 a refused configuration (the
      optimizer said why); anything else stopped the run, which continues from its last
      checkpoint with ``hint``.
    - A dead recorder stops the run (exit 4 and the hint) rather than being restarted: the
      generations published while no recorder listened would be missing from the bag, a
      truncated learning curve nobody notices; stopped now, the run's checkpoint is
      intact and the resumed run records into the same bag.
    - A dead evaluator is reported with its log; the run goes on with the others (its
      leases are re-issued). When the last local one dies and no remote evaluators may
      serve (no ``--network``), the run is stopped with exit 4 and the hint.
    """
    dead: set[int] = set()
    while True:
        rc = optimizer.poll()
        if rc is not None:
            return _optimizer_ended(rc, recorder, logs, hint,
                                    resumable=(logs.parent / "checkpoint.pkl").exists())
        if recorder is not None and recorder.poll() is not None:
            print(f"es-evolve: the recorder died ({describe_exit(recorder.returncode)}; see "
                  f"{logs / 'recorder.log'}); stopping the run so that its bag has no hole. "
                  f"Continue with: {hint}", flush=True)
            return EXIT_CHILD_DIED
        for i, proc in enumerate(evaluators):
            if i in dead or proc.poll() is None:
                continue
            dead.add(i)
            alive = len(evaluators) - len(dead)
            print(f"es-evolve: evaluator {i} died ({describe_exit(proc.returncode)}; see "
                  f"{logs / f'evaluator_{i}.log'}); its leases go to the {alive} other "
                  f"evaluator(s); another one joins with: python -m "
                  f"es_evaluators.{family}_evaluator (same ROS_DOMAIN_ID)", flush=True)
            if alive == 0 and not remote_evaluators:
                print(f"es-evolve: no evaluator is left; stopping the run. Continue with: "
                      f"{hint}", flush=True)
                return EXIT_CHILD_DIED
        time.sleep(POLL_S)


def _optimizer_ended(rc: int, recorder: subprocess.Popen | None, logs: Path, hint: str, *,
                     resumable: bool = True) -> int:
    """es-evolve's exit code and message for an optimizer that ended with ``rc``."""
    if rc == 0:
        if recorder is not None and recorder.poll() is not None:
            print(f"es-evolve: the run finished but the recorder had died "
                  f"({describe_exit(recorder.returncode)}; see {logs / 'recorder.log'}): "
                  f"the bag may end before the run did (es-inspect shows its last "
                  f"generation)", flush=True)
            return EXIT_CHILD_DIED
        return 0
    if rc == EXIT_REFUSED:
        return rc
    if resumable:
        then = f"the run continues from its last checkpoint with: {hint}"
    else:
        then = "no generation was checkpointed: once the cause is fixed, run the command again"
    print(f"es-evolve: the optimizer ended the run ({describe_exit(rc)}; its output is "
          f"above); {then}", flush=True)
    return rc if rc > 0 else 128 - rc


def learning_curve(run_dir: Path, started: int = 0) -> Path | None:
    """Draw runs/<id>/learning_curve.png from the bag, the run's record, and say if fewer
    than the ``started`` evaluators of this machine ever took part (:func:`unreached`)."""
    from es_optimizer.bag.curve import learning_curve_png
    from es_optimizer.bag.reader import read_run

    bag = run_dir / "bag"
    if not bag.exists():
        return None
    run = read_run(bag)
    warning = unreached(started, [row.evaluators_alive for row in run.rows])
    if warning:
        print(warning, flush=True)
    target = run_dir / "learning_curve.png"
    learning_curve_png(run, target)
    return target


def unreached(started: int, alive: list[int]) -> str:
    """The warning for a run whose optimizer heard from fewer evaluators than es-evolve
    started (``alive``: the evaluators alive at each generation's end), or ''. An evaluator
    DDS discovery never put in touch with the optimizer is silent: nothing else shows it."""
    most = max(alive, default=0)
    if most >= started:
        return ""
    from es_optimizer.ros.dds import LOCALHOST_PARTICIPANTS

    return (f"es-evolve: the optimizer heard from at most {most} of the {started} evaluators "
            f"started here: the others never reached it. Fast DDS on localhost finds "
            f"{LOCALHOST_PARTICIPANTS} participants (processes) on one machine, all domains "
            f"together (docs/scaling.md, 'Fast DDS on localhost'); start fewer, or run with "
            f"--network")


def resolve_evaluators(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Fill ``args.evaluators`` (None: not given) for es-evolve and es-experiment: none with
    ``--in-process``, which refuses an explicit count, else one per core."""
    if args.in_process and args.evaluators is not None:
        parser.error(f"--in-process starts no evaluators; --evaluators {args.evaluators} "
                     f"cannot go with it")
    if args.evaluators is None:
        args.evaluators = 0 if args.in_process else os.cpu_count() or 1


def make_parser() -> argparse.ArgumentParser:
    """es-evolve's command line (apart, so that a test can check a documented command's
    syntax without running it)."""
    parser = argparse.ArgumentParser(prog="es-evolve", description=__doc__.split("\n\n")[0])
    parser.add_argument("params", type=Path, help="ROS 2 params file, e.g. params/ant.yaml")
    parser.add_argument("overrides", nargs="*", help="name:=value parameter overrides")
    parser.add_argument("--evaluators", type=int, default=None,
                        help="evaluator processes to start (default: one per core)")
    parser.add_argument("--in-process", action="store_true",
                        help="start no evaluators: the optimizer evaluates every candidate in "
                        "its own process (evaluate_in_process:=true; cheap episodes)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                        help="rosbag2 storage of the recorder (default mcap)")
    parser.add_argument("--no-recorder", action="store_true", help="do not record a bag")
    parser.add_argument("--network", action="store_true",
                        help="let DDS discovery leave this machine (evaluators elsewhere)")
    parser.add_argument("--replay", type=float, metavar="SECONDS",
                        help="at the end of a finished run, write runs/<id>/replay.mp4 of "
                             "the best policy, at most SECONDS of simulated time (es-replay)")
    return parser


def replay_best(run_dir: Path, seconds: float) -> None:
    """es-replay of the finished run's best policy (its own process: a failure to render
    says why and leaves the finished run and es-evolve's exit code alone)."""
    command = [sys.executable, "-m", "es_optimizer.replay_cli", str(run_dir),
               "--seconds", repr(seconds)]
    try:
        rc = subprocess.run(command, preexec_fn=die_with_this_process()).returncode
    except Stopped:
        print("es-evolve: replay interrupted; the run itself is complete", flush=True)
        return
    if rc != 0:
        print(f"es-evolve: the replay failed ({describe_exit(rc)}); the run is complete; "
              f"retry with: es-replay {run_dir}", flush=True)


def main(argv: list[str] | None = None) -> int:
    use_own_ros("es-evolve")
    parser = make_parser()
    args = parser.parse_intermixed_args(argv)
    resolve_evaluators(parser, args)
    if args.evaluators < 0:
        parser.error(f"--evaluators must be >= 0, got {args.evaluators}")
    if not args.params.is_file():
        parser.error(f"params file {args.params} does not exist")
    if args.replay is not None and not 0 < args.replay < float("inf"):
        parser.error(f"--replay must be a number of seconds > 0, got {args.replay}")

    params = read_params(args.params)
    overrides = parse_overrides(args.overrides)
    if args.in_process:
        overrides["evaluate_in_process"] = "true"
    task = overrides.get("task", params.get("task", ""))
    try:
        family = es_tasks.family_of(str(task))
    except KeyError as exc:
        raise SystemExit(f"es-evolve: {exc.args[0]}") from exc
    runs_dir = Path(overrides.get("runs_dir", params.get("runs_dir", "runs")))
    run_id = overrides.get("run_id", params.get("run_id", ""))
    if run_id:  # a refused start removes only what this attempt made
        created = not (runs_dir / run_id).exists()
    else:
        run_id = claim_run_id(runs_dir, args.params.stem,
                              overrides.get("seed", params.get("seed", 1)))
        overrides["run_id"] = run_id
        created = True
    run_dir = runs_dir / run_id
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    hint = resume_hint(args.params, args.overrides, run_id, args.in_process)
    env = run_environment(args.network)
    clean_shared_memory("es-evolve")
    print(f"es-evolve: run {run_id} ({task}, family {family}) on ROS_DOMAIN_ID "
          f"{env['ROS_DOMAIN_ID']}{'' if args.network else ', localhost only'}; "
          f"{args.evaluators} evaluator(s); logs in {logs}", flush=True)

    helpers: list[subprocess.Popen] = []
    recorder: subprocess.Popen | None = None
    evaluators: list[subprocess.Popen] = []
    optimizer = None
    catch_stop_signals()
    try:
        if not args.no_recorder:
            recorder = start_logged(
                node_command("es_optimizer.recorder_node",
                             ["-p", f"runs_dir:={runs_dir}", "-p", f"storage:={args.storage}",
                              "-p", f"run_id:={run_id}"]),
                env, logs / "recorder.log")
            helpers.append(recorder)
        for i in range(args.evaluators):
            evaluators.append(start_logged(node_command(f"es_evaluators.{family}_evaluator", []),
                                           env, logs / f"evaluator_{i}.log"))
            helpers.append(evaluators[-1])
        ros_args = ["--params-file", str(args.params)]
        if not args.no_recorder:
            overrides.setdefault("wait_for_recorder", "true")
        for name, value in overrides.items():
            ros_args += parameter_override(name, value)
        optimizer = subprocess.Popen(node_command("es_optimizer.optimizer_node", ros_args),
                                     env=env, preexec_fn=die_with_this_process())
        rc = supervise(optimizer, recorder, evaluators, logs, hint,
                       remote_evaluators=args.network, family=family)
    except Stopped as stopped:
        name = signal.Signals(stopped.signum).name
        print(f"\nes-evolve: stopped by {name}; every process of the run is stopped; "
              f"continue with: {hint}", flush=True)
        rc = 128 + stopped.signum
    finally:
        stop(([optimizer] if optimizer is not None else []) + helpers[::-1])
    if rc == EXIT_REFUSED and created and not (run_dir / "checkpoint.pkl").exists():
        shutil.rmtree(run_dir, ignore_errors=True)  # logs and an empty bag of a refused start
        print(f"es-evolve: the optimizer refused to start (its message above); nothing was "
              f"run and {run_dir} was removed", flush=True)
    if rc == 0 and not args.no_recorder:
        png = learning_curve(run_dir, started=args.evaluators)
        if png is not None:
            print(f"es-evolve: learning curve {png}")
    if rc == 0 and args.replay is not None and (run_dir / "best_policy.yaml").is_file():
        replay_best(run_dir, args.replay)
    if rc == 0:
        print(f"es-evolve: done; run directory {run_dir} (inspect with: es-inspect {run_dir}/bag)")
    return rc


if __name__ == "__main__":
    sys.exit(main())
