"""A ROS 2 installation's own Python finds and starts what pip installed, given only
``<prefix>/share/es_ros2/local_setup.bash`` (the ROS-native path of docs/toolchain.md).

On a machine with ROS 2 Jazzy from apt, ``ros2`` runs under the system Python, which never
reads the environment's .pth files. The test plays that machine with /usr/bin/python3 (no
ROS, no numpy) and a stand-in for /opt/ros/jazzy: a prefix whose Python directory holds the
distro's pure-Python ament_index_python and an ``rclpy`` that cannot load (the distro's is
built for another Python), and whose lib/ holds a ``librcl.so`` without a single symbol.
Everything the processes see is that distro's variables, a minimal base and what the file
exports; a launcher that let the distro's PYTHONPATH or libraries reach the environment's
interpreter would fail to start its node.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import ament_index_python
import pytest
import ros2run_like

from conftest import REPO

SYSTEM_PYTHON = Path("/usr/bin/python3")
PREFIX = Path(sys.prefix)
SETUP_DIR = PREFIX / "share/es_ros2"
SHELL_NOISE = {"PWD", "OLDPWD", "SHLVL", "_"}  # what bash and sh set of their own accord

pytestmark = pytest.mark.skipif(
    not SYSTEM_PYTHON.is_file() or SYSTEM_PYTHON.resolve() == Path(sys.executable).resolve(),
    reason="needs a Python outside the environment at /usr/bin/python3",
)


@pytest.fixture
def distro(tmp_path) -> dict[str, str]:
    """A stand-in ROS 2 distro prefix and the variables its setup.bash would export."""
    root = tmp_path / "opt_ros_jazzy"
    python_dir = root / "lib/python3.12/site-packages"  # Ubuntu 24.04's Jazzy
    shutil.copytree(Path(ament_index_python.__file__).parent, python_dir / "ament_index_python")
    (python_dir / "rclpy").mkdir()
    (python_dir / "rclpy/__init__.py").write_text(
        "raise ImportError('the distro rclpy, built for another Python, was imported')\n"
    )
    compiler = shutil.which("cc") or pytest.skip("needs a C compiler for the stand-in librcl.so")
    subprocess.run(
        [compiler, "-shared", "-o", str(root / "lib/librcl.so"), "-x", "c", "/dev/null"],
        check=True,
    )
    (root / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (root / "share/ament_index/resource_index/packages/rclpy").write_text("")
    return {
        "PATH": "/usr/bin:/bin",
        "HOME": str(Path.home()),
        "AMENT_PREFIX_PATH": str(root),
        "PYTHONPATH": str(python_dir),
        "LD_LIBRARY_PATH": str(root / "lib"),
        "ROS_DISTRO": "jazzy",
    }


def sourced(base: dict[str, str], script: str, shell: str = "bash") -> dict[str, str]:
    """The environment after ``script`` ran in ``shell`` started with exactly ``base``
    (subprocess's env= is ``env -i``), without the shell's own bookkeeping variables."""
    out = subprocess.run(
        [shell, "-c", f"{script} && env -0"], env=base, capture_output=True, check=True
    ).stdout.decode()
    pairs = (entry.split("=", 1) for entry in out.split("\0") if entry)
    return {name: value for name, value in pairs if name not in SHELL_NOISE}


def on_test_domain(env: dict[str, str], ros_env: dict[str, str]) -> dict[str, str]:
    """``env`` with the test's DDS settings (its private domain, UDP only: tests/conftest.py)."""
    return {**env, **{name: value for name, value in ros_env.items()
                      if name.startswith(("ROS_", "RMW_", "FASTDDS_"))
                      or name == "PYTHONUNBUFFERED"}}


def test_the_file_appends_the_prefix_once_and_nothing_else(distro):
    bash_file = SETUP_DIR / "local_setup.bash"
    once = sourced(distro, f". '{bash_file}'")
    assert once == {**distro, "AMENT_PREFIX_PATH": f"{distro['AMENT_PREFIX_PATH']}:{PREFIX}"}
    assert sourced(distro, f". '{bash_file}' && . '{bash_file}'") == once
    sh_file = SETUP_DIR / "local_setup.sh"
    posix = f"ES_ROS2_PREFIX='{PREFIX}' && . '{sh_file}' && . '{sh_file}'"
    assert sourced(distro, posix, shell="sh") == once
    bare = {"PATH": "/usr/bin:/bin", "HOME": distro["HOME"]}
    assert sourced(bare, f". '{bash_file}'") == {**bare, "AMENT_PREFIX_PATH": str(PREFIX)}


@pytest.mark.parametrize(
    ("assignment", "named"),
    [("", "ES_ROS2_PREFIX is not set"), ("ES_ROS2_PREFIX=/usr; ", "ES_ROS2_PREFIX=/usr holds")],
)
def test_sh_without_the_prefix_refuses_in_one_line(assignment, named):
    result = subprocess.run(
        ["sh", "-c", f"{assignment}. '{SETUP_DIR / 'local_setup.sh'}'; echo rc=$?"],
        env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True,
    )
    assert result.stdout.strip() == "rc=2"
    assert len(result.stderr.splitlines()) == 1 and named in result.stderr, result.stderr


def test_a_distro_python_finds_and_starts_the_executables(distro, ros_env, tmp_path):
    """/usr/bin/python3 with the distro's ament_index_python resolves every executable of
    packaging/ros_executables.txt as ros2run does, and the resolved optimizer and evaluator
    run a two-generation evolution together."""
    env = on_test_domain(sourced(distro, f". '{SETUP_DIR / 'local_setup.bash'}'"), ros_env)
    lookup = [str(SYSTEM_PYTHON), ros2run_like.__file__]

    def system_python(*args: str) -> str:
        return subprocess.run(
            [str(SYSTEM_PYTHON), *args], env=env, capture_output=True, text=True, check=True
        ).stdout

    where = system_python(
        "-c", "import ament_index_python as a, sys; print(a.__file__, sys.prefix)"
    )
    assert where.split() == [
        str(Path(distro["PYTHONPATH"]) / "ament_index_python/__init__.py"), "/usr"
    ]
    resolved = json.loads(system_python(lookup[1], "--list"))
    assert resolved == {
        f"{package} {executable}": str(PREFIX / "lib" / package / executable)
        for package, executable, _ in ros2run_like.listed_executables()
    }
    ros2run_like.two_generation_run(lookup, env, tmp_path)


CONSOLE_SCRIPTS = ("es-evolve", "es-experiment", "es-inspect", "es-report", "es-replay",
                   "es-test")


def sourced_shell(distro: dict[str, str], ros_env: dict[str, str]) -> dict[str, str]:
    """A shell where the distro's setup.bash was sourced (this environment's bin/ on PATH, as
    after activating it) on the test's private DDS domain."""
    return on_test_domain({**distro, "PATH": f"{PREFIX / 'bin'}:{distro['PATH']}"}, ros_env)


@pytest.mark.parametrize("script", CONSOLE_SCRIPTS)
def test_the_console_scripts_start_in_a_shell_with_the_distro_sourced(distro, ros_env, script):
    result = subprocess.run([str(PREFIX / "bin" / script), "--help"],
                            env=sourced_shell(distro, ros_env), capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "usage:" in result.stdout
    assert "a ROS 2 distro is sourced in this shell" in result.stderr


def test_es_evolve_runs_in_a_shell_with_the_distro_sourced(distro, ros_env, tmp_path):
    """Its nodes are started by the environment's interpreter: with the distro's PYTHONPATH
    and libraries left in, the optimizer would import the distro's rclpy and fail."""
    result = subprocess.run(
        [str(PREFIX / "bin/es-evolve"), str(REPO / "params/double_pole.yaml"), "--evaluators",
         "1", "popsize:=4", "episodes:=2", "post_eval_episodes:=2", "max_steps:=50",
         "max_generations:=2", f"runs_dir:={tmp_path / 'runs'}", "run_id:=sourced"],
        cwd=tmp_path, env=sourced_shell(distro, ros_env), capture_output=True, text=True,
        timeout=300)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    assert "finished sourced: 2 generations" in out


def test_a_shell_without_a_distro_is_left_as_it_is(tmp_path):
    from es_optimizer.ros.foreign import without_foreign_ros

    env = {"PATH": "/usr/bin", "PYTHONPATH": str(tmp_path), "LD_LIBRARY_PATH": str(tmp_path)}
    assert without_foreign_ros(env) == env
