"""The ROS 2 system with real processes over real DDS: optimizer, evaluators, recorder.

Every run is the short double-pole run of tests/peers/system.py; a reference run with one evaluator
is what the disturbed runs must reproduce exactly (fitness arrays and centres of every
generation), since a candidate's result depends only on the run's seeds.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from system import (
    RECORDED_RUN,
    SHORT_RUN,
    System,
    assert_runs_equal,
    params_file,
    run_short,
)

from conftest import REPO, isolated_ros_env
from es_optimizer.bag.reader import read_run
from es_optimizer.inspect_cli import print_run
from es_optimizer.storage.outbox import Outbox
from es_optimizer.storage.policy_file import load_policy

GENERATIONS = list(range(SHORT_RUN["max_generations"]))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reference")
    return read_run(run_short(tmp, isolated_ros_env(), "ref", evaluators=1))


def assert_same_run(run, reference) -> None:
    assert sorted(set(run.generations)) == GENERATIONS == sorted(set(reference.generations))
    assert_runs_equal(run, reference)


def test_two_evaluators_and_recorder_finish_and_record_every_generation(tmp_path, reference):
    run = read_run(run_short(tmp_path, isolated_ros_env(), "two", evaluators=2))
    assert run.generations == GENERATIONS
    assert all(len(run.fitness[g]) == SHORT_RUN["popsize"] for g in GENERATIONS)
    assert run.parameters["task"] == "cartpole/LongDoublePole"
    # Heartbeats carry the run id of an evaluator's last work: one too slow to get any lease
    # of this short run is not recorded.
    assert 1 <= len([e for e in run.evaluators if "cartpole_evaluator" in e.evaluator_id]) <= 2
    assert run.best is not None and run.best.genome.size == 165
    assert (tmp_path / "runs/two/checkpoint.pkl").is_file()
    saved = load_policy(tmp_path / "runs/two")
    np.testing.assert_array_equal(saved["genome"], run.best.genome)
    assert saved["fitness"] == run.best.fitness and saved["task"] == "cartpole/LongDoublePole"
    assert_same_run(run, reference)


def test_the_run_ends_with_a_final_test_of_its_best_policy(reference):
    """The best policy re-tested on the task's fresh episodes (500 on the double pole, as the
    authors' test mode) is in the bag, in final_test.yaml, and es-test reproduces it."""
    test = reference.final_test
    assert test is not None and test.episodes == 500 and test.protocol == "paper"
    assert test.generation == reference.best.generation
    assert test.selection_fitness == reference.best.fitness
    assert test.abs_weight_mean == pytest.approx(np.abs(reference.best.genome).mean())
    run_dir = reference.path.parent
    saved = yaml.safe_load((run_dir / "final_test.yaml").read_text())
    assert saved["fitness"] == test.fitness and saved["episodes"] == 500
    expected = f"{test.fitness:.6g} ± {test.fitness_std:.3g} over 500 fresh episodes"
    out = subprocess.run([sys.executable, "-m", "es_optimizer.final_test_cli", str(run_dir),
                          "--no-write"], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert expected in out.stdout
    report = io.StringIO()
    print_run(reference, report)
    assert "final test (the run's result)" in report.getvalue() and expected in report.getvalue()


def test_three_evaluators_give_identical_results(tmp_path, reference):
    run = read_run(run_short(tmp_path, isolated_ros_env(), "three", evaluators=3))
    assert_same_run(run, reference)


def test_evaluator_killed_mid_generation(tmp_path, reference):
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="kill")
    try:
        system.recorder()
        victim = system.evaluator(0, "-p", "capacity:=1")
        system.evaluator(1, "-p", "capacity:=1")
        opt = system.optimizer(params)
        system.wait_for(opt, "gen     1")
        victim.send_signal(signal.SIGKILL)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    assert_same_run(read_run(system.runs / "kill/bag"), reference)


def test_optimizer_killed_and_resumed(tmp_path, reference):
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="resume")
    try:
        system.recorder()
        system.evaluator(0)
        first = system.optimizer(params, name="optimizer_first")
        system.wait_for(first, "gen     2")
        first.send_signal(signal.SIGKILL)
        first.wait()
        second = system.optimizer(params, "resume:=true", name="optimizer_second")
        assert system.finish(second) == 0, system.log(second)
        assert "resumed resume after generation" in system.log(second)
    finally:
        system.stop_all()
    assert_same_run(read_run(system.runs / "resume/bag"), reference)


