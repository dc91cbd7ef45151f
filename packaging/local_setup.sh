# es_ros2 for a ROS 2 installation's shell (POSIX sh), like colcon's
# install/<pkg>/share/<pkg>/local_setup.sh: puts this environment prefix, where pip installed
# es_optimizer, es_evaluators and es_interfaces, on AMENT_PREFIX_PATH, so that
# `ros2 run es_optimizer optimizer` finds <prefix>/lib/es_optimizer/optimizer.
#
#   . /opt/ros/jazzy/setup.sh
#   ES_ROS2_PREFIX=/path/to/.venv; . "$ES_ROS2_PREFIX/share/es_ros2/local_setup.sh"
#
# POSIX sh cannot tell a sourced file where it lies, hence ES_ROS2_PREFIX (the directory that
# holds bin/python3); in bash, source local_setup.bash beside this file, which finds it itself.
#
# Appended, once however often this is sourced: the prefix also holds the PyPI wheels' own
# copies of rclpy, std_msgs, ..., built for its Python, and the distro's packages must keep
# precedence for the distro's tools. Deliberately not set: PYTHONPATH and LD_LIBRARY_PATH
# (the prefix's compiled modules and libraries are for its own interpreter: on the distro's
# path they would replace the distro's own and break `ros2` itself) and PATH (the prefix's
# bin/ holds its python3; run its commands by path, .venv/bin/es-evolve). The launchers in
# <prefix>/lib/<pkg>/ start the prefix's interpreter with its own paths (docs/toolchain.md).

if [ -z "${ES_ROS2_PREFIX-}" ]; then
  echo "local_setup.sh: ES_ROS2_PREFIX is not set; expected the environment prefix" \
    "(the directory holding bin/python3), or source local_setup.bash from bash" >&2
  return 2
fi
if [ ! -f "$ES_ROS2_PREFIX/share/ament_index/resource_index/packages/es_optimizer" ]; then
  echo "local_setup.sh: ES_ROS2_PREFIX=$ES_ROS2_PREFIX holds no es_ros2 install;" \
    "expected the prefix with share/ament_index/resource_index/packages/es_optimizer" >&2
  return 2
fi
case ":${AMENT_PREFIX_PATH-}:" in
  *":$ES_ROS2_PREFIX:"*) ;;
  *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$ES_ROS2_PREFIX" ;;
esac
