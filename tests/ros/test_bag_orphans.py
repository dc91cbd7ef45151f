"""A recorder killed at a bad moment leaves no finished piece out of ``metadata.yaml``: on
reopen the bag adopts every complete orphan piece and discards the rest, so that the metadata
lists exactly the storage files in the directory.

The bad moments: inside rosbags' ``Writer.close()`` after the storage file was finalised but
before the piece's ``metadata.yaml`` was written (a real SIGKILL there, and the same state
built by hand for sqlite3), and a finished file in the bag directory whose listing was lost.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import recorder_peer as peer
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from test_recorder_bag import LAM, Clock, N, assert_generations, feed_generation

from conftest import REPO
from es_optimizer.bag.pieces import PieceBag, load_metadata
from es_optimizer.bag.reader import read_run
from es_optimizer.bag.recording import GENERATION, MSGTYPES, STATS, Recording
from es_optimizer.bag.typestore import trim_cdr

EXT = {"mcap": ".mcap", "sqlite3": ".db3"}
PLUGIN = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


def _bag_of(tmp_path: Path, generations: int, storage: str = "mcap") -> tuple[Path, Clock, object]:
    clock = Clock()
    rec = Recording(tmp_path, run_id="r1", storage=storage)
    for g in range(generations):
        feed_generation(rec, clock, g)
    rec.close()
    return tmp_path / "r1/bag", clock, rec.store


def _write_piece(folder: Path, store, clock: Clock, g: int, storage: str = "mcap") -> None:
    """A finished piece of generation ``g`` (Generation + GenerationStats) at ``folder``."""
    with Writer(folder, version=9, storage_plugin=PLUGIN[storage]) as writer:
        for topic, msg in ((GENERATION, peer.make_generation("r1", g, N, LAM)),
                           (STATS, peer.make_stats("r1", g, N, LAM))):
            conn = writer.add_connection(topic, MSGTYPES[topic], typestore=store)
            writer.write(conn, clock(), trim_cdr(store, serialize_message(msg), MSGTYPES[topic]))


def _assert_directory_agrees(bag: Path) -> None:
    listed = load_metadata(bag)["relative_file_paths"]
    stored = sorted(p.name for p in bag.iterdir() if p.is_file() and p.name != "metadata.yaml")
    assert stored == sorted(listed)
    assert not (bag / ".open").exists() or not any((bag / ".open").iterdir())


KILLED_IN_CLOSE = """
import os, pathlib, signal, sys
from es_optimizer.bag.pieces import PieceBag, TopicSpec
from es_optimizer.bag.typestore import es_typestore

real_replace = pathlib.Path.replace

def replace(self, target):  # rosbags: metadata.yaml.tmp -> metadata.yaml, after the storage
    if pathlib.Path(target).name == "metadata.yaml" and ".open" in str(target):
        os.kill(os.getpid(), signal.SIGKILL)
    return real_replace(self, target)

pathlib.Path.replace = replace
bag = PieceBag(sys.argv[1], typestore=es_typestore(),
               topics=[TopicSpec("/es/generation", "es_interfaces/msg/Generation"),
                       TopicSpec("/es/stats", "es_interfaces/msg/GenerationStats")])
bag.write("/es/generation", int(sys.argv[4]), bytes.fromhex(sys.argv[2]))
bag.write("/es/stats", int(sys.argv[4]) + 1, bytes.fromhex(sys.argv[3]))
bag.finish_piece()
"""


def test_a_recorder_killed_inside_close_keeps_its_finished_piece(tmp_path):
    """Before: the complete piece went to .torn/ and generation 3 was missing from the bag."""
    bag, clock, store = _bag_of(tmp_path, 3)
    gen = trim_cdr(store, serialize_message(peer.make_generation("r1", 3, N, LAM)), MSGTYPES[
        GENERATION])
    stats = trim_cdr(store, serialize_message(peer.make_stats("r1", 3, N, LAM)), MSGTYPES[STATS])
    proc = subprocess.run([sys.executable, "-c", KILLED_IN_CLOSE, str(bag), gen.hex(),
                           stats.hex(), str(clock())], cwd=REPO)
    assert proc.returncode == -signal.SIGKILL
    (piece,) = (bag / ".open").iterdir()
    assert (piece / f"{piece.name}.mcap").exists() and not (piece / "metadata.yaml").exists()

    PieceBag(bag, typestore=store, topics=[])
    assert f"{piece.name}.mcap" in load_metadata(bag)["relative_file_paths"]
    assert not (bag / ".torn").exists()
    _assert_directory_agrees(bag)
    assert_generations(read_run(bag), range(4))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_closed_piece_without_its_metadata_yaml_is_adopted(tmp_path, storage):
    bag, clock, store = _bag_of(tmp_path, 2, storage)
    folder = bag / ".open/bag_000040"
    _write_piece(folder, store, clock, 2, storage)
    (folder / "metadata.yaml").unlink()  # the state a SIGKILL inside Writer.close() leaves

    again = PieceBag(bag, storage, typestore=store, topics=[])
    assert f"bag_000040{EXT[storage]}" in load_metadata(bag)["relative_file_paths"]
    assert again.topic_counts[STATS] == 3
    _assert_directory_agrees(bag)
    assert_generations(read_run(bag), range(3))


def test_an_unlisted_finished_file_newer_than_the_listed_ones_is_adopted(tmp_path):
    """Before: deleted as if it were a compaction's leftover."""
    bag, clock, store = _bag_of(tmp_path, 2)
    _write_piece(tmp_path / "scratch", store, clock, 2)
    shutil.move(tmp_path / "scratch/scratch.mcap", bag / "bag_000077.mcap")

    PieceBag(bag, typestore=store, topics=[])
    assert load_metadata(bag)["relative_file_paths"][-1] == "bag_000077.mcap"
    _assert_directory_agrees(bag)
    assert_generations(read_run(bag), range(3))


def test_stale_and_torn_orphans_are_discarded(tmp_path):
    clock = Clock()
    rec = Recording(tmp_path, run_id="r1", compact_fanout=2)
    for g in range(2):
        feed_generation(rec, clock, g)
    rec.close()
    bag = tmp_path / "r1/bag"
    listed = load_metadata(bag)["relative_file_paths"]
    assert listed == ["bag_000002_l1.mcap"]  # pieces 0 and 1, merged
    # a compaction source the merged file already holds, and a torn file newer than the rest
    shutil.copy(bag / listed[0], bag / "bag_000001.mcap")
    (bag / "bag_000090.mcap").write_bytes((bag / listed[0]).read_bytes()[:200])

    PieceBag(bag, typestore=rec.store, topics=[])
    assert load_metadata(bag)["relative_file_paths"] == listed
    _assert_directory_agrees(bag)
    assert_generations(read_run(bag), range(2))