#: A run evaluated in its optimizer, recorded by a recorder node or (``record_in_process``) by
#: the optimizer itself: a run composed into one process, es-experiment --in-process's.
RECORDED_HERE = pytest.mark.parametrize("recorded_here", [False, True],
                                        ids=["recorder_node", "record_in_process"])


@RECORDED_HERE
def test_a_run_evaluated_in_its_own_optimizer_is_the_same_run(tmp_path, reference,
                                                              recorded_here):
    """evaluate_in_process: no evaluator node, the same generations, best policy and final
    test; an evaluator that asks for work is told the run needs none. Recorded in the
    optimizer's own process, the bag is the one a recorder node writes."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="here", evaluate_in_process=True,
                           record_in_process=recorded_here)
    try:
        if not recorded_here:
            system.recorder()
        opt = system.optimizer(params)
        system.wait_for(opt, "evaluating in this process")
        assert system.finish(opt) == 0, system.log(opt)
        assert "waiting for evaluators" not in system.log(opt)
    finally:
        system.stop_all()
    run = read_run(system.runs / "here/bag")
    assert_same_run(run, reference)
    assert [row.evaluators_alive for row in run.rows] == [0] * len(GENERATIONS)


@RECORDED_HERE
def test_a_run_evaluated_in_its_optimizer_resumes_exactly_after_sigkill(tmp_path, reference,
                                                                       recorded_here):
    """SIGKILLed mid-run with checkpoints a second apart, resumed with the recorder still
    recording: the generations since the checkpoint are done again and the bag is the run's.
    Recorded in the optimizer's process, the kill tears the bag's open piece too: the resumed
    run repairs it and re-sends what the bag lacks from its outbox."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="here_resume", evaluate_in_process=True,
                           record_in_process=recorded_here)
    try:
        if not recorded_here:
            system.recorder()
        first = system.optimizer(params, name="optimizer_first")
        system.wait_for(first, "gen     2")
        first.send_signal(signal.SIGKILL)
        first.wait()
        second = system.optimizer(params, "resume:=true", name="optimizer_second")
        assert system.finish(second) == 0, system.log(second)
    finally:
        system.stop_all()
    assert_same_run(read_run(system.runs / "here_resume/bag"), reference)


def test_an_optimizer_paused_past_its_lanes_timeout_goes_on(tmp_path, reference):
    """SIGSTOP of the optimizer and its evaluators for longer than an evaluator's lane is kept
    (a suspended machine, a study's paused process group), then SIGCONT, the optimizer first:
    the run goes on and gives the reference's generations. Two full-budget study runs ended
    with exit 1 after such a pause: the first callback read was an evaluator's queued request
    on its lane, which found the evaluator silent for minutes and closed that very lane, so
    rclpy had no service to answer on (InvalidHandle out of the spin); lanes now close only
    between callbacks. This test does not force that ordering (it passed on the old code too);
    it guards the rest of what a pause does: leases, heartbeats, the recorder."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**{**RECORDED_RUN, "heartbeat_timeout_s": 1.5}, run_id="paused")
    try:
        system.recorder()
        evaluators = [system.evaluator(0), system.evaluator(1)]
        opt = system.optimizer(params, "max_generations:=40")
        system.wait_for(opt, "gen     3")
        for proc in (opt, *evaluators):
            proc.send_signal(signal.SIGSTOP)
        time.sleep(1.5 * 10 + 3)  # past LANE_KEPT_TIMEOUTS heartbeat timeouts
        opt.send_signal(signal.SIGCONT)  # it reads what was queued before anyone beats again
        time.sleep(2.0)
        for proc in evaluators:
            proc.send_signal(signal.SIGCONT)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    run = read_run(system.runs / "paused/bag")
    assert run.generations == list(range(40)) and run.final_test is not None
    for g in GENERATIONS:  # the reference's generations are this run's first ones
        np.testing.assert_array_equal(run.fitness[g], reference.fitness[g])
        np.testing.assert_array_equal(run.centres[g], reference.centres[g])


def test_first_generation_waits_for_the_runs_own_recorder(tmp_path, reference):
    """Another run's recorder listens on the same topics, but only this run's recorder may
    release generation 0: started late, it still records generation 0's centre."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="mine")
    try:
        system.recorder("run_id:=theirs", name="recorder_theirs")
        system.evaluator(0)
        opt = system.optimizer(params)
        system.wait_for(opt, "run mine:")  # the banner
        time.sleep(4.0)
        assert "gen     0" not in system.log(opt), "a foreign recorder released generation 0"
        system.recorder("run_id:=mine", name="recorder_mine")
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    assert_same_run(read_run(system.runs / "mine/bag"), reference)
    assert not (system.runs / "theirs/bag/metadata.yaml").exists() or \
        read_run(system.runs / "theirs/bag").generations == []


