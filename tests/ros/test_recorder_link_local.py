"""``RecorderLink`` with a local recording (``record_in_process``): the run's bag written in the
optimizer's process, its state the acknowledgement, on a real node and a real bag."""

from __future__ import annotations

import rclpy
from rclpy.node import Node
from rclpy.serialization import serialize_message

from conftest import isolated_ros_env
from es_interfaces.msg import Generation, GenerationStats
from es_optimizer.bag.reader import read_run
from es_optimizer.recorder_node import open_recording
from es_optimizer.ros import names
from es_optimizer.ros.qos import RECENT, STREAM
from es_optimizer.ros.recorder_link import RecorderLink
from es_optimizer.storage.outbox import Outbox


def _link(node: Node, tmp_path) -> RecorderLink:
    publishers = {topic: (node.create_publisher(kind, topic, qos), kind) for topic, kind, qos in (
        (names.GENERATION, Generation, RECENT), (names.STATS, GenerationStats, STREAM))}
    recording = open_recording({"runs_dir": str(tmp_path), "run_id": "r", "settle_s": 0.0},
                               node.get_logger())
    return RecorderLink(node, "r", Outbox(tmp_path / "r" / "outbox"), 5.0, lambda _s: None,
                        publishers, lambda _msg: True, local=recording)


def _stats(generation: int) -> GenerationStats:
    return GenerationStats(run_id="r", generation=generation, post_eval_best=float("nan"))


def test_a_local_recording_acknowledges_what_its_bag_holds(tmp_path):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(isolated_ros_env()["ROS_DOMAIN_ID"]))
    node = Node("link_owner", context=context, start_parameter_services=False)
    try:
        link = _link(node, tmp_path)
        assert link.heard and link.completed == -1  # no recorder to wait for
        for g in range(3):
            link.publish(names.GENERATION, Generation(run_id="r", generation=g))
            assert not link.holds_first_generation(g)  # written as it was published
            link.publish(names.STATS, _stats(g))
            link.generation_done(g)
        assert link.completed == 0  # the first piece at once, the next after the interval
        assert link.wait_on_disk(2) and link.completed == 2  # the run's end: no interval
        link.close()
        assert read_run(tmp_path / "r" / "bag", arrays=False).generations == [0, 1, 2]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_a_resumed_run_re_sends_to_its_local_recording_what_the_bag_lacks_once(tmp_path):
    """The outbox holds generation 0 without its Generation message (its bag was never
    written): re-sent, it reaches the recording once — a local recording that has no
    Generation yet is no recorder that restarted, which would re-send it again, and again."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(isolated_ros_env()["ROS_DOMAIN_ID"]))
    node = Node("link_owner", context=context, start_parameter_services=False)
    try:
        outbox = Outbox(tmp_path / "r" / "outbox")
        outbox.put({0: [(names.STATS, serialize_message(_stats(0)))]})
        link = _link(node, tmp_path)
        assert link.resend(1) == 1
        assert link.local is not None and link.local.duplicates == 0
        link.close()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
