"""A lane closed while a request waits on it in the executor: the events executor still runs
the queued request after its service is destroyed, and the reply raised InvalidHandle out of
the optimizer's spin (a full-budget study run, resumed from a long pause of its process group,
died of it). :meth:`Lanes.spin_once` drops that request and goes on. Real node, real clients,
the node's own executor (events, the default)."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy._rclpy_pybind11 import InvalidHandle
from rclpy.node import Node

from conftest import isolated_ros_env
from es_interfaces.srv import RequestWork
from es_optimizer.ros import names, spinning
from es_optimizer.ros.lanes import Lanes


def _queued_requests_on_two_lanes(context):
    """A node with lanes a and b, and a request from each evaluator waiting on its lane."""
    served: list[str] = []

    def on_request_work(req, resp, lane=None):
        served.append(lane)
        return resp

    node = Node("lane_owner", context=context, start_parameter_services=False)
    lanes = Lanes(node, "r", on_request_work, lambda req, resp, lane=None: resp)
    assert lanes.open("a") and lanes.open("b")
    caller = Node("evaluators", context=context, start_parameter_services=False)
    clients = [caller.create_client(RequestWork, names.request_work_service("r", lane))
               for lane in ("a", "b")]
    for client in clients:
        assert client.wait_for_service(timeout_sec=10.0)
        client.call_async(RequestWork.Request())
    time.sleep(1.0)  # both requests arrive: the executor queues an event for each
    return node, caller, lanes, served


@pytest.mark.parametrize("tolerant", [True, False])
def test_a_request_queued_on_a_lane_closed_since_is_dropped(tolerant):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(isolated_ros_env()["ROS_DOMAIN_ID"]))
    warnings: list[str] = []
    try:
        node, caller, lanes, served = _queued_requests_on_two_lanes(context)
        spinning.spin_once(node, 2.0)
        assert len(served) == 1
        lanes.keep_only(served)  # the other evaluator fell silent: its lane closes
        assert lanes.closed == 1
        if tolerant:
            for _ in range(3):
                lanes.spin_once(0.2, warnings.append)
            assert any("closed since" in w for w in warnings)
            assert lanes.open("c")  # the node goes on serving
        else:  # what the optimizer's spin did before
            with pytest.raises(InvalidHandle):
                for _ in range(3):
                    spinning.spin_once(node, 0.2)
        spinning.tear_down(caller, shut_down=False)
        spinning.tear_down(node, shut_down=False)
    finally:
        rclpy.shutdown(context=context)
