"""What the recorder does with each serialized message, free of ROS so it reads as one story.

- The run is fixed by the first optimizer message (Generation, GenerationStats or Policy), or
  by the ``run_id`` the recorder was given. Heartbeats never fix it: an idle evaluator still
  reports the run it last worked for. Heartbeats that arrive before the run is known wait in a
  bounded buffer. Messages of any other run are logged once per run and topic and dropped.
- The bag is ``<runs_dir>/<run_id>/bag`` (a :class:`PieceBag`); an existing one is appended
  to, which is what a resumed run needs.
- Each Generation written and each generation completed on disk is acknowledged
  (:attr:`Recording.last_generation`, :attr:`Recording.completed`, which the node publishes
  on the run's ``recorded`` topic): the optimizer holds its first generation open until the
  Generation is written (a later one replaces the latched sample, and this recorder may have
  joined after another run's recorder satisfied a mere subscriber count), and keeps each
  generation's messages until they are on disk (``completed``: every generation up to it),
  to re-send them to a recorder that missed them (one restarted, or a resumed run). What it
  re-sends for generations the bag already holds is dropped as a duplicate.
- The GenerationStats message of generation g completes g, and then the open piece is
  finalised, so SIGKILL loses nothing of a completed generation. /es/best travels on another
  topic, so the optimizer's Policy of generation g (published, when the post-evaluated best
  improved, before the stats) may still arrive just after the stats. The piece therefore
  stays open after stats g only while that Policy is expected and missing: until it arrives,
  or ``settle_s`` at most. Messages of generation g+1 received meanwhile join that piece. (A
  later Generation cannot end the wait: rclpy's executor serves ready subscriptions in their
  creation order, not in arrival order, so Generation g+1 may be taken before Policy g.)
- A piece is finalised at most once every ``piece_interval_s`` (unless the run's result
  arrives, which is written at once): a complete generation that comes sooner waits in the
  open piece, with the ones after it, until the interval has passed (:meth:`Recording.poll`).
  Finalising a piece (closing its storage file, rewriting the bag's metadata, fsyncs) cost the
  recorder more CPU than the optimizer's whole cycle where generations are short (the double
  pole: ten a second, docs/speed.md); a generation not yet acknowledged stays in the
  optimizer's outbox and is re-sent after a crash, so nothing is lost by waiting.
"""

from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos

from .pieces import Log, PieceBag, SilentLog, TopicSpec
from .reader import read_run
from .topics import BEST, FINAL, GENERATION, MSGTYPES, STATS, STATUS
from .typestore import decode_cdr, es_typestore, peek_run_id

#: run ids become directory names; anything else is refused.
RUN_ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
BUFFER = 1000


