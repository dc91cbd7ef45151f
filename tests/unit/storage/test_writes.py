"""The run directory's background writes (es_optimizer.storage.writes): order, failures,
draining."""

from __future__ import annotations

import pickle
import threading

import pytest

from es_optimizer.storage import checkpoint
from es_optimizer.storage.outbox import Outbox
from es_optimizer.storage.writes import WriteError, Writes, write_atomic


@pytest.fixture(params=[False, True], ids=["inline", "background"])
def writes(request):
    w = Writes(background=request.param)
    yield w
    w.close(raise_failure=False)


def test_jobs_run_in_submission_order_and_flush_waits_for_them(writes):
    done: list[int] = []
    gate = threading.Event()
    if writes.background:
        writes.submit(gate.wait)  # holds the thread until every job below is queued
    for i in range(50):
        writes.submit(lambda i=i: done.append(i))
    gate.set()
    writes.flush()
    assert done == list(range(50))


def test_a_failure_is_raised_at_the_next_call_and_nothing_after_it_is_written(tmp_path, writes):
    written: list[str] = []
    gate = threading.Event()
    if writes.background:
        writes.submit(gate.wait)
    writes.submit(lambda: written.append("before"))
    try:
        writes.submit(lambda: (tmp_path / "missing" / "x").write_text("no such directory"))
    except WriteError:
        assert not writes.background, "inline: the failure is the caller's at once"
    if writes.background:
        writes.submit(lambda: written.append("after"))  # queued behind the failure
        gate.set()
    with pytest.raises(WriteError, match="FileNotFoundError"):
        writes.flush()
    with pytest.raises(WriteError):  # it stays failed: no later checkpoint lands
        writes.submit(lambda: written.append("later"))
    writes.close(raise_failure=False)
    assert written == ["before"]


def test_close_finishes_the_queue(tmp_path):
    writes = Writes(background=True)
    gate = threading.Event()
    writes.submit(gate.wait)
    for g in range(5):
        writes.submit(lambda g=g: write_atomic(tmp_path / f"{g}.bin", bytes([g])))
    gate.set()
    writes.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{g}.bin" for g in range(5)]


def test_checkpoint_data_is_taken_when_queued_not_when_written(tmp_path):
    """The run goes on changing its state while a checkpoint waits for the thread."""
    from es_optimizer.storage.run_dir import RunDirectory

    writes = Writes(background=True)
    gate = threading.Event()
    writes.submit(gate.wait)
    run_dir = RunDirectory(tmp_path / "run", writes)
    state = {"generation": 3, "theta": [1.0, 2.0]}
    run_dir.checkpoint_state(state)
    state["theta"].append(99.0)  # what the next generation's tell would do in place
    gate.set()
    writes.close()
    assert checkpoint.load(run_dir.checkpoint_path) == {"generation": 3, "theta": [1.0, 2.0]}


def test_outbox_reads_see_the_queued_writes_and_deletions(tmp_path):
    writes = Writes(background=True)
    gate = threading.Event()
    writes.submit(gate.wait)
    outbox = Outbox(tmp_path / "outbox", writes)
    for g in range(4):
        outbox.put({g: [("/es/stats", pickle.dumps(g))]})
    outbox.drop_through(1)
    threading.Timer(0.05, gate.set).start()
    assert outbox.generations() == [2, 3]  # waits for the thread
    assert outbox.entries()[3] == [("/es/stats", pickle.dumps(3))]
    outbox.drop_from(3)
    assert outbox.generations() == [2]
    writes.close()


def test_a_batch_stays_until_its_last_generation_is_confirmed(tmp_path):
    """One file per checkpoint holds every generation up to it the recorder lacks: a
    confirmation inside the batch keeps it (its later generations are not on disk)."""
    outbox = Outbox(tmp_path / "outbox")
    outbox.put({g: [("/es/stats", bytes([g]))] for g in (4, 5, 6)})
    outbox.put({7: [("/es/stats", b"7")]})
    assert [p.name for p in sorted((tmp_path / "outbox").iterdir())] == [
        "000000006.pkl", "000000007.pkl"]
    outbox.drop_through(5)
    assert outbox.generations() == [4, 5, 6, 7]
    outbox.drop_through(6)
    assert outbox.generations() == [7]


def test_dropping_from_a_generation_keeps_the_earlier_ones_of_its_batch(tmp_path):
    outbox = Outbox(tmp_path / "outbox")
    outbox.put({g: [("/es/stats", bytes([g]))] for g in (2, 3, 4)})
    outbox.drop_from(4)
    assert outbox.entries() == {2: [("/es/stats", b"\x02")], 3: [("/es/stats", b"\x03")]}
    outbox.drop_from(0)
    assert outbox.entries() == {}


def test_an_outbox_of_one_file_per_generation_still_reads(tmp_path):
    """Run directories written before batches: a file per generation, its message list."""
    (tmp_path / "outbox").mkdir()
    (tmp_path / "outbox" / "000000012.pkl").write_bytes(pickle.dumps([("/es/stats", b"x")]))
    assert Outbox(tmp_path / "outbox").entries() == {12: [("/es/stats", b"x")]}


def test_outbox_deletions_take_the_temporaries_of_a_killed_write(tmp_path):
    outbox = Outbox(tmp_path / "outbox")
    outbox.put({8: []})
    (tmp_path / "outbox" / "000000009.pkl.tmp").write_bytes(b"torn")  # SIGKILL mid-write
    outbox.drop_through(9)
    assert list((tmp_path / "outbox").iterdir()) == []
