"""What ``ros2 run PKG EXE`` looks up is installed, and what it finds runs.

ros2cli is not on PyPI, so the tests resolve executables the way ros2 run does
(tests/peers/ros2run_like.py: ament_index_python's package prefix, then ``<prefix>/lib/PKG``).
tests/ros/test_ros_native.py does the same from a Python outside the environment.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import ros2run_like

ENTRIES = ros2run_like.listed_executables()


def test_ament_prefix_path_is_set_by_the_environment():
    """The project's .pth puts the environment prefix on AMENT_PREFIX_PATH in a bare shell."""
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    out = subprocess.run(
        [
            str(Path(sys.prefix) / "bin/python3"),
            "-c",
            "import os; print(os.environ['AMENT_PREFIX_PATH'])",
        ],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert sys.prefix in out.strip().split(os.pathsep)


@pytest.mark.parametrize(("package", "executable", "module"), ENTRIES)
def test_every_executable_resolves(package, executable, module):
    path = ros2run_like.executable_path(package, executable)
    assert path.parent == Path(sys.prefix) / "lib" / package
    assert f"-m {module} " in path.read_text()


def test_interface_package_is_indexed():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("es_interfaces"))
    assert (share / "msg/Generation.msg").is_file()


def test_resolved_executables_run_and_talk(ros_env, tmp_path):
    """The optimizer and an evaluator, started through the paths ros2 run would use, run a
    two-generation evolution together."""
    ros2run_like.two_generation_run([sys.executable, ros2run_like.__file__], ros_env, tmp_path)
