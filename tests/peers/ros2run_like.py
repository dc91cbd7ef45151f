"""``ros2 run PKG EXE`` resolved as ros2cli resolves it, for tests (ros2cli is not on PyPI).

ros2run asks ament_index_python for the package's prefix (the first prefix on
AMENT_PREFIX_PATH whose ``share/ament_index/resource_index/packages`` names it), walks
``<prefix>/lib/PKG`` for executable files (ros2pkg's get_executable_paths: hidden and ``_``
directories skipped) and runs the one named EXE. The top of this module needs nothing but the
standard library and ament_index_python, so that any Python runs it as a script — the test's
own and a ROS 2 distro's, which has no numpy and cannot load the environment's modules:

    python3 ros2run_like.py --list             # {"PKG EXE": path} of ros_executables.txt, JSON
    python3 ros2run_like.py PKG EXE [ARGS...]  # run it, as `ros2 run PKG EXE ARGS...`

Unlike ros2run, the script replaces itself with the executable instead of waiting for it as a
child, so that a test's SIGINT reaches the node directly.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from ament_index_python.packages import get_package_prefix

EXECUTABLES_FILE = Path(__file__).resolve().parents[2] / "packaging/ros_executables.txt"


def listed_executables() -> list[tuple[str, str, str]]:
    """(package, executable, module) of every entry of packaging/ros_executables.txt."""
    lines = EXECUTABLES_FILE.read_text().splitlines()
    return [tuple(line.split()) for line in lines if line and not line.startswith("#")]


def executable_path(package: str, executable: str) -> Path:
    """The file ``ros2 run package executable`` runs (LookupError when there is none or several)."""
    prefix = Path(get_package_prefix(package))
    found = []
    for directory, subdirectories, files in os.walk(prefix / "lib" / package):
        subdirectories[:] = sorted(d for d in subdirectories if d[0] not in "._")
        found += [
            Path(directory, name)
            for name in sorted(files)
            if name == executable and os.access(Path(directory, name), os.X_OK)
        ]
    if len(found) != 1:
        raise LookupError(
            f"package {package} in {prefix}: {len(found)} executables named {executable}"
        )
    return found[0]


def main(argv: list[str]) -> int:
    if argv == ["--list"]:
        paths = {f"{p} {e}": str(executable_path(p, e)) for p, e, _ in listed_executables()}
        print(json.dumps(paths))
        return 0
    if len(argv) < 2:
        print("usage: ros2run_like.py --list | PKG EXE [ARGS...]", file=sys.stderr)
        return 2
    path = executable_path(argv[0], argv[1])
    os.execv(path, [str(path), *argv[2:]])
    return 1  # not reached


def two_generation_run(command: list[str], env: dict[str, str], runs_dir: Path) -> None:
    """Start a cartpole evaluator and the optimizer with ``command + [PKG, EXE, ...]`` and
    assert that they run a two-generation evolution together (test side only)."""
    import signal
    import subprocess

    from conftest import finish

    def start(package: str, executable: str, *args: str) -> subprocess.Popen:
        return subprocess.Popen(
            [*command, package, executable, *args],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )

    evaluator = start("es_evaluators", "cartpole_evaluator")
    parameters = {"task": "cartpole/LongDoublePole", "popsize": 4, "episodes": 2,
                  "max_steps": 50, "post_eval_episodes": 2, "max_generations": 2,
                  "runs_dir": str(runs_dir), "run_id": "lookup"}
    ros_args = [arg for name, value in parameters.items() for arg in ("-p", f"{name}:={value}")]
    optimizer = start("es_optimizer", "optimizer", "--ros-args", *ros_args)
    rc_o, out_o = finish(optimizer, timeout=120)
    evaluator.send_signal(signal.SIGINT)
    rc_e, out_e = finish(evaluator)
    assert rc_o == 0 and "finished lookup: 2 generations" in out_o, out_o
    assert rc_e == 0, out_e
    assert (runs_dir / "lookup/checkpoint.pkl").is_file()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
