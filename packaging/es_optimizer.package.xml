<?xml version="1.0"?>
<package format="3">
  <name>es_optimizer</name>
  <version>0.1.0</version>
  <description>
    es_ros2's optimizer and recorder nodes, the ROS-free strategies, run science, dispatch and
    storage, and what the evaluators share with the optimizer (es_optimizer.evaluation, es_optimizer.controller,
    es_optimizer.ros); the tasks are the ROS-free Python package es_tasks. Installed by pip as
    part of the es-ros2 distribution.
  </description>
  <maintainer email="es-ros2@example.org">es_ros2 developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>es_interfaces</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
