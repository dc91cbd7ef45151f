"""The recorder's bag without DDS: pieces and their compaction, repair of crash leftovers, and
the rule that decides where a generation's piece ends. The messages are serialized by rclpy
(rmw_fastrtps, padding included), as the recorder receives them."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
import recorder_peer as peer
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from conftest import REPO
from es_interfaces.msg import FinalTest
from es_optimizer.bag.pieces import PieceBag, load_metadata
from es_optimizer.bag.reader import read_run
from es_optimizer.bag.recording import BEST, GENERATION, MSGTYPES, STATS, STATUS, Recording
from es_optimizer.bag.topics import FINAL
from es_optimizer.bag.typestore import peek_run_id, trim_cdr

N, LAM = 20, 6
SECOND = 1_000_000_000


class Clock:
    def __init__(self) -> None:
        self.t = 1_700_000_000 * SECOND

    def __call__(self) -> int:
        self.t += 1_000_000
        return self.t


def feed(rec: Recording, clock: Clock, topic: str, msg, run_id: str = "r1") -> None:
    rec.feed(topic, serialize_message(msg), clock())


def feed_generation(rec: Recording, clock: Clock, g: int, run_id: str = "r1") -> None:
    feed(rec, clock, GENERATION, peer.make_generation(run_id, g, N, LAM))
    feed(rec, clock, STATUS, peer.make_status(run_id, 0, g, LAM))
    if g == 0 or peer.post_eval_best(g) != peer.post_eval_best(g - 1):
        feed(rec, clock, BEST, peer.make_policy(run_id, g, N))
    feed(rec, clock, STATS, peer.make_stats(run_id, g, N, LAM))


def assert_generations(run, generations) -> None:
    assert run.generations == list(generations)
    for g in generations:
        np.testing.assert_array_equal(run.centres[g], peer.centre(g, N))
        np.testing.assert_array_equal(run.fitness[g], peer.fitness(g, LAM))
        assert run.rows[g].post_eval_best == peer.post_eval_best(g)


def test_pieces_are_compacted_and_keep_their_order(tmp_path):
    clock = Clock()
    rec = Recording(tmp_path, run_id="r1", compact_fanout=3)
    for g in range(20):
        feed_generation(rec, clock, g)
        listed = load_metadata(tmp_path / "r1/bag")["relative_file_paths"]
        assert listed, "every completed generation is readable at once"
    rec.close()

    bag = tmp_path / "r1/bag"
    listed = load_metadata(bag)["relative_file_paths"]
    # 20 pieces in base 3: two files of 9, none of 3, two single pieces
    assert [name.rsplit("_l", 1)[-1][:1] if "_l" in name else "0" for name in listed] == list(
        "2200"
    )
    assert sorted(p.name for p in bag.iterdir()) == sorted([*listed, "metadata.yaml"])
    with Reader(bag) as reader:
        stamps = [t for _, t, _ in reader.messages()]
        assert reader.message_count == len(stamps) == 20 * 3 + 10  # Policy at even g
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert_generations(read_run(bag), range(20))


KILLED_WRITER = """
import os, signal, sys
from es_optimizer.bag.pieces import PieceBag, TopicSpec
from es_optimizer.bag.typestore import es_typestore
store = es_typestore()
bag = PieceBag(sys.argv[1], typestore=store,
               topics=[TopicSpec("/es/stats", "es_interfaces/msg/GenerationStats")])
