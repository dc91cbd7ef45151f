"""``controller`` node: runs an evolved policy on a robot's topics (docs/deploy.md).

Loads a policy from a run directory (``runs/<id>/``), its ``best_policy.yaml``, or a bag alone
(its last ``/es/best``; see :func:`es_optimizer.controller.load_policy_source`), subscribes to
observations and publishes the commands the network computes from them — normaliser
(clip ±5) and recurrent state included, exactly as during evolution but without action noise.

    ros2 run es_evaluators controller --ros-args -p policy:=runs/<id> \\
        -p observation_topic:=/robot/state -p action_topic:=/robot/command

- ``input:=array``: observations are ``std_msgs/Float64MultiArray`` with ``obs_dim`` values in
  the task's order; ``input:=joint_state``: ``sensor_msgs/JointState``, the observation being
  the positions of ``position_joints``, then the velocities of ``velocity_joints``, then the
  efforts of ``effort_joints`` (comma-separated names; default: the task's own where its
  observation is a joint state). Commands are ``std_msgs/Float64MultiArray`` (``act_dim``).
- An observation of the wrong size (or with non-finite values, or lacking a joint) is
  refused with a logged reason; the node keeps running.
- Watchdog: when no observation came for ``watchdog_s`` seconds the node publishes
  ``safe_command`` (default zeros) once and says so.
- A message on the reset topic, or a call of the ``~/reset`` service (``std_srvs/Trigger``,
  answered once done), starts a new episode: recurrent state back to zeros, watchdog idle
  until the next observation.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64MultiArray
from std_srvs.srv import Trigger

from es_evaluators.deploy import (
    JointStateMap,
    Watchdog,
    default_joint_map,
    joint_list,
    parse_command,
)
from es_optimizer.controller import (
    Controller,
    DeployError,
    ObservationError,
    load_policy_source,
)
from es_optimizer.ros import spinning
from es_optimizer.ros.convert import packed
from es_optimizer.ros.params import ParameterError, ParamSpec, declare_parameters
from es_optimizer.ros.startup import BoundedNode

__all__ = ["SENSOR_QOS", "Controller", "ControllerNode", "main"]

INPUTS = ("array", "joint_state")
RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE,
               "best_effort": ReliabilityPolicy.BEST_EFFORT}
PARAMETERS = [
    ParamSpec("policy", "", "run directory, its best_policy.yaml, or a bag (its /es/best)"),
    ParamSpec("input", "array", "array: Float64MultiArray observations; joint_state: "
                                "sensor_msgs/JointState"),
    ParamSpec("observation_topic", "~/observation", "topic of the observations"),
    ParamSpec("action_topic", "~/action", "topic of the commands (Float64MultiArray)"),
    ParamSpec("reset_topic", "~/reset", "std_msgs/Empty topic that starts a new episode"),
    ParamSpec("position_joints", "", "joint_state input: joints whose positions come first"),
    ParamSpec("velocity_joints", "", "joint_state input: joints whose velocities follow"),
    ParamSpec("effort_joints", "", "joint_state input: joints whose efforts come last"),
    ParamSpec("watchdog_s", 0.5, "seconds without observations before the safe command (0: off)"),
    ParamSpec("safe_command", "", "comma-separated command sent by the watchdog (empty: zeros)"),
    ParamSpec("reliability", "reliable", "QoS of the observation subscription: reliable or "
                                         "best_effort"),
]
#: Sensor streams: keep only the freshest few, never block the robot on a slow controller.
SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)


def _joint_map(values: dict, controller: Controller) -> JointStateMap:
    joints = JointStateMap(joint_list(values["position_joints"]),
                           joint_list(values["velocity_joints"]),
                           joint_list(values["effort_joints"]))
    if joints.size == 0:
        joints = default_joint_map(controller.best)
        if joints is None:
            raise ParameterError(
                f"input:=joint_state needs position_joints/velocity_joints/effort_joints: the "
                f"observation of {controller.best.task} is more than a joint state (or use "
                f"input:=array)")
    if joints.size != controller.obs_dim:
        raise ParameterError(f"the joint map gives {joints.size} values, the policy expects "
                             f"{controller.obs_dim} observations")
    return joints


class ControllerNode(BoundedNode):
    def __init__(self) -> None:
        super().__init__("controller", automatically_declare_parameters_from_overrides=True)
        values = declare_parameters(self, PARAMETERS)
        if values["input"] not in INPUTS:
            raise ParameterError(f"parameter 'input' must be one of {', '.join(INPUTS)}, got "
                                 f"{values['input']!r}")
        if values["reliability"] not in RELIABILITY:
            raise ParameterError(f"parameter 'reliability' must be one of "
                                 f"{', '.join(RELIABILITY)}, got {values['reliability']!r}")
        try:
            best, source = load_policy_source(values["policy"])
            self.controller = Controller(best)
            self.safe = parse_command(values["safe_command"], self.controller.act_dim)
            self.watchdog = Watchdog(values["watchdog_s"])
        except DeployError as exc:
            raise ParameterError(str(exc)) from exc
        self.joints = (_joint_map(values, self.controller)
                       if values["input"] == "joint_state" else None)
        self.refused = 0
        sensor = QoSProfile(depth=5, reliability=RELIABILITY[values["reliability"]])
        self.pub = self.create_publisher(Float64MultiArray, values["action_topic"], SENSOR_QOS)
        if self.joints is None:
            self.create_subscription(Float64MultiArray, values["observation_topic"],
                                     self.on_array, sensor)
        else:
            self.create_subscription(JointState, values["observation_topic"],
                                     self.on_joint_state, sensor)
        self.create_subscription(Empty, values["reset_topic"], lambda _msg: self.reset(),
                                 SENSOR_QOS)
        self.create_service(Trigger, "~/reset", self.on_reset)
        if self.watchdog.timeout_s > 0:
            self.create_timer(min(self.watchdog.timeout_s / 5, 0.05), self.on_watchdog)
        spinning.executor_of(self)  # now: a SIGINT right after the line below finds it whole
        c = self.controller
        self.get_logger().info(
            f"running the best policy of {best.run_id} from {source} ({best.task}, generation "
            f"{best.generation}, post-evaluated {best.fitness:.6g}): {c.obs_dim} observations "
            f"({values['input']} on {self.resolve_topic_name(values['observation_topic'])}) "
            f"-> {c.act_dim} commands on {self.resolve_topic_name(values['action_topic'])}; "
            + (f"watchdog {self.watchdog.timeout_s:g} s -> {self.safe.tolist()}"
               if self.watchdog.timeout_s > 0 else "no watchdog"))

    def reset(self) -> None:
        self.controller.reset()
        self.watchdog.disarm()

    def on_reset(self, _request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        self.reset()
        response.success = True
        response.message = (f"recurrent state reset; {self.pub.get_subscription_count()} "
                            f"subscriber(s) on {self.pub.topic_name}")
        return response

    def on_array(self, msg: Float64MultiArray) -> None:
        data = np.frombuffer(msg.data, dtype=np.float64) if len(msg.data) else np.zeros(0)
        self.command(data)

    def on_joint_state(self, msg: JointState) -> None:
        try:
            observation = self.joints.observation(msg.name, msg.position, msg.velocity,
                                                  msg.effort)
        except ObservationError as exc:
            self.refuse(exc)
            return
        self.command(observation)

    def command(self, observation: np.ndarray) -> None:
        try:
            action = self.controller.act(observation)
        except ObservationError as exc:
            self.refuse(exc)
            return
        silence = self.watchdog.observed(time.monotonic())
        out = Float64MultiArray()
        out.data = packed(action, np.float64)
        self.pub.publish(out)
        if silence is not None:
            self.get_logger().info(f"observations resumed after {silence:.3g} s of silence")

    def refuse(self, exc: Exception) -> None:
        self.refused += 1
        self.get_logger().error(f"observation refused: {exc} ({self.refused} refused so far)",
                                throttle_duration_sec=1.0)

    def on_watchdog(self) -> None:
        silence = self.watchdog.poll(time.monotonic())
        if silence is None:
            return
        out = Float64MultiArray()
        out.data = packed(self.safe, np.float64)
        self.pub.publish(out)
        self.get_logger().warning(f"watchdog: no observation for {silence:.3g} s (limit "
                                  f"{self.watchdog.timeout_s:g} s): published the safe command "
                                  f"{self.safe.tolist()}")


def main(argv: list[str] | None = None) -> int:
    return spinning.serve(ControllerNode, "controller", argv)


if __name__ == "__main__":
    sys.exit(main())
