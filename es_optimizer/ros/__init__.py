"""Thin ROS 2 helpers shared by every node of es_ros2 (QoS, message conversion, services).

Everything scientific lives in es_tasks and es_optimizer.algorithms; this package only turns
their values into es_interfaces messages and back.
"""