def test_no_recorder_acknowledgement_aborts_with_a_clear_error(tmp_path):
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="alone", recorder_timeout_s=2.0)
    try:
        system.evaluator(0)
        opt = system.optimizer(params)
        assert system.finish(opt, timeout=60) == 3, system.log(opt)
    finally:
        system.stop_all()
    assert "the recorder of run alone did not acknowledge generation 0 within 2.0 s" in \
        system.log(opt)


def test_with_a_shared_secret_a_forged_recorder_acknowledgement_releases_nothing(tmp_path):
    """No recorder runs; a node without the secret acknowledges generation after generation on
    the run's /es/run/<token>/recorded. Believed, it would release generation 0 and empty the
    outbox; refused, the run ends as one whose recorder never answered."""
    env = {**isolated_ros_env(), "ES_ROS2_SECRET": "a test secret of 32 bytes or so.."}
    system = System(tmp_path, env)
    params = system.params(**RECORDED_RUN, run_id="acked", recorder_timeout_s=4.0)
    try:
        system.env = {k: v for k, v in env.items() if k != "ES_ROS2_SECRET"}
        system.start_script(REPO / "tests/peers/ack_forger.py", "acked", "30", name="forger")
        system.env = env
        system.evaluator(0)
        opt = system.optimizer(params)
        assert system.finish(opt, timeout=90) == 3, system.log(opt)
    finally:
        system.stop_all()
    log = system.log(opt)
    assert "the recorder of run acked did not acknowledge generation 0 within 4.0 s" in log
    assert "refused a recorder acknowledgement from 'acked': it is not signed" in log or \
        "refused a recorder acknowledgement from 'acked': its signature does not match" in log


def test_with_a_shared_secret_a_node_without_it_can_neither_feed_nor_forge(tmp_path,
                                                                            reference):
    """ES_ROS2_SECRET set for the run's nodes; a rogue node on the same domain forges a
    generation, heartbeats, stats and a best policy, asks for work and submits results: it is
    refused everywhere, and the run equals the one made without a secret."""
    env = {**isolated_ros_env(), "ES_ROS2_SECRET": "a test secret of 32 bytes or so.."}
    system = System(tmp_path, env)
    params = system.params(**RECORDED_RUN, run_id="secret")
    try:
        system.recorder()
        evaluator = system.evaluator(0, "-p", "capacity:=2")
        opt = system.optimizer(params)
        rogue_env = {k: v for k, v in env.items() if k != "ES_ROS2_SECRET"}
        system.env = rogue_env
        rogue = system.start_script(REPO / "tests/peers/rogue_node.py", name="rogue")
        system.env = env
        assert system.finish(rogue, timeout=90) == 0, system.log(rogue)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    replies = {json.loads(line)["case"]: json.loads(line)
               for line in system.log(rogue).splitlines() if line.startswith('{"case"')}
    assert "request refused: it is not signed" in replies["request_work"]["reason"]
    assert not replies["submit"]["accepted"]
    assert "results refused: it is not signed" in replies["submit"]["reason"]
    log = system.log(opt)
    assert "refused a work request from '/rogue'" in log
    assert 1 <= log.count("refused a heartbeat") <= 6, "a flood of forgeries floods the log"
    assert "refused a generation from 'secret': its signature does not match" in \
        system.log(evaluator)
    assert "not recording a message on /es/generation" in system.log(system.procs[0])
    assert_same_run(read_run(system.runs / "secret/bag"), reference)


