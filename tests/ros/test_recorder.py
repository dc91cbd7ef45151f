"""The recorder node over real DDS: a peer process publishes a synthetic run on the es topics
(tests/peers/recorder_peer.py), the recorder process writes it, the test reads the bag back."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import recorder_peer as peer
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from conftest import REPO, finish, python_process
from es_optimizer.bag.pieces import load_metadata
from es_optimizer.bag.reader import read_run
from es_optimizer.bag.recording import BEST, GENERATION, STATS, STATUS
from es_optimizer.bag.typestore import es_typestore

N, LAM = 50, 8  # the peer's defaults


def start_recorder(runs: Path, env: dict[str, str], *params: str):
    args = ["-m", "es_optimizer.recorder_node", "--ros-args", "-p", f"runs_dir:={runs}"]
    for param in params:
        args += ["-p", param]
    return python_process(args, env)


def run_peer(env: dict[str, str], *args: str, timeout: float = 60.0) -> str:
    peer_script = str(REPO / "tests/peers/recorder_peer.py")
    rc, out = finish(python_process([peer_script, *args], env), timeout)
    assert rc == 0, out
    return out


def stop(proc, signum=signal.SIGINT) -> tuple[int, str]:
    proc.send_signal(signum)
    return finish(proc, 30.0)


def assert_generations(run, generations) -> None:
    assert run.generations == list(generations)
    for g in generations:
        np.testing.assert_array_equal(run.centres[g], peer.centre(g, N))
        np.testing.assert_array_equal(run.fitness[g], peer.fitness(g, LAM))
        row = run.rows[run.generations.index(g)]
        assert row.steps_used == (g + 1) * peer.STEPS_PER_GENERATION
        assert row.post_eval_best == peer.post_eval_best(g)


def test_sigint_leaves_every_message_and_foreign_runs_out(tmp_path, ros_env):
    recorder = start_recorder(tmp_path, ros_env, "compact_fanout:=3")
    run_peer(ros_env, "--run-id", "runA", "--generations", "7", "--foreign", "runB", "--trailing")
    rc, log = stop(recorder)
    assert rc == 0, log
    assert "ignoring /es/stats messages of run 'runB'" in log

    bag = tmp_path / "runA/bag"
    run = read_run(bag)
    assert run.run_id == "runA" and run.storage == "mcap" and run.ignored == 0
    assert_generations(run, range(7))
    assert run.incomplete == [7], "the Generation after the last stats is kept on SIGINT"
    np.testing.assert_array_equal(run.centres[7], peer.centre(7, N))
    assert run.parameters["task"] == peer.TASK and run.parameters["popsize"] == LAM
    assert run.best_history == [(g, peer.post_eval(g)) for g in (0, 2, 4, 6)]
    np.testing.assert_array_equal(run.best.genome, peer.genome(6, N))
    assert [(e.evaluator_id, e.hostname, e.pid) for e in run.evaluators] == [
        (name, host, pid) for name, host, pid in peer.EVALUATORS
    ]
    assert run.evaluators[0].candidates_done == 7 * LAM // 2
    assert run.topic_counts == {GENERATION: 8, STATS: 7, BEST: 4, STATUS: 1 + 2 * 7}

    listed = load_metadata(bag)["relative_file_paths"]
    assert len(listed) < 7, "pieces were compacted"
    assert sorted(p.name for p in bag.iterdir()) == sorted([*listed, "metadata.yaml"])
    with Reader(bag) as reader:  # the plain rosbag2 reader agrees with the metadata
        assert sum(1 for _ in reader.messages()) == reader.message_count == 8 + 7 + 4 + 15
    for name in listed:  # each file is a complete mcap for the mcap library as well
        with (bag / name).open("rb") as stream:
            assert sum(1 for _ in make_reader(stream).iter_messages()) > 0


def wait_for_stats(bag: Path, count: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        meta = load_metadata(bag) if (bag / "metadata.yaml").exists() else None
        counts = {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in (meta or {}).get("topics_with_message_count", [])
        }
        if counts.get(STATS, 0) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"{bag} did not reach {count} completed generations")


def test_sigkill_keeps_completed_generations_and_a_resume_appends(tmp_path, ros_env):
    bag = tmp_path / "runK/bag"
    recorder = start_recorder(tmp_path, ros_env)
    args = ["--run-id", "runK", "--generations", "40", "--period", "0.1", "--hold", "0"]
    publisher = python_process([str(REPO / "tests/peers/recorder_peer.py"), *args], ros_env)
    wait_for_stats(bag, 3)
    recorder.kill()
    finish(recorder)
    publisher.kill()
    finish(publisher)

    run = read_run(bag)
    done = len(run.generations)
    assert done >= 3
    assert_generations(run, range(done))

    recorder = start_recorder(tmp_path, ros_env)
    run_peer(ros_env, "--run-id", "runK", "--start", str(done), "--generations", "3")
    rc, log = stop(recorder)
    assert rc == 0, log
    assert "appending to" in log
    assert_generations(read_run(bag), range(done + 3))
    assert not (bag / ".open").exists(), "the killed session's open piece was repaired"


def test_sqlite3_storage_a_given_run_id_and_a_late_policy(tmp_path, ros_env):
    recorder = start_recorder(tmp_path, ros_env, "storage:=sqlite3", "run_id:=runS")
    run_peer(ros_env, "--run-id", "other", "--generations", "1", "--hold", "0")
    run_peer(ros_env, "--run-id", "runS", "--generations", "4", "--best-after-stats")
    rc, log = stop(recorder, signal.SIGTERM)
    assert rc == 0, log
    assert "ignoring /es/generation messages of run 'other'" in log

    bag = tmp_path / "runS/bag"
    assert not (tmp_path / "other").exists()
    meta = load_metadata(bag)
    assert meta["storage_identifier"] == "sqlite3"
    assert all(name.endswith(".db3") for name in meta["relative_file_paths"])
    run = read_run(bag)
    assert run.storage == "sqlite3"
    assert_generations(run, range(4))
    assert run.best_history == [(0, 0.0), (2, 2.0)]
    store = es_typestore()
    for name in meta["relative_file_paths"]:  # a Policy after its stats still joins its piece
        found: dict[str, set[int]] = {STATS: set(), BEST: set()}
        with Reader(bag / name) as reader:
            for c, _, raw in reader.messages():
                if c.topic in found:
                    found[c.topic].add(store.deserialize_cdr(raw, c.msgtype).generation)
        assert found[BEST] <= found[STATS], (name, found)


def test_a_bad_storage_parameter_stops_the_recorder(tmp_path, ros_env):
    rc, out = finish(start_recorder(tmp_path, ros_env, "storage:=rosbag1"), 30.0)
    assert rc == 2 and "parameter 'storage' must be one of mcap, sqlite3" in out
    rc, out = finish(start_recorder(tmp_path, ros_env, "storag:=mcap"), 30.0)
    assert rc == 2 and "unknown parameter(s) 'storag'" in out
