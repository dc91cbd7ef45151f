"""es_optimizer: the evolution strategies (ROS-free, in ``algorithms``) and the ROS 2 shells
that run them: the optimizer node, the recorder node and the command-line tools."""
