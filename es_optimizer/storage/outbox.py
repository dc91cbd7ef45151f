"""What the optimizer published for each completed generation and its recorder has not yet
confirmed on disk, kept in the run directory.

A run killed between publishing a generation's messages and the recorder writing them would
otherwise leave a hole in the bag: the DDS history dies with the process, and the resumed run
goes on from its checkpoint without publishing that generation again. An entry is written
before the generation's checkpoint (so every checkpointed generation has one until the
recorder confirms it) and deleted when the recorder reports the generation on disk. Writes
and deletions go through the run's :class:`~es_optimizer.storage.writes.Writes`, in order with
the checkpoint; reading waits for them.
"""

from __future__ import annotations

import functools
import pickle
from collections.abc import Callable
from pathlib import Path

from es_optimizer.storage.writes import Writes, write_atomic


class Outbox:
    """One file per generation: the serialized messages, in the order they were published."""

    def __init__(self, path: Path, writes: Writes | None = None) -> None:
        self.path = path
        self.writes = writes if writes is not None else Writes()

    def _file(self, generation: int) -> Path:
        return self.path / f"{generation:09d}.pkl"

    def put(self, generation: int, messages: list[tuple[str, bytes]]) -> None:
        """Keep ``messages`` ((topic, serialized message) pairs) of ``generation``, atomically."""
        data = pickle.dumps(messages, protocol=pickle.HIGHEST_PROTOCOL)
        self.writes.submit(functools.partial(write_atomic, self._file(generation), data))

    def generations(self) -> list[int]:
        self.writes.flush()
        return self._on_disk()

    def _on_disk(self) -> list[int]:
        if not self.path.is_dir():
            return []
        return sorted(int(p.stem) for p in self.path.glob("*.pkl"))

    def get(self, generation: int) -> list[tuple[str, bytes]]:
        self.writes.flush()
        with open(self._file(generation), "rb") as src:
            return pickle.load(src)

    def drop_through(self, generation: int) -> None:
        """Forget every generation up to ``generation`` (the recorder has them)."""
        self.writes.submit(functools.partial(self._drop, lambda g: g <= generation))

    def drop_from(self, generation: int) -> None:
        """Forget ``generation`` and later ones (not checkpointed: the run does them again)."""
        self.writes.submit(functools.partial(self._drop, lambda g: g >= generation))

    def _drop(self, which: Callable[[int], bool]) -> None:
        """Delete the entries of the generations ``which`` selects, and the temporary files a
        process killed mid-write left for them."""
        if not self.path.is_dir():
            return
        for path in self.path.iterdir():
            stem = path.name.split(".", 1)[0]
            if stem.isdigit() and which(int(stem)):
                path.unlink(missing_ok=True)
