"""``es-demo``: start the smoke demo's two processes (optimizer side, evaluator side) on a
localhost-only DDS domain and report whether the evaluator's results arrived intact."""

from __future__ import annotations

import os
import subprocess
import sys


def main() -> int:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    talker = subprocess.Popen([sys.executable, "-m", "es_optimizer.smoke_demo_talker"], env=env)
    listener = subprocess.Popen(
        [sys.executable, "-m", "es_evaluators.smoke_demo_listener"], env=env
    )
    rc_listener, rc_talker = listener.wait(timeout=120), talker.wait(timeout=120)
    return rc_talker or rc_listener


if __name__ == "__main__":
    sys.exit(main())
