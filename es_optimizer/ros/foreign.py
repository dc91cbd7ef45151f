"""A ROS 2 distro sourced in the user's shell, kept away from this prefix's processes.

``source /opt/ros/jazzy/setup.bash`` points PYTHONPATH at the distro's Python packages (built
for the distro's Python, and ahead of site-packages) and LD_LIBRARY_PATH at its copies of rcl,
rmw and the message libraries. This prefix is a complete ROS 2 of its own (the PyPI wheels), so
its interpreter must take neither: the ``ros2 run`` launchers filter them in shell
(packaging/ros2_run_entry.sh.in), and the console scripts (es-evolve, es-experiment, …) call
:func:`use_own_ros` first, which starts the same command again without them. The rules are the
launcher's: a library directory is the distro's when it holds ``librcl.so`` or a
``lib*__rosidl_typesupport_c.so``; a Python directory when it holds ``rclpy``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

#: Set by the ROS wheels' bootstrapper once it has put the wheels' libraries on
#: LD_LIBRARY_PATH; unset, it does so again in the started process.
BOOTSTRAPPED = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"


def holds_ros_libraries(directory: Path) -> bool:
    """Whether ``directory`` holds a ROS 2 build's C libraries."""
    return (directory / "librcl.so").exists() or any(
        directory.glob("lib*__rosidl_typesupport_c.so"))


def holds_ros_python(directory: Path) -> bool:
    """Whether ``directory`` holds a ROS 2 build's Python packages."""
    return (directory / "rclpy").is_dir()


def _kept(value: str, foreign: Callable[[Path], bool], own: Path) -> str:
    parts = [p for p in value.split(os.pathsep) if p]
    return os.pathsep.join(p for p in parts
                           if Path(p).resolve() == own.resolve() or not foreign(Path(p)))


def without_foreign_ros(environ: Mapping[str, str], prefix: str = sys.prefix) -> dict[str, str]:
    """``environ`` without the distro's Python and library directories (a copy; the same
    mapping's contents when there are none)."""
    env = dict(environ)
    own_lib = Path(prefix) / "lib"
    changed = False
    for name, foreign in (("PYTHONPATH", holds_ros_python),
                          ("LD_LIBRARY_PATH", holds_ros_libraries)):
        if name not in env:
            continue
        kept = _kept(env[name], foreign, own_lib)
        if kept != env[name]:
            changed = True
            if kept:
                env[name] = kept
            else:
                del env[name]
    if changed:
        env.pop(BOOTSTRAPPED, None)
    return env


def use_own_ros(program: str) -> None:
    """Start this very command again without a sourced distro's directories, if it has any
    (the imports so far are ROS-free: the console scripts' modules import ROS in ``main``'s
    children or later)."""
    clean = without_foreign_ros(os.environ)
    if clean == dict(os.environ):
        return
    sys.stderr.write(f"{program}: a ROS 2 distro is sourced in this shell; running with this "
                     f"environment's own ROS 2 (the distro's PYTHONPATH and libraries are left "
                     f"out)\n")
    sys.stderr.flush()
    os.execve(sys.executable, sys.orig_argv, clean)
