"""``es-evolve``: the main job, as a user runs it (real processes, real DDS, real bag)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO, isolated_ros_env
from es_optimizer.storage import checkpoint

ES_EVOLVE = str(Path(sys.prefix) / "bin/es-evolve")
SMALL = ["popsize:=10", "episodes:=5", "post_eval_episodes:=5", "log_interval_s:=0.0"]


def test_short_run_leaves_a_complete_run_directory(tmp_path):
    runs = tmp_path / "runs"
    result = subprocess.run(
        [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "2", *SMALL,
         "max_generations:=3", f"runs_dir:={runs}", "run_id:=demo"],
        cwd=REPO, env=isolated_ros_env(), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    run = runs / "demo"
    for name in ("checkpoint.pkl", "best_policy.yaml", "best_policy.npz", "learning_curve.png",
                 "config.yaml",
                 "bag/metadata.yaml", "logs/evaluator_1.log"):
        assert (run / name).exists(), name
    assert "finished demo: 3 generations" in result.stdout + result.stderr
    assert (run / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_in_process_runs_without_evaluators_and_says_so(tmp_path):
    runs = tmp_path / "runs"
    result = subprocess.run(
        [ES_EVOLVE, "params/double_pole.yaml", "--in-process", *SMALL, "max_generations:=3",
         f"runs_dir:={runs}", "run_id:=here"],
        cwd=REPO, env=isolated_ros_env(), capture_output=True, text=True, timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "0 evaluator(s)" in output and "evaluating in this process" in output
    assert "finished here: 3 generations" in output and "heard from at most" not in output
    assert (runs / "here/learning_curve.png").is_file()
    assert not list((runs / "here/logs").glob("evaluator_*"))
    both = subprocess.run([ES_EVOLVE, "params/double_pole.yaml", "--in-process",
                           "--evaluators", "2"], cwd=REPO, env=isolated_ros_env(),
                          capture_output=True, text=True, timeout=60)
    assert both.returncode == 2
    assert "--in-process starts no evaluators; --evaluators 2 cannot go with it" in both.stderr


def test_ctrl_c_leaves_a_resumable_run(tmp_path):
    runs = tmp_path / "runs"
    env = isolated_ros_env()
    log = tmp_path / "first.log"
    with open(log, "w") as out:
        first = subprocess.Popen(
            [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "1", *SMALL,
             f"runs_dir:={runs}", "run_id:=cc"],
            cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + 120
    while "gen     2" not in log.read_text():
        assert time.monotonic() < deadline and first.poll() is None, log.read_text()
        time.sleep(0.1)
    os.killpg(first.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    assert first.wait(timeout=60) == 130, log.read_text()
    assert "resume:=true" in log.read_text()
    for proc_line in subprocess.run(["pgrep", "-f", f"runs_dir:={runs}"], capture_output=True,
                                    text=True).stdout.split():
        raise AssertionError(f"process {proc_line} survived Ctrl-C")
    done = checkpoint.load(runs / "cc/checkpoint.pkl")["generation"]  # completed generations
    second = subprocess.run(
        [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "1", *SMALL,
         f"runs_dir:={runs}", "run_id:=cc", "resume:=true", f"max_generations:={done + 2}"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    out = second.stdout + second.stderr
    assert second.returncode == 0, out
    assert f"resumed cc after generation {done - 1}" in out
    assert f"finished cc: {done + 2} generations" in out


# --- es-evolve watches its children ---------------------------------------------------------


def _children(pid: int) -> dict[int, str]:
    """The processes ``pid`` started, by pid, with their command lines."""
    out = subprocess.run(["pgrep", "-a", "-P", str(pid)], capture_output=True, text=True).stdout
    return {int(line.split(" ", 1)[0]): line.split(" ", 1)[1] for line in out.splitlines()}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _start_run(tmp_path: Path, *extra: str, evaluators: int = 1, name: str = "watched"):
    """es-evolve in a session of its own (a signal reaches it alone, not its children),
    logging to a file, waiting until generation 1 has been reported; returns (proc, log,
    children by pid)."""
    runs = tmp_path / "runs"
    log = tmp_path / f"{name}.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", str(evaluators), *SMALL,
             f"runs_dir:={runs}", f"run_id:={name}", *extra],
            cwd=REPO, env=isolated_ros_env(), stdout=out, stderr=subprocess.STDOUT,
            start_new_session=True)
    deadline = time.monotonic() + 120
    while "gen     1" not in log.read_text():
        assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
        time.sleep(0.1)
    children = _children(proc.pid)
    assert len(children) == evaluators + 2, children  # recorder, evaluators, optimizer
    return proc, log, children


def _pid_of(children: dict[int, str], module: str) -> int:
    return next(pid for pid, command in children.items() if module in command)


def _kill_child(proc, log: Path, children: dict[int, str], module: str, code: int) -> str:
    """SIGKILL es-evolve's child running ``module``; es-evolve must exit ``code`` with every
    child gone. Its log."""
    os.kill(_pid_of(children, module), signal.SIGKILL)
    assert proc.wait(timeout=60) == code, log.read_text()
    _assert_all_gone(children)
    return log.read_text()


def _assert_all_gone(children: dict[int, str], timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    survivors = {pid: command for pid, command in children.items() if _alive(pid)}
    for pid in survivors:
        os.kill(pid, signal.SIGKILL)
    assert not survivors, f"children survived es-evolve: {survivors}"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_to_es_evolve_stops_every_child_and_prints_the_resume_hint(tmp_path, signum):
    proc, log, children = _start_run(tmp_path)
    os.kill(proc.pid, signum)  # es-evolve alone: before, its children ran on for ever
    assert proc.wait(timeout=60) == 128 + signum, log.read_text()
    _assert_all_gone(children)
    text = log.read_text()
    assert f"stopped by {signal.Signals(signum).name}" in text, text
    assert "run_id:=watched resume:=true" in text and "popsize:=10" in text, text
    assert "optimizer: interrupted" in text  # it checkpointed on the way out
    assert (tmp_path / "runs/watched/checkpoint.pkl").exists()


def test_sigkill_of_es_evolve_leaves_no_child_running(tmp_path):
    """SIGKILL cannot be caught: every child, the optimizer included (it was started without
    PR_SET_PDEATHSIG and ran on for ever), gets SIGINT from the kernel and checkpoints."""
    proc, _log, children = _start_run(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    _assert_all_gone(children, timeout=30)
    assert (tmp_path / "runs/watched/checkpoint.pkl").exists()


def test_a_killed_optimizer_ends_es_evolve_non_zero_with_the_resume_hint(tmp_path):
    proc, log, children = _start_run(tmp_path)
    text = _kill_child(proc, log, children, "es_optimizer.optimizer_node", 128 + signal.SIGKILL)
    assert "optimizer ended the run (killed by SIGKILL" in text, text
    assert "run_id:=watched resume:=true" in text, text


def test_a_dead_recorder_stops_the_run_with_exit_4_and_the_resume_hint(tmp_path):
    """Decision: stop, not restart: a restarted recorder would miss what was published while
    none listened; the stopped run resumes from its checkpoint into the same bag."""
    proc, log, children = _start_run(tmp_path)
    text = _kill_child(proc, log, children, "es_optimizer.recorder_node", 4)
    assert "the recorder died (killed by SIGKILL" in text and "recorder.log" in text, text
    assert "run_id:=watched resume:=true" in text, text
    done = checkpoint.load(tmp_path / "runs/watched/checkpoint.pkl")["generation"]
    resumed = subprocess.run(
        [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "1", *SMALL,
         f"runs_dir:={tmp_path / 'runs'}", "run_id:=watched", "resume:=true",
         f"max_generations:={done + 1}"],
        cwd=REPO, env=isolated_ros_env(), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr


def test_a_dead_evaluator_is_reported_and_the_run_goes_on(tmp_path):
    proc, log, children = _start_run(tmp_path, "max_generations:=6", evaluators=2)
    victim = _pid_of(children, "es_evaluators.cartpole_evaluator")
    os.kill(victim, signal.SIGKILL)
    assert proc.wait(timeout=180) == 0, log.read_text()
    text = log.read_text()
    assert "died (killed by SIGKILL; see" in text and "its leases go to the 1 other" in text
    assert "finished watched: 6 generations" in text, text


def test_the_last_evaluator_dying_stops_the_run_with_the_resume_hint(tmp_path):
    proc, log, children = _start_run(tmp_path)
    text = _kill_child(proc, log, children, "es_evaluators.cartpole_evaluator", 4)
    assert "no evaluator is left" in text and "run_id:=watched resume:=true" in text, text


# --- bad values: one line, exit 2, and nothing left behind ----------------------------------

BAD_VALUES = [
    ("sigma:=-1", "parameter 'sigma' must be a finite number > 0.0, got -1.0"),
    ("algorithm_options:={bogus: 1}", "openai_es: unknown option(s) bogus; valid options:"),
    ("algorithm_options:={stepsize: abc}", "option 'stepsize' must be a finite number"),
    ("policy:=garbage", "parameter 'policy' must be a YAML mapping, got 'garbage'"),
    ("policy:={hidden: abc}", "recurrent 'hidden' must be a positive int, got 'abc'"),
    ("task_options:={reward: rl}", "unknown options ['reward']"),
    ("heartbeat_timeout_s:=-1", "parameter 'heartbeat_timeout_s' must be a finite number >= 0.1"),
    ("action_noise:=.nan", "parameter 'action_noise' must be a finite number >= 0.0, got nan"),
    ("action_noise:=.inf", "parameter 'action_noise' must be a finite number >= 0.0, got inf"),
]


@pytest.mark.parametrize(("override", "message"), BAD_VALUES)
def test_a_bad_value_is_one_line_and_leaves_no_run_directory(tmp_path, override, message):
    """Before: tracebacks (sigma, options, policy), a run that waited for ever (heartbeat -1,
    NaN noise), and a runs/<id>/ with logs and an empty bag after every refused start."""
    runs = tmp_path / "runs"
    result = subprocess.run(
        [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "0", *SMALL,
         f"runs_dir:={runs}", "run_id:=bad", override],
        cwd=REPO, env=isolated_ros_env(), capture_output=True, text=True, timeout=60)
    out = result.stdout + result.stderr
    assert result.returncode == 2, out
    assert "Traceback" not in out, out
    lines = [line for line in out.splitlines() if line.startswith("optimizer: ")]
    assert len(lines) == 1 and message in lines[0], out
    assert not (runs / "bad").exists(), sorted(p.name for p in (runs / "bad").rglob("*"))


def test_a_params_file_that_is_not_a_mapping_is_one_line(tmp_path):
    params = tmp_path / "list.yaml"
    params.write_text("- task: cartpole/LongDoublePole\n- popsize: 10\n")
    result = subprocess.run([ES_EVOLVE, str(params), f"runs_dir:={tmp_path / 'runs'}"],
                            cwd=REPO, env=isolated_ros_env(), capture_output=True, text=True,
                            timeout=60)
    out = result.stdout + result.stderr
    assert result.returncode != 0 and "Traceback" not in out, out
    assert f"params file {params} must be a mapping of node names" in out, out
    assert "its top level is list" in out
    assert not (tmp_path / "runs").exists()


def test_resume_refuses_changed_settings_and_keeps_the_run(tmp_path):
    """Before: ``resume:=true popsize:=80 seed:=2`` wrote 80 and seed 2 into config.yaml while
    the run went on with 10 and seed 1; another algorithm ended in a traceback."""
    runs = tmp_path / "runs"
    env = isolated_ros_env()
    base = [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "1", *SMALL,
            f"runs_dir:={runs}", "run_id:=kept"]
    first = subprocess.run([*base, "max_generations:=1"], cwd=REPO, env=env,
                           capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stdout + first.stderr
    run = runs / "kept"
    saved = {name: (run / name).read_bytes()
             for name in ("config.yaml", "checkpoint.pkl", "bag/metadata.yaml")}
    for changes, named in ((["popsize:=80", "seed:=2"], ["popsize 10 -> 80", "seed 1 -> 2"]),
                           (["algorithm:=snes"], ["algorithm 'openai_es' -> 'snes'"])):
        again = subprocess.run([*base, "resume:=true", "max_generations:=2", *changes],
                               cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
        out = again.stdout + again.stderr
        assert again.returncode == 2 and "Traceback" not in out, out
        line = next(line for line in out.splitlines() if line.startswith("optimizer: resume:"))
        assert all(item in line for item in named), line
        for name, content in saved.items():  # an existing run is never touched
            assert (run / name).read_bytes() == content, name


def test_a_child_whose_parent_died_before_it_asked_for_the_signal_ends_at_once():
    """PR_SET_PDEATHSIG set after the parent died sends nothing: the child checks its parent
    (here a parent pid that is not its own stands for a parent already gone) and ends before
    it starts the node, instead of running on as an orphan."""
    import functools

    from es_optimizer.evolve_cli import _die_with_parent

    orphan = subprocess.Popen(["sleep", "30"], preexec_fn=functools.partial(
        _die_with_parent, os.getpid() + 4_000_000))
    assert orphan.wait(timeout=10) == 1
    child = subprocess.Popen(["true"], preexec_fn=functools.partial(_die_with_parent,
                                                                    os.getpid()))
    assert child.wait(timeout=10) == 0


def test_a_node_whose_launcher_is_gone_stops_itself():
    """ES_STOP_WITH_PARENT names the launcher; a node whose parent is another process (here:
    a pid that is not its parent stands for a launcher that died) sends itself SIGINT and
    stops as on Ctrl-C, even if the kernel's death signal was lost during its start-up."""
    env = {**isolated_ros_env(), "ES_STOP_WITH_PARENT": str(os.getpid() + 4_000_000)}
    node = subprocess.Popen([sys.executable, "-m", "es_evaluators.cartpole_evaluator"],
                            cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        assert node.wait(timeout=60) in (0, 130)
    finally:
        node.kill()
