"""Print the prefix the ros-jazzy-* wheels installed ROS 2 into.

The wheels put ``share/ament_cmake/cmake/ament_cmakeConfig.cmake`` under the environment
prefix; during an isolated pip build that is the build environment's prefix.
"""

import importlib.metadata
import pathlib
import sys

for dist_name in ("ros-ament-cmake", "ros_ament_cmake"):
    try:
        dist = importlib.metadata.distribution(dist_name)
    except importlib.metadata.PackageNotFoundError:
        continue
    for entry in dist.files or []:
        if str(entry).endswith("ament_cmakeConfig.cmake"):
            config = pathlib.Path(dist.locate_file(entry)).resolve()
            # <prefix>/share/ament_cmake/cmake/ament_cmakeConfig.cmake
            print(config.parents[3])
            sys.exit(0)
sys.exit(1)
