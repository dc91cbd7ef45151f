"""Start ROS 2 with es_ros2's Fast DDS profile (``fastdds_profile.xml`` beside this module).

Fast DDS repairs a lost sample only after the writer's next periodic heartbeat, 3 s by default.
Large es messages (a generation's centre to every evaluator, post-evaluation genomes to ten at
once) lose fragments routinely on one machine and on a LAN, and every loss stalled a generation
by 3 s (docs/scaling.md, "Lost samples and heartbeats"). The profile makes it 0.1 s. Fast DDS
reads the profile file named by an environment variable when DDS starts, so every es process
calls :func:`init` instead of ``rclpy.init``. A profile of the user's own (either variable set)
is left in charge: it must then set the heartbeat period itself (docs/scaling.md shows how).

Where discovery stays on the machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, or the older
``ROS_LOCALHOST_ONLY=1``), rmw_fastrtps announces each participant to 32 participant slots of
127.0.0.1 only, so a machine's 33rd process and later ones never met (docs/scaling.md, "Fast
DDS on localhost"): there the profile is ``fastdds_profile_localhost.xml``, which raises that
to :data:`LOCALHOST_PARTICIPANTS`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from pathlib import Path
from typing import Any

import rclpy

from es_optimizer.ros import parent

PROFILE = Path(__file__).with_name("fastdds_profile.xml")
LOCALHOST_PROFILE = Path(__file__).with_name("fastdds_profile_localhost.xml")
#: Participants one machine's processes can have in all and still discover each other on
#: localhost: ``maxInitialPeersRange`` of the localhost profile (rmw_fastrtps's own: 32).
LOCALHOST_PARTICIPANTS = 128
#: The variables Fast DDS 2 (Jazzy's) and Fast DDS 3 read the default profile file from.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def discovery_is_local(environ: Mapping[str, str] = os.environ) -> bool:
    """Whether rmw_fastrtps keeps discovery on this machine (its LOCALHOST range)."""
    return (environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST"
            or environ.get("ROS_LOCALHOST_ONLY") == "1")


def use_profile(environ: MutableMapping[str, str] = os.environ) -> Path | None:
    """Name es_ros2's profile in ``environ`` (the localhost one where discovery stays on the
    machine) unless one of the user's is named there; return the profile file Fast DDS will
    read (None: Fast DDS's defaults, where an install lost the file). Child processes inherit
    the choice."""
    for name in PROFILE_VARIABLES:
        if environ.get(name):
            return Path(environ[name])
    profile = LOCALHOST_PROFILE if discovery_is_local(environ) else PROFILE
    if not profile.is_file():
        return None
    environ[PROFILE_VARIABLES[0]] = str(profile)
    return profile


def init(**kwargs: Any) -> None:
    """``rclpy.init(**kwargs)`` with the profile chosen first (:func:`use_profile`), and the
    node set to stop with the es-evolve or es-experiment that started it
    (:func:`es_optimizer.ros.parent.follow`)."""
    use_profile()
    parent.follow()
    rclpy.init(**kwargs)
