"""The fault suite: one run through everything that goes wrong on real machines — an evaluator
killed and restarted, another stopped (SIGSTOP) past the lease and heartbeat timeouts and
continued, the optimizer killed and resumed five times, the recorder killed and restarted —
ends with the bag complete and every generation, the best policy and the final test equal to
the undisturbed run's."""

from __future__ import annotations

import signal
import time

import pytest
from system import RECORDED_RUN, System, assert_runs_equal, params_file, run_short

from conftest import isolated_ros_env
from es_optimizer.bag.reader import read_run

LONG = {**RECORDED_RUN, "max_generations": 60}


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("undisturbed")
    return read_run(run_short(tmp, isolated_ros_env(), "calm", evaluators=2, **LONG))


def generations_logged(system: System, proc) -> int:
    return system.log(proc).count("] [optimizer]: gen ")


def wait_generations(system: System, proc, count: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while generations_logged(system, proc) < count:
        assert proc.poll() is None, f"the optimizer ended early:\n{system.log(proc)}"
        assert time.monotonic() < deadline, system.log(proc)
        time.sleep(0.02)


@pytest.mark.parametrize("depth", [1, pytest.param(3, marks=pytest.mark.slow)])
def test_every_fault_at_once_changes_nothing(tmp_path, undisturbed, depth):
    """At ``pipeline_depth`` 3 the kills also land while g's post-evaluation runs beside
    g+1's leases; the run still equals the undisturbed one-at-a-time run."""
    system = System(tmp_path, isolated_ros_env())
    params = params_file(tmp_path / "p.yaml", **LONG, run_id="faults",
                         runs_dir=str(system.runs), pipeline_depth=depth)
    try:
        recorder = system.recorder("run_id:=faults")
        victim = system.evaluator(0, "-p", "capacity:=4")
        sleeper = system.evaluator(1, "-p", "capacity:=4")
        opt = system.optimizer(params, name="optimizer_0")
        wait_generations(system, opt, 2)
        victim.send_signal(signal.SIGKILL)  # the sleeper goes on alone
        wait_generations(system, opt, 4)
        sleeper.send_signal(signal.SIGSTOP)  # now nobody evaluates: the leases expire
        time.sleep(RECORDED_RUN["lease_timeout_s"] + RECORDED_RUN["heartbeat_timeout_s"] + 1)
        sleeper.send_signal(signal.SIGCONT)
        system.evaluator(2, "-p", "capacity:=4")
        wait_generations(system, opt, 6)
        recorder.send_signal(signal.SIGKILL)
        wait_generations(system, opt, 8)
        system.recorder("run_id:=faults", name="recorder_again")
        for kill in range(5):
            opt.send_signal(signal.SIGKILL)
            opt.wait()
            opt = system.optimizer(params, "resume:=true", name=f"optimizer_{kill + 1}")
            if kill < 4:
                wait_generations(system, opt, 1)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    run = read_run(system.runs / "faults/bag")
    assert undisturbed.generations == list(range(60))
    assert_runs_equal(run, undisturbed)
    assert not list((system.runs / "faults/outbox").iterdir()), "the recorder has it all"
