"""The run directory's durable writes, in order, on a thread of their own.

A generation ends with an outbox entry and a checkpoint, each a temporary file, an fsync and a
rename, and sometimes the best policy's two files, at the generation boundary, where no
evaluator has work. An fsync is cheap on a quiet local disk, but not on a busy machine and
far from it on network file systems (docs/speed.md). Nothing the evaluators need waits for
them:

- a generation whose checkpoint is not on disk when the process dies is done again on resume,
  with the same results (the run is deterministic, and the recorder drops the re-sent
  messages of a generation its bag already holds);
- what matters is the order: an outbox entry before the checkpoint it backs
  (:mod:`es_optimizer.storage.outbox`), a deletion after the entry it deletes, the arrays of the
  best policy before its YAML. One thread does every write first in, first out.

The data is serialised by the caller before the job is queued, or is a record never changed
once made (the best policy): the thread never reads state that the run goes on changing. A
failed write is raised to the caller at its next :meth:`Writes.submit` or
:meth:`Writes.flush`, and nothing queued after it is written (a checkpoint must not land
without the outbox entry queued before it).
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable
from pathlib import Path


def write_atomic(path: Path, data: bytes) -> None:
    """``path`` holds ``data`` or its previous content, whatever happens: a temporary file,
    fsync, rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as out:
        out.write(data)
        out.flush()
        os.fsync(out.fileno())
    os.replace(tmp, path)


class WriteError(RuntimeError):
    """A write of the run directory failed (disk full, directory gone, read-only)."""


class Writes:
    """Runs write jobs in submission order: on a background thread, or at once (``background``
    False: tests, tools and the in-process run, where nothing waits on a boundary)."""

    def __init__(self, background: bool = False) -> None:
        self.background = background
        self._jobs: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        if background:
            self._thread = threading.Thread(target=self._work, name="run-writes", daemon=True)
            self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            try:
                if job is None:
                    return
                self._run(job)
            finally:
                self._jobs.task_done()

    def _run(self, job: Callable[[], None]) -> None:
        if self._error is not None:
            return  # after a failure nothing is written
        try:
            job()
        except Exception as exc:  # kept for the caller
            self._error = WriteError(f"{type(exc).__name__}: {exc}")
            self._error.__cause__ = exc

    def _raise_failure(self) -> None:
        if self._error is not None:  # stays: every later submit and flush fails alike
            raise self._error

    def submit(self, job: Callable[[], None]) -> None:
        """Queue ``job`` (run it now without a background thread)."""
        self._raise_failure()
        if self._thread is None:
            self._run(job)
            self._raise_failure()
        else:
            self._jobs.put(job)

    def flush(self) -> None:
        """Wait until every job submitted so far is done; raise the first failure."""
        if self._thread is not None and self._thread.is_alive():
            self._jobs.join()
        self._raise_failure()

    def close(self, raise_failure: bool = True) -> None:
        """Finish the queued writes and stop the thread (the end of the run, SIGINT); a
        failure is raised unless ``raise_failure`` is False (closing after another error)."""
        if self._thread is not None and self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        if raise_failure:
            self._raise_failure()
