"""es_ros2's Fast DDS profile: chosen before DDS starts unless the user named one, valid for
Fast DDS, and used by every es process."""

from __future__ import annotations

import re

from conftest import REPO, finish, python_process
from es_optimizer.ros import dds

START_A_NODE = """
import rclpy
from std_msgs.msg import String
from es_optimizer.ros import dds
dds.init()
node = rclpy.create_node("profile_check")
node.create_publisher(String, "x", 10)  # a data writer: the profile's kind
print("started", flush=True)
"""


def test_the_profile_is_chosen_only_where_the_user_named_none():
    environ: dict[str, str] = {}
    assert dds.use_profile(environ) == dds.PROFILE
    assert environ == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(dds.PROFILE)}
    for variable in dds.PROFILE_VARIABLES:
        users = {variable: "/etc/my_profile.xml"}
        assert dds.use_profile(users).as_posix() == "/etc/my_profile.xml"
        assert users == {variable: "/etc/my_profile.xml"}


def test_fast_dds_reads_the_profile_without_an_error(ros_env, tmp_path):
    """``ros_env`` keeps discovery on localhost: this reads the localhost profile."""
    assert dds.discovery_is_local(ros_env)
    rc, out = finish(python_process(["-c", START_A_NODE], ros_env), timeout=60)
    assert rc == 0 and "started" in out, out
    assert "XMLPARSER" not in out and "Error" not in out, out
    # The check above can fail: a misspelt element is reported by Fast DDS on the output.
    broken = tmp_path / "broken.xml"
    broken.write_text(dds.PROFILE.read_text().replace("heartbeatPeriod", "heartbeatPerod"))
    rc, out = finish(python_process(["-c", START_A_NODE], {
        **ros_env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(broken)}), timeout=60)
    assert "XMLPARSER" in out and "heartbeatPerod" in out, out


def test_both_profiles_set_a_heartbeat_period_of_a_tenth_of_a_second():
    for profile in (dds.PROFILE, dds.LOCALHOST_PROFILE):
        text = profile.read_text()
        period = re.search(r"<heartbeatPeriod>\s*<sec>(\d+)</sec>\s*<nanosec>(\d+)</nanosec>",
                           text)
        assert period is not None and (int(period[1]), int(period[2])) == (0, 100_000_000)
        assert 'is_default_profile="true"' in text


def test_every_es_process_starts_ros_through_the_profile():
    """No es program calls ``rclpy.init`` itself: each goes through ``dds.init``."""
    direct = [f"{path.relative_to(REPO)}:{number}"
              for folder in ("es_optimizer", "es_evaluators", "es_tasks", "benchmarks")
              for path in sorted((REPO / folder).rglob("*.py"))
              for number, line in enumerate(path.read_text().splitlines(), 1)
              if "rclpy.init(" in line and path != REPO / "es_optimizer/ros/dds.py"]
    assert direct == [], direct
