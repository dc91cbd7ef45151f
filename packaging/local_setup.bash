# es_ros2 for a ROS 2 installation's bash, like colcon's install/<pkg>/share/<pkg>/local_setup.bash:
#
#   source /opt/ros/jazzy/setup.bash
#   source /path/to/.venv/share/es_ros2/local_setup.bash
#   ros2 run es_optimizer optimizer --ros-args --params-file params/ant.yaml
#
# Finds the environment prefix from its own location (<prefix>/share/es_ros2/) and sources
# local_setup.sh beside it, which says what is set and why.
_es_ros2_here=$(builtin cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd)
_es_ros2_given=${ES_ROS2_PREFIX-}
ES_ROS2_PREFIX=$(builtin cd -- "$_es_ros2_here/../.." && pwd)
. "$_es_ros2_here/local_setup.sh"
_es_ros2_rc=$?
if [ -n "$_es_ros2_given" ]; then ES_ROS2_PREFIX=$_es_ros2_given; else unset ES_ROS2_PREFIX; fi
unset _es_ros2_here _es_ros2_given
eval "unset _es_ros2_rc; return $_es_ros2_rc"