bag.write("/es/stats", 1, bytes.fromhex(sys.argv[2]))
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_reopening_repairs_what_a_crash_left(tmp_path):
    clock = Clock()
    rec = Recording(tmp_path, run_id="r1")
    for g in range(3):
        feed_generation(rec, clock, g)
    rec.close()
    bag = tmp_path / "r1/bag"
    store = rec.store

    # a piece whose writer was SIGKILLed: no metadata, torn storage file
    raw = serialize_message(peer.make_stats("r1", 4, N, LAM)).hex()
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(bag), raw], cwd=REPO)
    assert proc.returncode == -signal.SIGKILL
    torn = list((bag / ".open").iterdir())
    assert len(torn) == 1 and not (torn[0] / "metadata.yaml").exists()
    # a piece finalised by its writer, killed before the bag listed it
    with Writer(bag / ".open/bag_000050", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for topic, msg in [
            (GENERATION, peer.make_generation("r1", 3, N, LAM)),
            (STATS, peer.make_stats("r1", 3, N, LAM)),
        ]:
            conn = w.add_connection(topic, MSGTYPES[topic], typestore=store)
            w.write(conn, clock(), trim_cdr(store, serialize_message(msg), MSGTYPES[topic]))
    # a compaction's output moved in just before the crash: not listed, so not part of the bag
    shutil.copy(bag / load_metadata(bag)["relative_file_paths"][0], bag / "bag_000099_l1.mcap")

    bag_again = PieceBag(bag, typestore=store, topics=[])
    assert "bag_000050.mcap" in load_metadata(bag)["relative_file_paths"]
    assert not (bag / "bag_000099_l1.mcap").exists()
    assert not (bag / ".open").exists() or not any((bag / ".open").iterdir())
    assert [p.name.split("-")[0] for p in (bag / ".torn").iterdir()] == [torn[0].name]
    assert bag_again.topic_counts[STATS] == 4
    assert_generations(read_run(bag), range(4))


def test_a_piece_ends_with_its_generation_and_late_policy(tmp_path):
    clock = Clock()
    rec = Recording(tmp_path, run_id="r1", settle_s=10.0)

    def files() -> int:
        return len(rec.bag.files)

    def generation_and_stats(g: int) -> None:
        feed(rec, clock, GENERATION, peer.make_generation("r1", g, N, LAM))
        feed(rec, clock, STATS, peer.make_stats("r1", g, N, LAM))

    generation_and_stats(0)
    assert files() == 0, "generation 0 improved the best: its Policy is awaited"
    feed(rec, clock, BEST, peer.make_policy("r1", 0, N))
    assert files() == 1
    generation_and_stats(1)
    assert files() == 2, "no improvement at generation 1: nothing to wait for"
    generation_and_stats(2)
    feed(rec, clock, GENERATION, peer.make_generation("r1", 3, N, LAM))
    assert files() == 2, "the next Generation joins the piece that waits for Policy 2"
    feed(rec, clock, BEST, peer.make_policy("r1", 2, N))
    assert files() == 3
    feed(rec, clock, STATS, peer.make_stats("r1", 3, N, LAM))
    assert files() == 4
    generation_and_stats(4)
    rec.poll(clock.t + 9 * SECOND)
    assert files() == 4
    rec.poll(clock.t + 11 * SECOND)
    assert files() == 5, "settle_s bounds the wait"
    feed(rec, clock, STATUS, peer.make_status("r1", 0, 4, LAM))
    rec.close()
    assert files() == 6, "closing keeps the messages after the last stats"
    run = read_run(rec.bag_path)
    assert run.generations == [0, 1, 2, 3, 4] and run.best_history == [(0, 0.0), (2, 2.0)]


def test_foreign_and_unsafe_run_ids_are_ignored(tmp_path):
    clock = Clock()
    rec = Recording(tmp_path)
    feed(rec, clock, STATUS, peer.make_status("old-run", 0, 0, LAM))  # before the run: buffered
    feed(rec, clock, STATUS, peer.make_status("", 1, 0, LAM))
    feed(rec, clock, GENERATION, peer.make_generation("../escape", 0, N, LAM))
    assert rec.run_id is None and not any(tmp_path.iterdir())
    feed_generation(rec, clock, 0, run_id="r2")
    feed_generation(rec, clock, 1, run_id="other")
    rec.close()
    run = read_run(tmp_path / "r2")
    assert run.run_id == "r2" and run.generations == [0] and run.ignored == 0
    assert [e.evaluator_id for e in run.evaluators] == ["/eval_a", "/eval_b"]
    assert run.topic_counts == {GENERATION: 1, STATS: 1, BEST: 1, STATUS: 2}
    assert rec.ignored == 5 and sorted(os.listdir(tmp_path)) == ["r2"]


def test_the_run_id_of_every_optimizer_message_is_read_without_decoding_it():
    """The recorder drops another run's messages on the run id alone (a study's runs share
    the topics): it is read from the bytes after the stamp, as rmw_fastrtps serialized them."""
    for msg in (peer.make_generation("halfcheetah-snes-base-s3", 0, N, LAM),
                peer.make_stats("halfcheetah-snes-base-s3", 4, N, LAM),
                peer.make_policy("halfcheetah-snes-base-s3", 2, N),
                FinalTest(run_id="halfcheetah-snes-base-s3")):
        assert peek_run_id(serialize_message(msg)) == "halfcheetah-snes-base-s3"
    assert peek_run_id(serialize_message(peer.make_stats("", 4, N, LAM))) == ""
    assert peek_run_id(b"\x00\x01\x00\x00" + bytes(8) + (999).to_bytes(4, "little")) is None
    assert peek_run_id(b"\x00\x00\x00\x00" + bytes(40)) is None  # big-endian: decode it


def test_another_runs_message_is_dropped_before_it_is_decoded(tmp_path):
    """Its run id is enough: the rest of the message (cut off here) is never read."""
    clock = Clock()
    rec = Recording(tmp_path, run_id="r1")
    feed_generation(rec, clock, 0)
    foreign = serialize_message(peer.make_generation("r2", 0, N, LAM))
    rec.feed(GENERATION, foreign[:40], clock())
    assert rec.ignored == 1
    rec.close()
    assert read_run(tmp_path / "r1").generations == [0]


def test_storage_must_be_known(tmp_path):
    with pytest.raises(ValueError, match="storage"):
        PieceBag(tmp_path / "bag", "rosbag1", typestore=None, topics=[])


def test_heartbeats_alone_leave_an_existing_bag_as_it_was(tmp_path):
    """A recorder reopened for a run whose optimizer then refuses to start (es-evolve
    resume:=true with changed settings) hears only idle heartbeats: the run's bag must not
    change. Once a message of the run comes, the heartbeats before it are written too."""
    clock = Clock()
    first = Recording(tmp_path, run_id="r1")
    feed_generation(first, clock, 0)
    first.close()
    bag = tmp_path / "r1/bag"
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    reopened = Recording(tmp_path, run_id="r1")
    feed(reopened, clock, STATUS, peer.make_status("", 1, 0, LAM))
    reopened.close()
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    again = Recording(tmp_path, run_id="r1")
    feed(again, clock, STATUS, peer.make_status("", 1, 0, LAM))
    feed_generation(again, clock, 1)
    again.close()
    assert read_run(bag).topic_counts[STATUS] == 3  # one per generation, and the early one


def test_pieces_end_at_most_once_a_piece_interval_and_nothing_waits_longer(tmp_path):
    """With ``piece_interval_s`` a generation completed sooner than the interval after the last
    piece stays in the open piece (not yet acknowledged) until a later message or a poll past
    the interval finalises it; the run's result is written at once."""
    clock = Clock()  # 1 ms a message: a generation (3-4 messages) every ~4 ms
    rec = Recording(tmp_path, run_id="r1", piece_interval_s=0.05)
    bag = tmp_path / "r1/bag"
    feed_generation(rec, clock, 0)
    assert rec.completed == 0 and len(load_metadata(bag)["relative_file_paths"]) == 1
    for g in range(1, 5):  # within 50 ms of the first piece
        feed_generation(rec, clock, g)
    assert rec.completed == 0 and len(load_metadata(bag)["relative_file_paths"]) == 1
    rec.poll(clock.t + 10_000_000)  # 10 ms later: still too soon
    assert rec.completed == 0
    rec.poll(clock.t + 60_000_000)  # past the interval: the waiting generations land together
    assert rec.completed == 4 and len(load_metadata(bag)["relative_file_paths"]) == 2
    feed_generation(rec, clock, 5)
    assert rec.completed == 4
    rec.feed(FINAL, serialize_message(FinalTest(run_id="r1", generation=5)), clock())
    assert rec.completed == 5  # the result finalised its piece at once, with generation 5
    rec.close()
    assert_generations(read_run(bag), range(6))


def test_a_resumed_run_re_sending_what_the_bag_holds_is_acknowledged(tmp_path):
    """A run resumed from a checkpoint older than its bag (``checkpoint_interval_s``) publishes
    again generations the reopened bag already holds, and waits for its first one to be
    acknowledged: the duplicate must count as received, write nothing, and let the run go on."""
    clock = Clock()
    first = Recording(tmp_path, run_id="r1")
    for g in range(5):
        feed_generation(first, clock, g)
    first.close()
    reopened = Recording(tmp_path, run_id="r1")
    assert reopened.completed == 4 and reopened.last_generation is None
    feed(reopened, clock, GENERATION, peer.make_generation("r1", 2, N, LAM))  # checkpoint: 1
    assert reopened.last_generation == 2  # what the resumed optimizer waits for
    assert reopened.duplicates == 1
    for g in range(3, 7):
        feed_generation(reopened, clock, g)
    reopened.close()
    assert reopened.last_generation == 6 and reopened.completed == 6
    assert_generations(read_run(tmp_path / "r1/bag"), range(7))