def test_a_namespace_keeps_a_run_and_its_evaluators_apart_with_its_params_file(tmp_path,
                                                                               reference):
    """`-r __ns:=/lab_a` on every node of a run: an evaluator of another namespace does not
    serve it, its own does, and the shipped params file (whose block is /**/optimizer) still
    applies: the run equals the reference made in the root namespace."""
    system = System(tmp_path, isolated_ros_env())
    params = tmp_path / "p.yaml"
    params.write_text(yaml.safe_dump({"/**/optimizer": {"ros__parameters": {
        **RECORDED_RUN, "run_id": "ns", "runs_dir": str(system.runs)}}}))
    try:
        system.start("es_optimizer.recorder_node", "-r", "__ns:=/lab_a", "-p",
                     f"runs_dir:={system.runs}", name="recorder_a")
        system.evaluator(0, "-r", "__ns:=/lab_b")
        opt = system.start("es_optimizer.optimizer_node", "-r", "__ns:=/lab_a",
                           "--params-file", str(params), name="optimizer_a")
        system.wait_for(opt, "no 'cartpole' evaluator is alive", timeout=30)
        assert "gen     0" not in system.log(opt)
        system.evaluator(1, "-r", "__ns:=/lab_a")
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    assert_same_run(read_run(system.runs / "ns/bag"), reference)


def test_generations_the_recorder_missed_before_a_crash_are_resent_on_resume(tmp_path,
                                                                             reference):
    """The recorder dies while the optimizer completes and checkpoints generations, then the
    optimizer is SIGKILLed: what no recorder got died with the optimizer's DDS history. The
    resumed optimizer re-sends the checkpointed generations its (new) recorder has not on
    disk (runs/<id>/outbox), and the bag ends complete, equal to the reference. (A checkpoint
    every generation, so that several checkpointed generations wait in the outbox.)"""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**RECORDED_RUN, run_id="holes", checkpoint_interval_s=0.0)
    try:
        recorder = system.recorder("run_id:=holes")
        system.evaluator(0)
        first = system.optimizer(params, name="optimizer_first")
        system.wait_for(first, "gen     0")
        recorder.send_signal(signal.SIGKILL)
        system.wait_for(first, "gen     3")
        first.send_signal(signal.SIGKILL)
        first.wait()
        outbox = Outbox(system.runs / "holes/outbox").generations()
        assert len(outbox) >= 2, f"generations 1..3 await a recorder: {outbox}"
        system.recorder("run_id:=holes", name="recorder_second")
        second = system.optimizer(params, "resume:=true", name="optimizer_second")
        assert system.finish(second) == 0, system.log(second)
    finally:
        system.stop_all()
    assert_same_run(read_run(system.runs / "holes/bag"), reference)
    assert "checkpointed generations that the recorder had not confirmed" in system.log(second)
    assert not list((system.runs / "holes/outbox").iterdir()), "everything is confirmed"


def test_a_second_optimizer_of_the_same_run_refuses_to_start(tmp_path, reference):
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**SHORT_RUN, run_id="dup")
    try:
        first = system.optimizer(params, name="optimizer_first")
        system.wait_for(first, "no 'cartpole' evaluator is alive")
        second = system.optimizer(params, "resume:=true", name="optimizer_second")
        assert system.finish(second, timeout=60) == 2, system.log(second)
        assert "another optimizer already runs dup (runs directory" in system.log(second)
        system.evaluator(0)
        assert system.finish(first) == 0, system.log(first)
    finally:
        system.stop_all()
    assert (system.runs / "dup/final_test.yaml").is_file()


