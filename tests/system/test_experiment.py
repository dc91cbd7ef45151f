"""es-experiment and es-report with real processes: a tiny study (2 algorithms × 2 seeds) on one
evaluator pool. Two runs at once give exactly the runs made one at a time; a SIGKILL of
es-experiment takes its nodes with it, and running it again finishes the study without
redoing the finished runs; es-report draws its tables and curves from the bags."""

from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import time

import matplotlib.image
import numpy as np
import pytest
from system import double_pole_study

from conftest import REPO, isolated_ros_env
from es_optimizer.bag.reader import read_run

TINY = double_pole_study("tiny", seeds=2, total_steps=4000, final_test_episodes=5)
RUNS = [f"double_pole-{a}-base-s{s}" for s in (1, 2) for a in ("openai_es", "snes")]


def experiment(study, out, *args, timeout: float = 240.0,
               pool: tuple[str, ...] = ("--evaluators", "2")) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "es_optimizer.experiment_cli", str(study),
                           "--studies-dir", str(out), *pool, *args],
                          capture_output=True, text=True, cwd=REPO, env=isolated_ros_env(),
                          timeout=timeout)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def one_at_a_time(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("alone")
    result = experiment(study, out, "--parallel", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    return out / "tiny"


def assert_same_runs(a, b) -> None:
    for run_id in RUNS:
        x, y = read_run(a / "runs" / run_id / "bag"), read_run(b / "runs" / run_id / "bag")
        assert x.generations == y.generations and x.generations, run_id
        for g in x.generations:
            np.testing.assert_array_equal(x.fitness[g], y.fitness[g], err_msg=run_id)
            np.testing.assert_array_equal(x.centres[g], y.centres[g], err_msg=run_id)
        np.testing.assert_array_equal(x.final_test.episode_returns, y.final_test.episode_returns)


def test_two_runs_at_once_on_one_pool_equal_the_runs_made_alone(study, one_at_a_time,
                                                                  tmp_path):
    result = experiment(study, tmp_path, "--parallel", "2")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "4/4 runs done" in result.stdout
    assert_same_runs(tmp_path / "tiny", one_at_a_time)
    again = experiment(study, tmp_path, "--parallel", "2")
    assert "4 already done, 0 to run" in again.stdout


def test_runs_evaluated_in_their_own_optimizers_equal_the_runs_served_by_a_pool(
        study, one_at_a_time, tmp_path):
    """--in-process: no evaluator pool, a run per core, each optimizer evaluating its own
    candidates and writing its own bag; every run is the one the pool gave."""
    result = experiment(study, tmp_path, "--parallel", "2", pool=("--in-process",))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "each run evaluates in its own optimizer" in result.stdout
    assert "4/4 runs done" in result.stdout
    assert not list((tmp_path / "tiny" / "logs").glob("*evaluator*"))
    assert not list((tmp_path / "tiny" / "runs").glob("*/logs/recorder.log")), "one process"
    assert_same_runs(tmp_path / "tiny", one_at_a_time)
    both = experiment(study, tmp_path, "--dry-run", pool=("--in-process", "--evaluators", "2"))
    assert both.returncode == 2
    assert "--in-process starts no evaluators; --evaluators 2 cannot go with it" in both.stderr


def test_sigkill_then_resume_finishes_without_redoing_finished_runs(study, one_at_a_time,
                                                                    tmp_path):
    out = tmp_path / "tiny"
    proc = subprocess.Popen([sys.executable, "-m", "es_optimizer.experiment_cli", str(study),
                             "--studies-dir", str(tmp_path), "--evaluators", "2",
                             "--parallel", "1"], cwd=REPO, env=isolated_ros_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 180
    while not (out / "runs" / RUNS[0] / "complete.yaml").exists():
        assert time.monotonic() < deadline and proc.poll() is None, "first run never finished"
        time.sleep(0.2)
    time.sleep(1.0)  # into the second run
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # its nodes get SIGINT as it dies: they checkpoint, close their bags and stop
    evaluator_pids = [int(m) for log in (out / "logs").glob("*.log")
                      for m in re.findall(r"_evaluator_\w+?_(\d+) serves", log.read_text())]
    assert len(evaluator_pids) == 2

    def alive() -> list[str]:
        found = subprocess.run(["pgrep", "-f", str(tmp_path)], capture_output=True, text=True)
        return found.stdout.split() + [str(p) for p in evaluator_pids
                                       if os.path.exists(f"/proc/{p}")]

    deadline = time.monotonic() + 20
    while alive() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not alive(), "nodes outlived es-experiment"
    finished = {r: (out / "runs" / r / "complete.yaml").stat().st_mtime_ns for r in RUNS
                if (out / "runs" / r / "complete.yaml").exists()}
    assert RUNS[0] in finished and len(finished) < len(RUNS)
    result = experiment(study, tmp_path, "--parallel", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"{len(finished)} already done" in result.stdout
    for run_id, stamp in finished.items():
        assert (out / "runs" / run_id / "complete.yaml").stat().st_mtime_ns == stamp
    assert_same_runs(out, one_at_a_time)


def test_an_in_process_study_sigkilled_mid_run_stops_its_run_hosts_and_resumes_exactly(
        tmp_path):
    """--in-process runs each run on a run host (one process per core, a run after another):
    a SIGKILL of es-experiment in the second run of a host stops the host (its run
    checkpoints), and the study run again resumes that run and gives the runs made without
    the kill."""
    study = tmp_path / "longer.yaml"
    study.write_text(double_pole_study("longer", seeds=1, total_steps=1_000_000,
                                       final_test_episodes=5))
    runs = ["double_pole-openai_es-base-s1", "double_pole-snes-base-s1"]
    whole = experiment(study, tmp_path / "whole", "--parallel", "1", pool=("--in-process",))
    assert whole.returncode == 0, whole.stdout + whole.stderr
    out = tmp_path / "killed" / "longer"
    proc = subprocess.Popen([sys.executable, "-m", "es_optimizer.experiment_cli", str(study),
                             "--studies-dir", str(tmp_path / "killed"), "--in-process",
                             "--parallel", "1"], cwd=REPO, env=isolated_ros_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    second_log = out / "runs" / runs[1] / "logs" / "optimizer.log"
    deadline = time.monotonic() + 180
    while not (second_log.is_file() and "gen     0" in second_log.read_text()):
        assert time.monotonic() < deadline and proc.poll() is None, "second run never began"
        time.sleep(0.05)
    hosts = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                           text=True).stdout.split()
    assert len(hosts) == 1, hosts  # --parallel 1: one host ran the first run, runs the second
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while any(os.path.exists(f"/proc/{pid}") for pid in hosts) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(os.path.exists(f"/proc/{pid}") for pid in hosts), "a host outlived it"
    assert (out / "runs" / runs[0] / "complete.yaml").is_file()
    assert not (out / "runs" / runs[1] / "complete.yaml").exists(), "killed too late"
    assert "interrupted; resume with" in second_log.read_text()
    again = experiment(study, tmp_path / "killed", "--parallel", "1", pool=("--in-process",))
    assert again.returncode == 0, again.stdout + again.stderr
    assert "1 already done, 1 to run (1 to resume)" in again.stdout
    for run_id in runs:
        x = read_run(out / "runs" / run_id / "bag")
        y = read_run(tmp_path / "whole" / "longer" / "runs" / run_id / "bag")
        assert x.generations == y.generations and x.generations, run_id
        for g in x.generations:
            np.testing.assert_array_equal(x.fitness[g], y.fitness[g], err_msg=run_id)
        np.testing.assert_array_equal(x.final_test.episode_returns,
                                      y.final_test.episode_returns)


def test_report_has_the_tables_and_plotted_curves(one_at_a_time, tmp_path):
    result = subprocess.run([sys.executable, "-m", "es_optimizer.report_cli",
                             str(one_at_a_time), "--out", str(tmp_path)],
                            capture_output=True, text=True, cwd=REPO, timeout=120)
    assert result.returncode == 0, result.stderr
    text = (tmp_path / "report.md").read_text()
    assert "4 complete runs of 4" in text and "| Long double-pole |" in text
    assert "Table 1" in text and "Table 2" in text and "**" in text  # the bold set
    assert "Figure 1" in text  # the double pole is one of Table 1's problems
    assert (tmp_path / "table1.csv").read_text().count("\n") == 3  # header + 2 columns
    assert (tmp_path / "runs.csv").read_text().count("\n") == 5  # header + every run
    for row in csv.DictReader((tmp_path / "runs.csv").read_text().splitlines()):
        test = read_run(one_at_a_time / "runs" / row["run_id"] / "bag").final_test
        assert float(row["selection_reward"]) == test.selection_fitness
        assert int(row["best_generation"]) == test.generation
    html = (tmp_path / "report.html").read_text()
    assert "<table>" in html and "data:image/png;base64," in html
    image = matplotlib.image.imread(tmp_path / "figure_reward.png")[..., :3]
    blue = (np.abs(image - np.array([0.12, 0.47, 0.71])).sum(axis=-1) < 0.1).sum()
    orange = (np.abs(image - np.array([1.0, 0.5, 0.05])).sum(axis=-1) < 0.1).sum()
    assert blue > 200 and orange > 200, (blue, orange)  # both lines (and bands) are drawn


PPO_STUDY = """
name: tinyppo
problems: {hopper_bullet: params/hopper_bullet.yaml}
algorithms:
  ppo: {algorithm_options: "{n_envs: 2}"}
variants:
  es: {}
  rl: {task_options: "{reward: rl}"}
seeds: 1
overrides: {total_steps: 2048, max_steps: 100, post_eval_episodes: 1, final_test_episodes: 2}
"""


def test_ppo_runs_in_a_study_and_an_interrupted_one_starts_again(tmp_path):
    """PPO is one more algorithm of a study: its runs go through es-experiment and es-report
    like the ES runs; an interrupted PPO run (which cannot resume) is run again from scratch
    instead of failing on resume."""
    path = tmp_path / "tinyppo.yaml"
    path.write_text(PPO_STUDY)
    partial = tmp_path / "tinyppo" / "runs" / "hopper_bullet-ppo-rl-s1"
    partial.mkdir(parents=True)
    (partial / "checkpoint.pkl").write_bytes(b"left by an interrupted run")
    result = experiment(path, tmp_path, "--parallel", "2")
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    assert "hopper_bullet-ppo-rl-s1 (ppo) cannot resume; starting it again" in out
    assert "2/2 runs done" in out
    for run_id in ("hopper_bullet-ppo-es-s1", "hopper_bullet-ppo-rl-s1"):
        record = read_run(tmp_path / "tinyppo" / "runs" / run_id / "bag")
        assert record.parameters["algorithm"] == "ppo" and record.final_test is not None
        assert [row.steps_used for row in record.rows] == [2048]
    assert read_run(partial / "bag").parameters["task_options"]["reward"] == "rl"
    report = subprocess.run([sys.executable, "-m", "es_optimizer.report_cli",
                             str(tmp_path / "tinyppo"), "--out", str(tmp_path / "report")],
                            capture_output=True, text=True, cwd=REPO, timeout=120)
    assert report.returncode == 0, report.stderr
    text = (tmp_path / "report" / "report.md").read_text()
    assert "2 complete runs of 2" in text and "| HopperBullet | distance_m |" in text
    assert "the runs optimise different rewards (PPO, ES reward: es, PPO, RL reward: rl)" in text
    assert "| HopperBullet, ES reward |" in text  # rewards compared only within a reward
    for name in ("final_hopper_bullet", "figure_reward_rl", "figure_reward_es",
                 "figure_distance_rl", "figure_distance_es"):  # the paper's Figures 2-5
        assert (tmp_path / "report" / f"{name}.png").is_file(), name
