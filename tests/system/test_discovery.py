"""Every evaluator of a big machine serves: dozens of DDS participants on one domain, discovery
on localhost (docs/scaling.md, "Fast DDS on localhost").

rmw_fastrtps announces a participant to the first 32 participant slots of 127.0.0.1 only, and
Fast DDS gives slots out machine-wide in start order, so two participants that both started
after 32 others never met: es-evolve starts its evaluators before its optimizer, and the
evaluators past the 32nd never got a lease, silently. es_ros2's localhost profile raises the
range to 128. Here 48 evaluators, each a participant of its own (one rclpy Context each, in
one load-generator process: ``benchmarks/load_pool.py --participants``), start before the
optimizer, the 49th participant; every one of them must get leases.
"""

from __future__ import annotations

import numpy as np
import pytest
from peers.system import System

from conftest import REPO, isolated_ros_env
from es_optimizer.evolve_cli import unreached
from es_optimizer.ros import dds

EVALUATORS = 48


def test_the_localhost_profile_announces_to_more_slots_than_there_are_participants_here():
    text = dds.LOCALHOST_PROFILE.read_text()
    assert f"<maxInitialPeersRange>{dds.LOCALHOST_PARTICIPANTS}</maxInitialPeersRange>" in text
    assert dds.LOCALHOST_PARTICIPANTS > EVALUATORS + 1
    assert dds.use_profile({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}) == dds.LOCALHOST_PROFILE
    assert dds.use_profile({"ROS_LOCALHOST_ONLY": "1"}) == dds.LOCALHOST_PROFILE
    assert dds.use_profile({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}) == dds.PROFILE


def test_es_evolve_names_the_evaluators_the_optimizer_never_heard_from():
    assert unreached(4, [2, 4, 3]) == ""
    assert unreached(0, []) == ""
    warning = unreached(40, [30, 32, 31])
    assert "at most 32 of the 40 evaluators" in warning and "--network" in warning


@pytest.mark.slow
def test_forty_eight_evaluator_participants_all_get_leases(tmp_path):
    system = System(tmp_path, isolated_ros_env())
    events = tmp_path / "pool.npz"
    try:
        pool = system.start_script(REPO / "benchmarks/load_pool.py", "--nodes", str(EVALUATORS),
                                   "--participants", "--events", str(events), "--ros-args",
                                   "-p", "capacity:=1", "-p", "wait_s:=0.05", name="pool")
        system.wait_for(pool, f"{EVALUATORS} nodes up", timeout=240)
        params = system.params(task="load/DoublePole", algorithm="openai_es", popsize=96,
                               episodes=1, max_steps=5, max_generations=40,
                               post_eval_episodes=0, final_test_episodes=0, run_id="many",
                               wait_for_recorder=False, log_interval_s=1000.0)
        optimizer = system.optimizer(params)
        assert system.finish(optimizer, timeout=300) == 0, system.log(optimizer)
    finally:
        system.stop_all()
    recorded = np.load(events)
    served = set(recorded["node"][recorded["leased"] == 1].tolist())
    missing = sorted(set(range(EVALUATORS)) - served)
    assert missing == [], f"evaluators {missing} never got a lease:\n{system.log(pool)}"
