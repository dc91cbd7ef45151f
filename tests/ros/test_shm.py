"""Stale Fast DDS shared memory: what a SIGKILL leaves is found and removed, what a live
participant uses is left alone, and a run starts and completes over a /dev/shm full of it.

These tests use Fast DDS's shared-memory transport (the other tests keep it off, see
tests/conftest.py). Files are made stale the way a crash makes them: their process is killed,
and their times are set an hour back, the age a later run meets them at (the cleaner leaves
files younger than its grace period alone, as their maker may be between creating and mapping
them).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO, isolated_ros_env
from es_optimizer.ros import shm

ES_EVOLVE = str(Path(sys.prefix) / "bin/es-evolve")
NODE = ("import rclpy, time; from rclpy.node import Node; rclpy.init(); node = Node('{name}'); "
        "print('up', flush=True); time.sleep(60)")


def shm_env() -> dict[str, str]:
    env = isolated_ros_env()
    env.pop("FASTDDS_BUILTIN_TRANSPORTS")  # Fast DDS's defaults: shared memory on one host
    return env


def fastdds_files() -> set[str]:
    return {name for name in os.listdir(shm.SHM_DIR) if shm.group_of(name) is not None}


def age(names: set[str], seconds: float = 3600.0) -> None:
    past = time.time() - seconds
    for name in names:
        with contextlib.suppress(FileNotFoundError):  # its process may have removed it
            os.utime(shm.SHM_DIR / name, (past, past))


def start_node(env: dict[str, str], name: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", NODE.format(name=name)], env=env,
                            stdout=subprocess.PIPE, text=True)


def fake_stale_groups(count: int) -> set[str]:
    """``count`` segment groups and ``count`` port groups as a crash leaves them (ports in
    6000–6999, which no participant opens: Fast DDS's ports start at 7000)."""
    made = set()
    for i in range(count):
        segment = f"fastrtps_{secrets.token_hex(8)}"
        port = f"fastrtps_port{6000 + i}"
        names = [segment, segment + "_el", port, port + "_el", f"sem.{port}_mutex"]
        if i % 3 == 0:
            names.remove(port + "_el")  # a port killed before its lock file existed
        for name in names:
            (shm.SHM_DIR / name).write_bytes(b"\0" * 64)
        made.update(names)
    age(made)
    return made


def test_files_of_a_live_participant_stay_and_those_of_a_killed_one_go():
    before = fastdds_files()
    node = start_node(shm_env(), "live_shm")
    try:
        assert select.select([node.stdout], [], [], 60)[0], "the participant did not start"
        assert node.stdout.readline().strip() == "up"
        mine = fastdds_files() - before
        assert mine, "a participant on shared memory made no file in /dev/shm"
        age(mine)
        stale, _ = shm.stale_groups(grace_s=0.0)
        assert not mine & {p.name for paths in stale.values() for p in paths}, \
            "files of a live participant were taken for stale"
        node.send_signal(signal.SIGKILL)
        node.wait()
        stale, _ = shm.stale_groups(grace_s=0.0)
        found = {p.name for paths in stale.values() for p in paths}
        assert mine & fastdds_files() <= found, "a killed participant's files are not stale"
    finally:
        node.kill()
        node.wait()
    shm.clean()
    assert not mine & fastdds_files()


def test_young_files_and_other_programs_files_are_left_alone(tmp_path):
    young = shm.SHM_DIR / f"fastrtps_{secrets.token_hex(8)}"
    other = shm.SHM_DIR / f"es_ros2_test_{secrets.token_hex(4)}"
    for path in (young, young.with_name(young.name + "_el"), other):
        path.write_bytes(b"\0")
    try:
        age({other.name})
        shm.clean()
        assert young.exists() and other.exists()
    finally:
        for path in (young, young.with_name(young.name + "_el"), other):
            path.unlink(missing_ok=True)


@pytest.mark.parametrize("name, group", [
    ("fastrtps_0123456789abcdef", "segment:0123456789abcdef"),
    ("fastrtps_0123456789abcdef_el", "segment:0123456789abcdef"),
    ("fastrtps_port7413", "port:7413"),
    ("fastrtps_port7413_sl", "port:7413"),
    ("sem.fastrtps_port7413_mutex", "port:7413"),
    ("es_ros2_noise_1_25000000_np2.f32", None),
    ("fastrtps_short", None),
])
def test_file_names_map_to_their_groups(name, group):
    assert shm.group_of(name) == group


def test_a_run_starts_over_stale_shared_memory_and_removes_it(tmp_path):
    """Nodes killed inside their DDS start-up and a /dev/shm full of stale groups: es-evolve
    removes them, says so, and the run completes on shared memory."""
    env = shm_env()
    before = fastdds_files()
    for i in range(3):  # killed as its participant makes its first files, and once it is up
        node = start_node(env, f"killed_{i}")
        known = fastdds_files()
        deadline = time.monotonic() + 60
        while not fastdds_files() - known and time.monotonic() < deadline:
            time.sleep(0.002)
        if i == 2:  # up, unless the half-made files of the first two stall it (Fast DDS's bug)
            select.select([node.stdout], [], [], 30)
        node.send_signal(signal.SIGKILL)
        node.wait()
    killed = fastdds_files() - before
    assert killed, "the killed nodes left nothing to clean"
    age(killed)
    fakes = fake_stale_groups(150)
    try:
        result = subprocess.run(
            [ES_EVOLVE, "params/double_pole.yaml", "--evaluators", "1", "popsize:=10",
             "episodes:=2", "post_eval_episodes:=2", "max_generations:=2",
             f"runs_dir:={tmp_path / 'runs'}", "run_id:=over_stale"],
            cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
        out = result.stdout + result.stderr
        assert result.returncode == 0, out
        assert "finished over_stale: 2 generations" in out
        assert "stale Fast DDS shared-memory group(s)" in out
        assert not (fakes | killed) & set(os.listdir(shm.SHM_DIR)), "stale files remain"
    finally:
        for name in fakes:
            (shm.SHM_DIR / name).unlink(missing_ok=True)


def test_the_cleaner_runs_as_a_module_and_says_what_it_did():
    fakes = fake_stale_groups(2)
    result = subprocess.run([sys.executable, "-m", "es_optimizer.ros.shm"], cwd=REPO,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("removed ") and "in use" in result.stdout
    assert not fakes & set(os.listdir(shm.SHM_DIR))