def test_forty_evaluators_asking_at_once_are_all_answered_without_a_resend(tmp_path):
    """Forty requests for work reach the run's service at the same moment, each sent once: the
    service keeps every one until the node takes it (rclpy's default queue of ten dropped most
    of them, and each dropped evaluator waited for its own re-send)."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**SHORT_RUN, run_id="burst")
    try:
        opt = system.optimizer(params)
        system.wait_for(opt, "no 'cartpole' evaluator is alive")
        burst = system.start_script(REPO / "tests/peers/burst.py", "burst", "40", "20",
                                    name="burst")
        assert system.finish(burst, timeout=120) == 0, system.log(burst)
    finally:
        system.stop_all()
    stats = json.loads(system.log(burst).strip().splitlines()[-1])
    assert stats == {"sent": 40, "answered": 40}, stats


def _probe_states(system: System, probe) -> list[dict]:
    return [json.loads(line) for line in system.log(probe).splitlines()
            if line.startswith("{")]


def _wait_for_state(system: System, probe, check, timeout: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for state in _probe_states(system, probe):
            if check(state):
                return state
        time.sleep(0.1)
    raise AssertionError(f"never seen:\n{system.log(probe)}")


def test_each_evaluator_moves_to_a_lane_of_its_own_which_closes_when_it_dies(tmp_path):
    """Every reply of a shared service reaches all its clients; each evaluator therefore gets
    a pair of the run's services of its own after its first request, moves to it and drops
    the run-wide pair. A request there in another's name is refused; the lane of an evaluator
    that died closes; after an optimizer restart the evaluator is served on its lane at once."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**{**SHORT_RUN, "max_generations": 100_000}, run_id="lanes")
    try:
        opt = system.optimizer(params)
        system.evaluator(0, "-r", "__node:=lane_a")
        second = system.evaluator(1, "-r", "__node:=lane_b")
        system.wait_for(opt, "gen     3")
        probe = system.start_script(REPO / "tests/peers/lanes_probe.py", "lanes", "90",
                                    "lane_a", "lane_b", name="probe")
        _wait_for_state(system, probe, lambda s: s.get("lanes") == ["lane_a", "lane_b"] and
                        s["clients"] == {"lane_a": ["lane"], "lane_b": ["lane"]})
        intruder = _wait_for_state(system, probe, lambda s: "intruder" in s)
        assert "sent on the lane of /lane_a" in intruder["intruder"], intruder
        second.kill()
        _wait_for_state(system, probe, lambda s: s.get("lanes") == ["lane_a"])
        before = system.log(opt).count("| evaluators 1 |")
        time.sleep(3.0)
        assert system.log(opt).count("| evaluators 1 |") > before  # lane_a works on alone
        opt.kill()  # its lanes die with it; the new one opens lane_a's again
        opt.wait()
        restarted = time.monotonic()
        resumed = system.optimizer(params, "resume:=true", name="optimizer_resumed")
        system.wait_for(resumed, "| evaluators 1 |")
        # the resumed optimizer reopened lane_a's lane on its heartbeat (lane_a calls it):
        # without that, lane_a would wait out its 30 s call before it asked the run-wide pair
        # (the killed optimizer's lane stays in the graph until its lease ends, so the probe
        # cannot tell the old lane from the new one)
        assert time.monotonic() - restarted < 20.0, system.log(resumed)
    finally:
        system.stop_all()


def test_an_evaluator_that_never_answers_costs_one_lease_timeout_not_one_a_generation(
        tmp_path):
    """A peer heartbeats as a cartpole evaluator and never answers ~/evaluate. A
    post-evaluation chunk sent to it expires (3 s here) and goes to the real evaluator; after
    that it gets no chunk for ten lease timeouts while another evaluator is alive. Before, each
    of the 20 generations lost one chunk to it and waited 3 s."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**{**SHORT_RUN, "max_generations": 20}, run_id="mute")
    try:
        opt = system.optimizer(params)
        system.wait_for(opt, "no 'cartpole' evaluator is alive")
        mute = system.start_script(REPO / "tests/peers/mute_evaluator.py", name="mute")
        system.wait_for(mute, "mute evaluator heard")  # the optimizer counts it alive
        system.evaluator(0)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    assert "finished mute: 20 generations" in system.log(opt)
    unanswered = [line for line in system.log(opt).splitlines()
                  if "/mute_evaluator did not answer" in line]
    assert 1 <= len(unanswered) <= 2, unanswered


def test_a_flood_of_requests_and_ghost_heartbeats_neither_floods_the_log_nor_the_run(
        tmp_path, reference):
    """A peer asks for work as fast as it is answered, under one id, and sends heartbeats
    under hundreds of made-up ids while a run goes on: the excess requests are told to wait
    without touching the leases, the log says so a bounded number of times, and the run's
    results are the reference's."""
    system = System(tmp_path, isolated_ros_env())
    params = system.params(**{**RECORDED_RUN, "max_generations": 6}, run_id="flood")
    try:
        system.recorder()
        opt = system.optimizer(params)
        flooder = system.start_script(REPO / "tests/peers/flooder.py", "flood", "6",
                                      name="flooder")
        system.wait_for(opt, "/flooder")
        system.evaluator(0)
        assert system.finish(opt) == 0, system.log(opt)
        assert system.finish(flooder, timeout=60) == 0, system.log(flooder)
    finally:
        system.stop_all()
    stats = json.loads(system.log(flooder).strip().splitlines()[-1])
    assert stats["refused"] > 0 and stats["ghosts"] > 50, stats
    flooder_lines = [line for line in system.log(opt).splitlines() if "/flooder" in line]
    assert len(flooder_lines) <= 3, flooder_lines
    assert_same_run(read_run(system.runs / "flood/bag"), reference)


