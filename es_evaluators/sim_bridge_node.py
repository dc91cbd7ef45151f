"""``sim_bridge`` node: one task's simulator as a ROS robot (docs/deploy.md).

    ros2 run es_evaluators sim_bridge --ros-args -p task:=pybullet/Hopper -p mode:=realtime

Publishes, after every step (and at every episode start):

- ``~/observation`` (``std_msgs/Float64MultiArray``): the task's observation, flat, in the
  task's order (the swarm's [robots, 19] row-major);
- ``~/joint_states`` (``sensor_msgs/JointState``, robot tasks only): the named joints'
  positions and velocities (es_tasks.robot_io);
- ``~/step`` (``std_msgs/Float64MultiArray``, not at episode start): reward, return so far,
  steps, terminated, truncated, stale commands, episode seed, then the task's reward terms and
  behaviour measures (distance); ``layout.dim[0].label`` names them, comma-separated.

Takes commands on ``~/commands`` (``std_msgs/Float64MultiArray``, as a ros2_control
forward command controller does). ``~/reset`` (``std_srvs/Trigger``) starts the next episode
and answers once its first observation is published (in lock-step it declines, success
false, while no controller is connected both ways). ``mode:=lockstep`` steps once per
command and waits for a reset to start; ``mode:=realtime`` starts at once and steps every
control period (``period_s``, default the task's), holding the last command when none came.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import yaml
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from es_evaluators.bridge import CommandError, SimBridge, StepReport
from es_evaluators.controller_node import SENSOR_QOS
from es_optimizer.ros import spinning
from es_optimizer.ros.convert import packed
from es_optimizer.ros.params import ParameterError, ParamSpec, declare_parameters
from es_optimizer.ros.startup import BoundedNode

MODES = ("lockstep", "realtime")
PARAMETERS = [
    ParamSpec("task", "", "es_tasks task to simulate, e.g. pybullet/Hopper (required)"),
    ParamSpec("task_options", "{}", "YAML mapping of task options, e.g. '{reward: rl}'"),
    ParamSpec("max_steps", None, "episode length limit (default: the task's max_steps)", int),
    ParamSpec("seed", 0, "episode seed of the first episode; each further one takes the next"),
    ParamSpec("mode", "realtime", "realtime: a step every period_s; lockstep: one per command"),
    ParamSpec("period_s", 0.0, "real-time control period in seconds (0: the task's own)"),
]


def _options(text: str) -> dict[str, Any]:
    try:
        value = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as err:
        raise ParameterError(f"parameter 'task_options' {text!r} is not YAML: "
                             f"{str(err).splitlines()[0]}") from err
    if not isinstance(value, dict):
        raise ParameterError(f"parameter 'task_options' must be a YAML mapping, got {text!r}")
    return value


def make_bridge(values: dict[str, Any]) -> SimBridge:
    """The bridge the parameters describe, or a one-line ParameterError."""
    if not values["task"]:
        raise ParameterError("parameter 'task' is required, e.g. task:=pybullet/Hopper")
    if values["mode"] not in MODES:
        raise ParameterError(f"parameter 'mode' must be one of {', '.join(MODES)}, got "
                             f"{values['mode']!r}")
    if values["period_s"] < 0:
        raise ParameterError(f"parameter 'period_s' must be >= 0, got {values['period_s']}")
    try:
        return SimBridge(values["task"], _options(values["task_options"]), values["max_steps"],
                         values["seed"])
    except (KeyError, TypeError, ValueError) as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        raise ParameterError(f"task {values['task']!r}: {message}") from err


class SimBridgeNode(BoundedNode):
    def __init__(self) -> None:
        super().__init__("sim_bridge", automatically_declare_parameters_from_overrides=True)
        values = declare_parameters(self, PARAMETERS)
        self.bridge = make_bridge(values)
        self.lockstep = values["mode"] == "lockstep"
        self.period_s = values["period_s"] or self.bridge.period_s
        self.obs_pub = self.create_publisher(Float64MultiArray, "~/observation", SENSOR_QOS)
        self.step_pub = self.create_publisher(Float64MultiArray, "~/step", SENSOR_QOS)
        joints = self.bridge.joints
        self.joint_pub = (self.create_publisher(JointState, "~/joint_states", SENSOR_QOS)
                          if joints is not None else None)
        self.command_sub = self.create_subscription(Float64MultiArray, "~/commands",
                                                    self.on_command, SENSOR_QOS)
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.refused = 0
        spinning.executor_of(self)
        self.timer = None
        if not self.lockstep:
            self.timer = self.create_timer(self.period_s, self.on_tick)
            self.publish_observation(self.bridge.reset())
        b = self.bridge
        self.get_logger().info(
            f"simulating {b.task_name} ({values['mode']}, "
            + (f"a step every {self.period_s:g} s" if not self.lockstep
               else "one step per command, ~/reset starts an episode")
            + f"; episodes of {b.max_steps} steps from seed {values['seed']}): "
            f"{b.obs_size} observations, {b.act_size} commands"
            + (f", joints {', '.join(joints.names)}" if joints is not None and joints.names
               else ""))

    # --- publishing ------------------------------------------------------------------------
    def publish_observation(self, observation: np.ndarray) -> None:
        if self.joint_pub is not None:
            position, velocity = self.bridge.joints.read()
            msg = JointState(name=list(self.bridge.joints.names))
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.position, msg.velocity = packed(position, np.float64), packed(velocity,
                                                                             np.float64)
            self.joint_pub.publish(msg)
        out = Float64MultiArray()
        out.data = packed(observation, np.float64)
        self.obs_pub.publish(out)

    def publish_step(self, report: StepReport) -> None:
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=",".join(report.names),
                                              size=len(report.names), stride=len(report.names))]
        msg.data = packed(report.values, np.float64)
        self.step_pub.publish(msg)  # before the observation: a listener sees the end first
        if not report.done:
            self.publish_observation(report.observation)
        else:
            values = dict(zip(report.names, report.values, strict=True))
            self.get_logger().info(
                f"episode {self.bridge.episodes} (seed {self.bridge.env.episode_seed}) ended "
                f"after {int(values['steps'])} steps: return {values['episode_return']:.6g}"
                + (f", {int(values['stale_commands'])} stale commands" if not self.lockstep
                   else ""))

    # --- callbacks -------------------------------------------------------------------------
    def on_command(self, msg: Float64MultiArray) -> None:
        data = np.frombuffer(msg.data, dtype=np.float64) if len(msg.data) else np.zeros(0)
        try:
            if self.lockstep:
                self.publish_step(self.bridge.step(data))
            else:
                self.bridge.take_command(data)
        except CommandError as exc:
            self.refused += 1
            self.get_logger().warning(f"command refused: {exc}", throttle_duration_sec=1.0)

    def on_tick(self) -> None:
        report = self.bridge.tick()
        if report is not None:
            self.publish_step(report)

    def listened(self) -> bool:
        """Whether a controller is connected both ways (matched, not only discovered): in
        lock-step an observation nobody receives would stall the loop for good."""
        readers = self.obs_pub.get_subscription_count() + (
            self.joint_pub.get_subscription_count() if self.joint_pub is not None else 0)
        return readers > 0 and self.command_sub.get_publisher_count() > 0

    def on_reset(self, _request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        if self.lockstep and not self.listened():
            response.success = False
            response.message = ("no controller connected yet (nobody reads ~/observation or "
                                "~/joint_states, or nobody writes ~/commands): not started")
            return response
        observation = self.bridge.reset()
        if self.timer is not None:  # the first step a whole period after the first observation
            self.timer.reset()
        self.publish_observation(observation)
        response.success = True
        response.message = (f"episode {self.bridge.episodes} started: seed "
                            f"{self.bridge.env.episode_seed}, {self.bridge.max_steps} steps "
                            f"at most")
        return response

    def destroy_node(self) -> None:
        """The simulator goes with the node."""
        bridge = getattr(self, "bridge", None)
        if bridge is not None:
            bridge.close()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return spinning.serve(SimBridgeNode, "sim_bridge", argv)


if __name__ == "__main__":
    sys.exit(main())
