"""The optimizer's side of its recorder: wait for it, keep what it has not confirmed, re-send
after a crash (:mod:`es_optimizer.storage.outbox`).

Only runs started with ``wait_for_recorder`` (es-evolve, es-experiment: they start the
recorder, with the run id) or ``record_in_process`` use it; a run without a recorder keeps
nothing. With ``record_in_process`` the recorder is a :class:`Recording` in this process (a
run composed into one process: es-experiment ``--in-process``): each message the run publishes
is also handed to it, serialized as a recorder node would receive it, and its state is the
acknowledgement, so nothing of the run's bag crosses DDS and no other run's messages reach it
(on a study's shared topics a recorder node decodes every run's header to drop the others').
Its crash safety is the recorder's: the bag in finalised pieces, the outbox re-sent on resume.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from rclpy.node import Node
from rclpy.serialization import serialize_message

from es_interfaces.msg import RecorderAck
from es_optimizer.bag.topics import bag_topic
from es_optimizer.dispatch.generation import RunAborted
from es_optimizer.ros import names, spinning
from es_optimizer.ros.qos import LATCHED
from es_optimizer.storage.outbox import Messages, Outbox

if TYPE_CHECKING:
    from es_optimizer.bag.recording import Recording


class RecorderLink:
    """Acknowledgements of the run's recorder, and the outbox of unconfirmed generations."""

    def __init__(self, node: Node, run_id: str, outbox: Outbox, timeout_s: float,
                 spin: Callable[[float], None],
                 publishers: dict[str, tuple[Any, type]],
                 authentic: Callable[[Any], bool], local: Recording | None = None) -> None:
        """``publishers``: topic -> (publisher, message type) of the run's messages, which
        the link publishes (:meth:`publish`) and re-sends;
        ``authentic``: whether an acknowledgement is the recorder's (its signature);
        ``local``: the run's recording in this process, in place of a recorder node."""
        self.run_id, self.outbox, self.timeout_s = run_id, outbox, timeout_s
        self.publishers, self.authentic, self.local = publishers, authentic, local
        self.spin = spin if local is None else self._spin_recording(spin)
        self.log = node.get_logger()
        self.node = node
        self.generation: int | None = None  # latest Generation the recorder wrote
        self.completed = -1  # latest generation the recorder has on disk
        self.heard = False
        self._first: int | None = None  # the first generation this process publishes
        self._deadline: float | None = None
        self._sent: dict[int, Messages] = {}  # generation in progress -> its messages
        self._kept: dict[int, Messages] = {}  # completed, not confirmed by the recorder
        self._kept_on_disk = -1  # latest generation whose batch went to the outbox
        self._latest: tuple[str, bytes] | None = None  # the newest Generation published
        if local is None:
            node.create_subscription(RecorderAck, names.recorded_topic(run_id), self._on_ack,
                                     LATCHED)
        else:
            self._acknowledged_by_recording()

    def _on_ack(self, msg: RecorderAck) -> None:
        if msg.run_id != self.run_id or not self.authentic(msg):
            return
        self._acknowledged(int(msg.generation), int(msg.completed))

    def _acknowledged_by_recording(self) -> None:
        assert self.local is not None
        written = self.local.last_generation
        self._acknowledged(-1 if written is None else written, self.local.completed)

    def _spin_recording(self, spin: Callable[[float], None]) -> Callable[[float], None]:
        """``spin``, then the local recording's timers (a piece due once its interval has
        passed): what a recorder node does between its callbacks."""
        def spin_and_poll(seconds: float) -> None:
            spin(seconds)
            assert self.local is not None
            self.local.poll(time.time_ns())
            self._acknowledged_by_recording()
        return spin_and_poll

    def _acknowledged(self, generation: int, completed: int) -> None:
        """The recorder has written Generation ``generation`` and has every generation up to
        ``completed`` on disk."""
        # a recorder node (re)started during the run (a local recording never restarts: before
        # its first Generation of this process it reports -1 too)
        fresh = self.local is None and self.heard and generation < 0
        self.heard = True
        before = self.completed
        self.generation, self.completed = generation, completed
        for kept in [g for g in self._kept if g <= self.completed]:
            del self._kept[kept]
        if self.completed > before:
            self.outbox.drop_through(self.completed)
        if fresh:
            resent = self._resend()
            if resent:
                self.log.info(f"a recorder (re)joined run {self.run_id}: re-sent the {resent} "
                              f"completed generations its bag lacks")

    def _resend(self, on_disk: dict[int, Messages] | None = None) -> int:
        """Publish the kept generations the recorder lacks, oldest first, then the generation
        in progress again (the latched sample evaluators join on must be the current one);
        ``on_disk``: the outbox's entries, when the caller has just read them."""
        kept = {**(self.outbox.entries() if on_disk is None else on_disk), **self._kept}
        pending = [g for g in sorted(kept) if g > self.completed]
        for g in pending:
            for topic, data in kept[g]:
                self._publish(topic, data)
        if pending and self._latest is not None:
            self._publish(*self._latest)
        return len(pending)

    def _publish(self, topic: str, data: bytes) -> None:
        """Publish a serialized message as it is (rclpy's raw publish: subscribers receive
        the same message) and hand it to the local recording."""
        self.publishers[topic][0].publish(data)
        self._record(topic, data)

    def _record(self, topic: str, data: bytes) -> None:
        """Hand a message to the local recording (if any), and take in what it then holds."""
        if self.local is not None:
            self.local.feed(bag_topic(topic), data, time.time_ns())
            self._acknowledged_by_recording()

    def _check_deadline(self, what: str, deadline: float) -> None:
        if time.monotonic() > deadline:
            raise RunAborted(f"the recorder of run {self.run_id} did not acknowledge {what} "
                             f"within {self.timeout_s} s (is it running, with "
                             f"run_id:={self.run_id}?)")

    def _wait(self, what: str, done: Callable[[], bool]) -> None:
        deadline = time.monotonic() + self.timeout_s
        while not done():
            self._check_deadline(what, deadline)
            self.spin(0.05)

    # --- the generation cycle ------------------------------------------------------------

    def publish(self, topic: str, msg: Any) -> None:
        """Publish a message of a generation in progress, serialized once for the topic, the
        outbox and the local recording, and note it (kept once the generation is done).
        Keyed by the message's generation: generation g+1 is out before g's statistics
        (es_optimizer.run.pipeline)."""
        generation, data = int(msg.generation), serialize_message(msg)
        if topic == names.GENERATION:
            self._latest = (topic, data)
            if self._first is None:
                self._first = generation
        self._sent.setdefault(generation, []).append((topic, data))
        self._publish(topic, data)

    def holds_first_generation(self, generation: int) -> bool:
        """Whether ``generation``, the first this process publishes, must stay open: the next
        Generation would replace the latched one before a late recorder (or one that another
        run's recorder made look present) has it. Raises :class:`RunAborted` past the timeout."""
        if generation != self._first or (self.generation is not None
                                         and self.generation >= generation):
            return False
        if self._deadline is None:
            self._deadline = time.monotonic() + self.timeout_s
        self._check_deadline(f"generation {generation}", self._deadline)
        return True

    def generation_done(self, generation: int) -> None:
        """Keep the generation's messages until the recorder confirms them."""
        sent = self._sent.pop(generation, [])
        if generation > self.completed:
            self._kept[generation] = sent

    def keep_through(self, generation: int) -> None:
        """Before the checkpoint of ``generation``: the kept generations up to it go to the
        outbox, so that every checkpointed generation can be re-sent after a crash."""
        batch = {g: m for g, m in self._kept.items() if self._kept_on_disk < g <= generation}
        self.outbox.put(batch)
        self._kept_on_disk = max(self._kept_on_disk, generation)

    # --- start and end -------------------------------------------------------------------

    def final_test(self, msg: Any) -> None:
        """The run's result, published on its latched topic (a recorder node hears it there;
        the local recording is handed it, and writes it at once)."""
        if self.local is not None:
            self._record(names.FINAL_TEST, serialize_message(msg))

    def close(self) -> None:
        """Finalise the local recording's open piece (a recorder node closes its own)."""
        if self.local is not None:
            self.local.close()

    def resend(self, next_generation: int) -> int:
        """On resume: re-send the checkpointed generations the recorder has not confirmed,
        before anything else; returns how many."""
        self.outbox.drop_from(next_generation)
        on_disk = self.outbox.entries()
        if not on_disk:
            return 0
        self._wait("its presence", lambda: self.heard)
        return self._resend(on_disk)

    def wait_on_disk(self, generation: int) -> bool:
        """At the end of the run: wait until the recorder has every generation up to
        ``generation`` on disk; False if it has not within the timeout."""
        if self.local is not None:  # nothing to wait for but the open piece
            self.local.flush(time.time_ns())
            self._acknowledged_by_recording()
        deadline = time.monotonic() + min(2.0, self.timeout_s)
        spinning.spin_until(self.node, max(0.0, deadline - time.monotonic()),
                            lambda: self.completed >= generation)
        if self.completed < generation:  # the recorder missed some: send them again
            self._resend()
        try:
            self._wait(f"generation {generation} on disk", lambda: self.completed >= generation)
        except RunAborted as exc:
            self.log.warning(f"{exc}; the bag lacks generations after {self.completed} (they "
                             f"stay in {self.outbox.path} for a resumed run to re-send)")
            return False
        return True
