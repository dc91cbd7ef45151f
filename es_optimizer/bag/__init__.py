"""Reading and writing rosbag2 bags of es_ros2 runs with the pure-Python ``rosbags`` library."""
