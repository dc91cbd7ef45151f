"""``es_optimizer.ros.lanes``: each evaluator's own pair of a run's services, on a real node."""

from __future__ import annotations

import rclpy
from rclpy.node import Node

from conftest import isolated_ros_env
from es_optimizer.ros import names
from es_optimizer.ros.lanes import Lanes


def _services(node: Node) -> set[str]:
    return {name for name, _ in node.get_service_names_and_types_by_node(node.get_name(), "/")}


def test_lanes_open_once_up_to_their_cap_and_close_for_the_silent():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(isolated_ros_env()["ROS_DOMAIN_ID"]))
    node = Node("lanes_owner", context=context, start_parameter_services=False)
    try:
        asked: list[str | None] = []
        lanes = Lanes(node, "run", lambda req, resp, lane=None: asked.append(lane),
                      lambda req, resp, lane=None: asked.append(lane), capacity=2)
        assert lanes.open("/a") and lanes.open("/a") and lanes.open("/b")
        assert not lanes.open("/c") and lanes.refused == 1  # the cap
        assert len(lanes) == 2 and "/a" in lanes and "/c" not in lanes
        expected = {"/" + names.request_work_service("run", e) for e in ("/a", "/b")} | {
            "/" + names.submit_results_service("run", e) for e in ("/a", "/b")}
        assert expected <= _services(node)
        lanes.keep_only(["/b"])
        assert "/a" not in lanes and lanes.open("/c")  # room again
        assert "/" + names.request_work_service("run", "/a") not in _services(node)
        service = next(s for s in node.services
                       if s.srv_name == names.request_work_service("run", "/c"))
        service.callback(None, None)  # the callbacks learn whose lane was called
        assert asked == ["/c"]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_lane_names_are_valid_distinct_and_short_for_any_evaluator_id():
    long_id = "/" + "x" * 300
    for evaluator in ("/cartpole_evaluator_host_1", "/ns/a-b", "/ns/a_b", long_id):
        name = names.request_work_service("run", evaluator)
        assert name.startswith(f"es/run/{names.run_token('run')}/lane/e_")
        assert len(name) < 160, name
    assert names.lane("run", "/ns/a-b") != names.lane("run", "/ns/a_b")
    assert names.lane("run", long_id) != names.lane("run", long_id + "y")
    assert names.lane("run", "/e") != names.lane("other", "/e")
