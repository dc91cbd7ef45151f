<?xml version="1.0"?>
<package format="3">
  <name>es_evaluators</name>
  <version>0.1.0</version>
  <description>
    es_ros2's evaluator nodes (one per simulator family), the controller node and the sim
    bridge. They run es_optimizer's code: es_optimizer.evaluation (the work a lease describes,
    rebuilding and evaluating its candidates, the best-policy record), the policy runtime
    es_optimizer.controller, and the ROS layer es_optimizer.ros (messages and their conversion,
    names, QoS, signing, spinning, how a refused message is logged); the tasks are the ROS-free
    Python package es_tasks (es_tasks.task_for keeps one instance per task and process).
    Installed by pip as part of the es-ros2 distribution, with es_optimizer and es_tasks.
  </description>
  <maintainer email="es-ros2@example.org">es_ros2 developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>es_interfaces</exec_depend>
  <exec_depend>es_optimizer</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
