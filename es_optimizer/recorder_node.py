"""``recorder`` node: writes every /es topic of a run to ``<runs_dir>/<run_id>/bag``.

Run as ``python -m es_optimizer.recorder_node --ros-args -p runs_dir:=runs -p storage:=mcap``.
A thin shell: it subscribes with ``raw=True`` (the serialized CDR goes to the bag as it came,
no deserialisation into rclpy objects) and hands each message to
:class:`es_optimizer.bag.recording.Recording`, whose docstring, with that of
:mod:`es_optimizer.bag.pieces`, says how the bag survives SIGKILL. SIGINT and SIGTERM end the
recording cleanly: the open piece is finalised, so the bag holds every message received.

The latched topics are subscribed with a deeper history than their publisher's depth 1: the
recorder must not lose a Generation when it is busy finalising a piece while the next one
arrives. The bag records the QoS the publishers offer (es_optimizer.ros.qos).
"""

from __future__ import annotations

import signal
import sys
from functools import partial
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from es_interfaces.msg import (
    EvaluatorStatus,
    FinalTest,
    Generation,
    GenerationStats,
    Policy,
    RecorderAck,
)
from es_optimizer.bag.pieces import PLUGINS, Log
from es_optimizer.bag.recording import BEST, FINAL, GENERATION, STATS, STATUS, Recording
from es_optimizer.ros import dds, names, spinning
from es_optimizer.ros.params import ParameterError, ParamSpec, declare_parameters
from es_optimizer.ros.qos import HEARTBEAT, LATCHED, RECENT, STREAM
from es_optimizer.ros.signing import SecretError, Signer
from es_optimizer.ros.startup import BoundedNode

PARAMS = [
    ParamSpec("runs_dir", "runs", "directory of runs; the bag goes to <runs_dir>/<run_id>/bag"),
    ParamSpec("storage", "mcap", "rosbag2 storage of a new bag: mcap or sqlite3"),
    ParamSpec("run_id", "", "record only this run (empty: the first run an optimizer announces)"),
    ParamSpec("settle_s", 0.5, "longest wait after a generation's stats for its /es/best Policy"),
    ParamSpec("piece_interval_s", 1.0, "finalise the bag's open piece at most this often (0: "
              "after every generation); a generation is acknowledged once its piece is"),
    ParamSpec("compact_fanout", 32, "merge this many finished bag files into one (0: never)"),
]
#: topic -> (message class, QoS its publisher offers)
TOPICS = {
    GENERATION: (Generation, RECENT),
    STATS: (GenerationStats, STREAM),
    BEST: (Policy, RECENT),
    FINAL: (FinalTest, LATCHED),
    STATUS: (EvaluatorStatus, HEARTBEAT),
}
SUBSCRIBER_DEPTH = 100


def offered_qos(profile: QoSProfile) -> Qos:
    """The rosbag2 description of an rclpy profile, for the bag's topic metadata."""
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory[profile.history.name],
        depth=profile.depth,
        reliability=QosReliability[profile.reliability.name],
        durability=QosDurability[profile.durability.name],
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness[profile.liveliness.name],
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def subscriber_qos(profile: QoSProfile) -> QoSProfile:
    """``profile`` with a history deep enough that no message waits out another."""
    return QoSProfile(
        depth=max(profile.depth, SUBSCRIBER_DEPTH),
        history=profile.history,
        reliability=profile.reliability,
        durability=profile.durability,
    )


def open_recording(values: dict[str, Any], log: Log) -> Recording:
    """The :class:`Recording` that :data:`PARAMS`' ``values`` describe (defaults for those
    missing), its bag's topics described with the QoS their publishers offer: the recorder
    node's, and that of an optimizer that records its own run (``record_in_process``)."""
    values = {**{spec.name: spec.default for spec in PARAMS}, **values}
    return Recording(
        values["runs_dir"],
        storage=values["storage"],
        run_id=values["run_id"],
        settle_s=values["settle_s"],
        piece_interval_s=values["piece_interval_s"],
        qos={topic: (offered_qos(qos),) for topic, (_, qos) in TOPICS.items()},
        compact_fanout=values["compact_fanout"],
        log=log,
    )


class RecorderNode(BoundedNode):
    """Subscribes to the es topics and feeds a :class:`Recording`."""

    def __init__(self) -> None:
        super().__init__("recorder", automatically_declare_parameters_from_overrides=True)
        values = declare_parameters(self, PARAMS)
        if values["storage"] not in PLUGINS:
            raise ParameterError(
                f"parameter 'storage' must be one of {', '.join(sorted(PLUGINS))}, "
                f"got {values['storage']!r}"
            )
        self.recording = open_recording(values, self.get_logger())
        self.pub_recorded = None
        self._acknowledged: tuple[int, int] | None = None
        self.signer = Signer.from_environment()
        self.refused: set[tuple[str, str]] = set()
        for topic, (msg_type, qos) in TOPICS.items():  # relative: under the node's namespace
            self.create_subscription(msg_type, topic.lstrip("/"), partial(self._on_message, topic),
                                     subscriber_qos(qos), raw=True)
        self.acknowledge()  # a recorder told its run says so at once: a resumed run waits
        self.get_logger().info(
            f"recording {', '.join(TOPICS)} under {values['runs_dir']} "
            f"({values['storage']}); run: {values['run_id'] or 'the first announced'}"
        )

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_message(self, topic: str, raw: bytes) -> None:
        if self.signer.enabled and not self._authentic(topic, raw):
            return
        self.recording.feed(topic, raw, self.now_ns())
        self.acknowledge()

    def _authentic(self, topic: str, raw: bytes) -> bool:
        """With a shared secret, only signed messages reach the bag (a forged Generation
        would otherwise replace a real one in the record)."""
        try:
            reason = self.signer.check(deserialize_message(raw, TOPICS[topic][0]))
        except Exception:  # undecodable: Recording drops it and says why
            return True
        if reason and (topic, reason) not in self.refused:
            self.refused.add((topic, reason))
            self.get_logger().warning(f"not recording a message on {topic}: {reason} "
                                      f"(repeats are not logged)")
        return not reason

    def acknowledge(self) -> None:
        """Tell the run's optimizer what is in the bag, when that changed (it waits for the
        first Generation, and keeps what is not yet on disk)."""
        rec = self.recording
        if rec.run_id is None:
            return
        state = (-1 if rec.last_generation is None else rec.last_generation, rec.completed)
        if state == self._acknowledged:
            return
        if self.pub_recorded is None:
            self.pub_recorded = self.create_publisher(
                RecorderAck, names.recorded_topic(rec.run_id), LATCHED)
        self.pub_recorded.publish(self.signer.sign(RecorderAck(
            run_id=rec.run_id, generation=state[0], completed=state[1])))
        self._acknowledged = state


def main(argv: list[str] | None = None) -> int:
    args = sys.argv if argv is None else ["recorder", *argv]
    dds.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: stop.append(number))
    try:
        node = RecorderNode()
    except (ParameterError, SecretError, ValueError) as err:
        print(f"recorder: {err}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop:
            executor.spin_once(timeout_sec=0.1)
            node.recording.poll(node.now_ns())
            node.acknowledge()
    finally:
        node.recording.close()
        executor.remove_node(node)
        spinning.tear_down(node)
    return 0


if __name__ == "__main__":
    sys.exit(main())
