"""Helpers of the system tests: start real optimizer, evaluator and recorder processes on an
isolated DDS domain and read what they leave behind."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from conftest import REPO
from es_tasks import family_of

#: A short double-pole run: 6 generations of 10 candidates (+ centre) × 5 episodes.
SHORT_RUN = {
    "task": "cartpole/LongDoublePole",
    "algorithm": "openai_es",
    "popsize": 10,
    "episodes": 5,
    "post_eval_episodes": 5,
    "max_generations": 6,
    "total_steps": 100_000_000,
    "lease_timeout_s": 3.0,
    "heartbeat_timeout_s": 2.0,
    "log_interval_s": 0.0,
}
#: The same, held until the recorder listens (runs whose bag the test reads).
RECORDED_RUN = {**SHORT_RUN, "wait_for_recorder": True}


def params_file(path: Path, **parameters) -> Path:
    path.write_text(yaml.safe_dump({"optimizer": {"ros__parameters": parameters}}))
    return path


def double_pole_study(name: str, seeds: int, total_steps: int, final_test_episodes: int) -> str:
    """A study file of OpenAI-ES and sNES runs on a double pole small enough for a test."""
    return f"""
name: {name}
problems: {{double_pole: params/double_pole.yaml}}
algorithms: [openai_es, snes]
seeds: {seeds}
overrides: {{popsize: 6, episodes: 2, max_steps: 50, post_eval_episodes: 2,
            final_test_episodes: {final_test_episodes}, total_steps: {total_steps},
            lease_timeout_s: 5.0, heartbeat_timeout_s: 3.0}}
"""


class System:
    """The processes of one run; every one is killed when the test ends."""

    def __init__(self, tmp_path: Path, env: dict[str, str]) -> None:
        self.tmp, self.env = tmp_path, env
        self.runs = tmp_path / "runs"
        self.procs: list[subprocess.Popen] = []
        self.logs: dict[subprocess.Popen, Path] = {}

    def params(self, **parameters) -> Path:
        """The optimizer's params file ``p.yaml`` of this system, its runs under :attr:`runs`."""
        return params_file(self.tmp / "p.yaml", **parameters, runs_dir=str(self.runs))

    def start(self, module: str, *ros_args: str, name: str) -> subprocess.Popen:
        log = self.tmp / f"{name}.log"
        args = [sys.executable, "-m", module]
        if ros_args:
            args += ["--ros-args", *ros_args]
        with open(log, "a") as out:
            proc = subprocess.Popen(args, env=self.env, cwd=REPO, stdout=out,
                                    stderr=subprocess.STDOUT)
        self.procs.append(proc)
        self.logs[proc] = log
        return proc

    def start_script(self, script: Path, *args: str, name: str) -> subprocess.Popen:
        log = self.tmp / f"{name}.log"
        with open(log, "a") as out:
            proc = subprocess.Popen([sys.executable, str(script), *args], env=self.env,
                                    cwd=REPO, stdout=out, stderr=subprocess.STDOUT)
        self.procs.append(proc)
        self.logs[proc] = log
        return proc

    def recorder(self, *params: str, name: str = "recorder") -> subprocess.Popen:
        args = ["-p", f"runs_dir:={self.runs}"]
        for item in params:
            args += ["-p", item]
        return self.start("es_optimizer.recorder_node", *args, name=name)

    def evaluator(self, index: int, *ros_args: str, family: str = "cartpole") -> subprocess.Popen:
        return self.start(f"es_evaluators.{family}_evaluator", *ros_args,
                          name=f"evaluator{index}")

    def optimizer(self, params: Path, *overrides: str, name: str = "optimizer"):
        args = ["--params-file", str(params)]
        for item in overrides:
            args += ["-p", item]
        return self.start("es_optimizer.optimizer_node", *args, name=name)

    def log(self, proc: subprocess.Popen) -> str:
        return self.logs[proc].read_text()

    def wait_for(self, proc: subprocess.Popen, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.log(proc):
            if time.monotonic() > deadline:
                raise AssertionError(f"{text!r} not in log after {timeout} s:\n{self.log(proc)}")
            if proc.poll() is not None and text not in self.log(proc):
                raise AssertionError(f"process ended before {text!r}:\n{self.log(proc)}")
            time.sleep(0.05)

    def finish(self, proc: subprocess.Popen, timeout: float = 120.0) -> int:
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise AssertionError(f"timed out:\n{self.log(proc)}") from exc

    def stop_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def run_short(tmp_path: Path, env: dict[str, str], run_id: str, evaluators: int,
              **extra) -> Path:
    """A complete SHORT_RUN with ``evaluators`` evaluators and a recorder; returns the bag."""
    system = System(tmp_path, env)
    params = params_file(tmp_path / f"{run_id}.yaml", **{**RECORDED_RUN, **extra},
                         run_id=run_id, runs_dir=str(system.runs))
    try:
        system.recorder()
        family = family_of(extra.get("task", SHORT_RUN["task"]))
        for i in range(evaluators):
            system.evaluator(i, family=family)
        opt = system.optimizer(params)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    return system.runs / run_id / "bag"


def assert_runs_equal(run, reference) -> None:
    """Two recorded runs are the same: the same generations, each with the same fitness and
    centre, the same best policy and the same final test."""
    assert run.generations == reference.generations and reference.generations
    for g in reference.generations:
        np.testing.assert_array_equal(run.fitness[g], reference.fitness[g], err_msg=f"gen {g}")
        np.testing.assert_array_equal(run.centres[g], reference.centres[g], err_msg=f"gen {g}")
    assert run.best.fitness == reference.best.fitness
    np.testing.assert_array_equal(run.best.genome, reference.best.genome)
    np.testing.assert_array_equal(run.final_test.episode_returns,
                                  reference.final_test.episode_returns)