def test_late_evaluator_gets_work_through_ros2_run_paths(tmp_path, ros_env):
    """No evaluator: the optimizer waits and says so; one started late finishes the run.
    Both are started through the lib/<pkg>/<exe> files that `ros2 run` resolves."""
    import subprocess
    import sys

    prefix = os.path.dirname(os.path.dirname(sys.executable))
    params = params_file(tmp_path / "p.yaml", **{**SHORT_RUN, "max_generations": 2},
                         run_id="late", runs_dir=str(tmp_path / "runs"))
    with open(tmp_path / "optimizer.log", "w") as log:
        opt = subprocess.Popen([f"{prefix}/lib/es_optimizer/optimizer", "--ros-args",
                                "--params-file", str(params)], env=ros_env, cwd=REPO,
                               stdout=log, stderr=subprocess.STDOUT)
    evaluator = None
    try:
        deadline = time.monotonic() + 60
        while "waiting for evaluators" not in (tmp_path / "optimizer.log").read_text():
            assert time.monotonic() < deadline and opt.poll() is None
            time.sleep(0.1)
        evaluator = subprocess.Popen([f"{prefix}/lib/es_evaluators/cartpole_evaluator"],
                                     env=ros_env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        assert opt.wait(timeout=120) == 0
    finally:
        for proc in (opt, evaluator):
            if proc is not None and proc.poll() is None:
                proc.kill()
    text = (tmp_path / "optimizer.log").read_text()
    assert "no 'cartpole' evaluator is alive" in text
    assert "finished late: 2 generations" in text


def test_rejections_are_logged_with_reasons(tmp_path, ros_env):
    system = System(tmp_path, ros_env)
    params = system.params(**{**SHORT_RUN, "max_generations": 1}, run_id="reject")
    try:
        opt = system.optimizer(params)
        bad = system.start_script(REPO / "tests/peers/misbehaving_evaluator.py", name="bad")
        system.wait_for(bad, '"case": "duplicate"')
        system.evaluator(0)
        assert system.finish(bad) == 0, system.log(bad)
        assert system.finish(opt) == 0, system.log(opt)
    finally:
        system.stop_all()
    replies = {json.loads(line)["case"]: json.loads(line)
               for line in system.log(bad).splitlines() if line.startswith('{"case"')}
    expected = {
        "wrong_run": "run id 'someone-else' is not this run ('reject')",
        "wrong_generation": "generation 7 is not the one being evaluated (0)",
        "wrong_count": "wrong candidate count: 1 fitness values for 2 candidate ids",
        "nan": "non-finite fitness or episode returns for candidates [0, 1]",
        "forged_lease": "was not granted in generation 0",
        "not_the_holder": "was granted to /misbehaving_evaluator, not to /someone_else",
        "foreign_ids": "are not those of lease",
        "fake_steps": "outside 1..",
        "duplicate": "duplicate: every candidate already has a result",
        "evaluate_wrong_length": "wrong genome length: got 3, expected 165",
    }
    for case, reason in expected.items():
        assert not replies[case]["accepted"], case
        assert reason in replies[case]["reason"], (case, replies[case])
    assert replies["good"]["accepted"], replies["good"]
    assert replies["resent_request"]["accepted"], replies["resent_request"]  # the same lease
    log = system.log(opt)
    for case, reason in expected.items():
        if case != "evaluate_wrong_length":
            assert reason in log, (case, log)


def test_bad_params_stop_the_optimizer_clearly(tmp_path, ros_env):
    system = System(tmp_path, ros_env)
    unknown = params_file(tmp_path / "u.yaml", **SHORT_RUN, popsiz=4)
    badtask = params_file(tmp_path / "t.yaml", **{**SHORT_RUN, "task": "cartpole/Nope"})
    try:
        a = system.optimizer(unknown, name="unknown")
        b = system.optimizer(badtask, name="badtask")
        assert system.finish(a) == 2 and system.finish(b) == 2
    finally:
        system.stop_all()
    assert "unknown parameter(s) 'popsiz' for node 'optimizer'; valid parameters:" in \
        system.log(a)
    assert "unknown task 'cartpole/Nope'; valid tasks: " in system.log(b)
    assert "cartpole/LongDoublePole" in system.log(b)


def test_the_single_threaded_executor_gives_the_same_run(tmp_path, reference):
    """ES_EXECUTOR=single (rclpy's SingleThreadedExecutor in every node, the fallback of the
    default EventsExecutor) changes how the nodes wait, not what they compute."""
    env = {**isolated_ros_env(), "ES_EXECUTOR": "single"}
    assert_same_run(read_run(run_short(tmp_path, env, "single", evaluators=2)), reference)


def test_an_unknown_executor_stops_every_node_clearly(tmp_path, ros_env):
    system = System(tmp_path, {**ros_env, "ES_EXECUTOR": "multi"})
    try:
        opt = system.optimizer(params_file(tmp_path / "p.yaml", **SHORT_RUN))
        evaluator = system.evaluator(0)
        assert system.finish(opt) == 2 and system.finish(evaluator) == 2
    finally:
        system.stop_all()
    for proc in (opt, evaluator):
        assert "ES_EXECUTOR='multi' is not an executor: expected one of events, single" in \
            system.log(proc), system.log(proc)


def test_evaluator_of_another_family_is_told_why(tmp_path, ros_env):
    system = System(tmp_path, ros_env)
    params = system.params(**{**SHORT_RUN, "max_generations": 1}, run_id="family")
    try:
        system.optimizer(params)
        swarm = system.start("es_evaluators.swarm_evaluator", name="swarm")
        system.wait_for(swarm, "cannot serve run family: run family needs a 'cartpole' "
                        "evaluator for task cartpole/LongDoublePole")
    finally:
        system.stop_all()


@pytest.mark.parametrize("here", [False, True], ids=["evaluators", "evaluate_in_process"])
@pytest.mark.parametrize("extra", [
    {"task": "mujoco/HalfCheetah", "popsize": 6, "episodes": 1, "max_steps": 40,
     "post_eval_episodes": 3, "max_generations": 3, "obs_sample_probability": 1.0},
    {"max_generations": 3},  # the double pole: its centre evaluated after the update
], ids=["mujoco", "double_pole"])
def test_nodes_reproduce_the_in_process_run(tmp_path, extra, here):
    """Action noise, the normaliser fed by the post-evaluations too, seeded candidates and each
    candidate's own episodes (the authors' protocol on MuJoCo; here every post-evaluation
    episode is sampled, split over the two evaluators), and the centre evaluated after the
    update before the champion's post-evaluation (theirs on the double pole), cross the wire
    without losing a bit: two evaluators give exactly the numbers of the same run done in one
    process, and so does the optimizer node evaluating in its own process."""
    import es_tasks
    from es_optimizer.run.config import PARAMETERS, resolve
    from es_optimizer.run.local import evolve_locally

    if here:
        extra = {**extra, "evaluate_in_process": True}
    run = read_run(run_short(tmp_path, isolated_ros_env(), "local", evaluators=0 if here else 2,
                             **extra))
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update(yaml.safe_load(yaml.safe_dump({**SHORT_RUN, **extra})))
    task = es_tasks.make(values["task"])
    config = resolve(values, task)
    assert run.parameters["protocol"] == "paper"
    assert config.centre_after_update == (extra.get("task") is None)
    assert config.post_eval_feeds_normaliser
    local = evolve_locally(config, task, 3)
    assert run.generations == [0, 1, 2]
    for g in local:
        np.testing.assert_array_equal(run.fitness[g.generation], g.fitness)
        np.testing.assert_array_equal(run.centres[g.generation], g.centre)
    assert [r.post_eval_fitness for r in run.rows] == [g.post_eval_fitness for g in local]
    np.testing.assert_array_equal([r.centre_fitness for r in run.rows],
                                  [g.row.centre_fitness for g in local])
    assert [r.steps_used for r in run.rows] == [g.row.steps_used for g in local]