class Recording:
    """Routes serialized es messages of one run into its crash-safe bag."""

    def __init__(
        self,
        runs_dir: Path | str,
        *,
        storage: str = "mcap",
        run_id: str = "",
        settle_s: float = 0.5,
        piece_interval_s: float = 0.0,
        qos: Mapping[str, Sequence[Qos]] | None = None,
        compact_fanout: int = 32,
        log: Log | None = None,
    ) -> None:
        if run_id and not RUN_ID_RE.fullmatch(run_id):
            raise ValueError(f"run_id {run_id!r} cannot name a directory")
        self.runs_dir = Path(runs_dir)
        self.storage = storage
        self.settle_ns = int(settle_s * 1e9)
        self.piece_interval_ns = int(piece_interval_s * 1e9)
        self._last_piece_ns: int | None = None  # when the last piece was finalised
        self._due = False  # the open piece completes a generation and waits for the interval
        self.qos = {topic: tuple((qos or {}).get(topic, ())) for topic in MSGTYPES}
        self.fanout = compact_fanout
        self.log: Log = log or SilentLog()
        self.store = es_typestore()
        self.run_id: str | None = run_id or None
        self.bag: PieceBag | None = None
        self.generations_completed = 0
        self.last_generation: int | None = None  # the latest Generation of the run written
        self.completed = -1  # generations 0..completed are all on disk
        self.duplicates = 0  # messages of generations the bag already holds, not written again
        self._on_disk: set[int] = set()  # generations whose stats are on disk
        self._best_written: set[int] = set()  # generations whose Policy is written
        self._stats_in_piece: list[int] = []
        self._centres: set[int] = set()  # generations whose Generation is written this session
        self.ignored = 0
        self._early: deque[tuple[str, bytes, int, Any]] = deque(maxlen=BUFFER)
        # whether a message of the run itself came this session: until then heartbeats wait in
        # _early, so that a recorder whose optimizer never starts (a refused resume) leaves
        # the bag as it was
        self._run_heard = False
        self._warned: set[tuple[str, str]] = set()
        self._pending: int | None = None  # generation whose piece waits for its Policy
        self._deadline = 0
        self._best_in_piece: set[int] = set()
        self._last_post_best: float | None = None
        if self.run_id:
            self._open_bag()

    @property
    def bag_path(self) -> Path | None:
        return self.runs_dir / self.run_id / "bag" if self.run_id else None

    # --- input ----------------------------------------------------------------------------
    def feed(self, topic: str, raw: bytes, t_ns: int) -> None:
        """Take one serialized message received at ``t_ns`` (ns since the epoch)."""
        msgtype = MSGTYPES[topic]
        if self.run_id is not None and topic != STATUS:
            other = peek_run_id(raw)  # another run's message: dropped without decoding it
            if other is not None and other != self.run_id:
                self._ignore(topic, other)
                return
        try:
            data, msg = decode_cdr(self.store, raw, msgtype)
        except Exception as err:  # a malformed message must not stop the recording
            self.log.warning(f"dropped an undecodable message on {topic}: {err}")
            return
        if topic == STATUS:
            if not self._run_heard:  # heartbeats alone never touch a bag
                self._early.append((topic, data, t_ns, msg))
            elif msg.run_id in ("", self.run_id):
                self._record(topic, data, t_ns, msg)
            else:
                self._ignore(topic, msg.run_id)
            return
        if self.run_id is None:
            if not RUN_ID_RE.fullmatch(msg.run_id):
                self._ignore(topic, msg.run_id)
                return
            self.run_id = msg.run_id
            self._open_bag()
        if msg.run_id != self.run_id:
            self._ignore(topic, msg.run_id)
            return
        if not self._run_heard:
            self._run_heard = True
            while self._early:
                early = self._early.popleft()
                if early[3].run_id in ("", self.run_id):
                    self._record(*early)
                else:
                    self._ignore(early[0], early[3].run_id)
        self._record(topic, data, t_ns, msg)

    def poll(self, t_ns: int) -> None:
        """Finalise a piece whose settle time or piece interval has passed (call this
        regularly)."""
        if self._pending is not None and t_ns >= self._deadline:
            self._ready(t_ns)
        elif self._due and not self._too_soon(t_ns):
            self._finish(t_ns)

    def flush(self, t_ns: int) -> None:
        """Finalise the open piece now, whatever the piece interval: at a run's end its last
        generations are on disk (and acknowledged) without waiting the interval out."""
        if self.bag is not None:
            self._finish(t_ns)

    def close(self) -> None:
        """Finalise the open piece: everything received so far becomes readable."""
        if self.bag is not None:
            self.bag.close()
            self.log.info(
                f"closed {self.bag.path}: {self.generations_completed} generations completed "
                f"this session, {self.bag.message_count} messages in {len(self.bag.files)} files"
            )
        if self._early:
            self.log.warning(f"no run started; {len(self._early)} heartbeats not recorded")

    # --- internals ------------------------------------------------------------------------
    def _open_bag(self) -> None:
        path = self.bag_path
        assert path is not None
        existed = (path / "metadata.yaml").exists()
        self.bag = PieceBag(
            path,
            self.storage,
            typestore=self.store,
            topics=[TopicSpec(t, MSGTYPES[t], self.qos[t]) for t in MSGTYPES],
            compact_fanout=self.fanout,
            custom_data={"es_ros2.run_id": self.run_id or ""},
            log=self.log,
        )
        done = self.bag.topic_counts.get(STATS, 0)
        if existed and done:
            self._on_disk, self._best_written = self._completed_on_disk(path)
            self._advance_completed()
        verb = f"appending to ({done} stats messages there)" if existed else "recording to"
        self.log.info(f"run {self.run_id}: {verb} {path} ({self.bag.storage})")

    def _completed_on_disk(self, path: Path) -> tuple[set[int], set[int]]:
        run = read_run(path, arrays=False)
        return set(run.generations), {g for g, _ in run.best_history}

    def _advance_completed(self) -> None:
        while self.completed + 1 in self._on_disk:
            self.completed += 1

    def _ignore(self, topic: str, run_id: str) -> None:
        self.ignored += 1
        if (topic, run_id) not in self._warned:
            self._warned.add((topic, run_id))
            self.log.warning(
                f"ignoring {topic} messages of run {run_id!r} (recording run {self.run_id!r})"
            )

    def _record(self, topic: str, data: bytes, t_ns: int, msg: Any) -> None:
        assert self.bag is not None
        g = int(getattr(msg, "generation", -1))
        if (g in self._on_disk and topic in (GENERATION, STATS)) or (
                topic == GENERATION and g in self._centres) or (
                topic == STATS and g in self._stats_in_piece) or (
                topic == BEST and g in self._best_written):
            self.duplicates += 1  # re-sent by the optimizer for a recorder that missed it
            if topic == GENERATION:  # the bag holds it: acknowledged as written (a run resumed
                # from a checkpoint older than its bag waits for this on its first generation)
                self.last_generation = max(g, -1 if self.last_generation is None
                                           else self.last_generation)
            return
        self.bag.write(topic, t_ns, data)
        if topic == GENERATION:
            self.last_generation = int(msg.generation)
            self._centres.add(self.last_generation)
            if g in self._stats_in_piece and self._pending is None:
                self._ready(t_ns)  # a re-sent Generation completes its generation
        elif topic == BEST:
            self._best_in_piece.add(msg.generation)
            self._best_written.add(int(msg.generation))
            if self._pending == msg.generation:
                self._ready(t_ns)
        elif topic == FINAL:  # the run's result: on disk at once
            self._finish(t_ns)
        elif topic == STATS:
            self.generations_completed += 1
            self._stats_in_piece.append(int(msg.generation))
            expect_best = self._improves(msg.post_eval_best)
            self._last_post_best = msg.post_eval_best
            if self.settle_ns <= 0 or not expect_best or msg.generation in self._best_in_piece:
                self._ready(t_ns)
            else:
                self._pending, self._deadline = msg.generation, t_ns + self.settle_ns

    def _too_soon(self, t_ns: int) -> bool:
        last = self._last_piece_ns
        return last is not None and t_ns - last < self.piece_interval_ns

    def _ready(self, t_ns: int) -> None:
        """The open piece may be finalised: now, or once the piece interval has passed."""
        if self._too_soon(t_ns):
            self._pending, self._due = None, True
        else:
            self._finish(t_ns)

    def _improves(self, post_eval_best: float) -> bool:
        """Whether the optimizer publishes a new best Policy with this generation's stats."""
        if not math.isfinite(post_eval_best):
            return False
        last = self._last_post_best
        return last is None or not math.isfinite(last) or post_eval_best != last

    def _finish(self, t_ns: int) -> None:
        assert self.bag is not None
        self.bag.finish_piece()
        self._last_piece_ns, self._due = t_ns, False
        # complete only with its Generation too: one missed (a lagging reader) keeps the
        # generation unconfirmed, so the optimizer re-sends it
        self._on_disk.update(g for g in self._stats_in_piece if g in self._centres)
        self._stats_in_piece = [g for g in self._stats_in_piece if g not in self._centres]
        self._advance_completed()
        self._pending = None
        self._best_in_piece.clear()
