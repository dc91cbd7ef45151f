"""What the optimizer published for the completed generations its recorder has not yet
confirmed on disk, kept in the run directory.

A run killed between publishing a generation's messages and the recorder writing them would
otherwise leave a hole in the bag: the DDS history dies with the process, and the resumed run
goes on from its checkpoint without publishing that generation again. So before each
checkpoint the generations up to it that the recorder has not confirmed go into one file, a
batch (so every checkpointed generation has an entry until the recorder confirms it), and a
batch is deleted when the recorder reports its last generation on disk. A checkpoint comes at
most once per ``checkpoint_interval_s``: the generations after the last one are only in memory
(:class:`~es_optimizer.ros.recorder_link.RecorderLink`), and a resumed run does them again.
Writes and deletions go through the run's :class:`~es_optimizer.storage.writes.Writes`, in
order with the checkpoint; reading waits for them.
"""

from __future__ import annotations

import functools
import pickle
from pathlib import Path

from es_optimizer.storage.writes import Writes, write_atomic

#: One generation's messages: (topic, serialized message) pairs in the order published.
Messages = list[tuple[str, bytes]]


class Outbox:
    """Batches of generations, each file named by the batch's last generation."""

    def __init__(self, path: Path, writes: Writes | None = None) -> None:
        self.path = path
        self.writes = writes if writes is not None else Writes()

    def _file(self, last: int) -> Path:
        return self.path / f"{last:09d}.pkl"

    def put(self, batch: dict[int, Messages]) -> None:
        """Keep ``batch`` (generation -> its messages), atomically, in one file."""
        if batch:
            self.writes.submit(functools.partial(write_atomic, self._file(max(batch)),
                                                 _pickled(batch)))

    def entries(self) -> dict[int, Messages]:
        """Every kept generation's messages, oldest first."""
        self.writes.flush()
        found: dict[int, Messages] = {}
        for path in self._batches():
            found.update(_load(path))
        return dict(sorted(found.items()))

    def generations(self) -> list[int]:
        return list(self.entries())

    def _batches(self) -> list[Path]:
        if not self.path.is_dir():
            return []
        return sorted(p for p in self.path.glob("*.pkl") if p.stem.isdigit())

    def drop_through(self, generation: int) -> None:
        """Forget the batches that end at ``generation`` or before (the recorder has them)."""
        self.writes.submit(functools.partial(self._drop_through, generation))

    def drop_from(self, generation: int) -> None:
        """Forget ``generation`` and later ones (not checkpointed: the run does them again)."""
        self.writes.submit(functools.partial(self._drop_from, generation))

    def _drop_through(self, generation: int) -> None:
        """Delete the batches ending at ``generation`` or before, and the temporary files a
        process killed mid-write left for them."""
        for path in self._files():
            last = _last_generation(path)
            if last is not None and last <= generation:
                path.unlink(missing_ok=True)

    def _drop_from(self, generation: int) -> None:
        """Delete the generations from ``generation`` on; a batch that also holds earlier ones
        keeps those."""
        for path in self._files():
            last = _last_generation(path)
            if last is None or last < generation:
                continue
            if path.suffix == ".pkl":
                earlier = {g: m for g, m in _load(path).items() if g < generation}
                if earlier:
                    write_atomic(self._file(max(earlier)), _pickled(earlier))
            path.unlink(missing_ok=True)

    def _files(self) -> list[Path]:
        return list(self.path.iterdir()) if self.path.is_dir() else []


def _pickled(batch: dict[int, Messages]) -> bytes:
    return pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL)


def _last_generation(path: Path) -> int | None:
    """The last generation of a batch file, or of the temporary file a killed write left for
    it (``000000012.pkl.tmp``); None for any other file."""
    stem = path.name.split(".", 1)[0]
    return int(stem) if stem.isdigit() else None


def _load(path: Path) -> dict[int, Messages]:
    """A batch file's generations; a file of one generation's message list (the format before
    batches) is that generation's."""
    with open(path, "rb") as src:
        content = pickle.load(src)
    return content if isinstance(content, dict) else {int(path.stem): content}
