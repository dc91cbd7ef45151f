"""The core's records and the messages carry the same fields, so nothing is trimmed silently
on the way to the bag, and the values come back unchanged."""

from __future__ import annotations

import numpy as np

from es_interfaces.msg import GenerationStats, Policy
from es_optimizer.ros import convert
from es_optimizer.run.records import MESSAGE_FIELDS, BestPolicy, StatsRow
from es_tasks.base import Normaliser

ARRAYS = {"fitness", "behaviour_names", "behaviour", "post_eval_behaviour"}
AUTHENTICATION = {"signature"}  # set by the signer (es_optimizer.ros.signing), not a record


def test_stats_row_is_the_scalar_part_of_generation_stats():
    scalars = [f for f in GenerationStats.get_fields_and_field_types()
               if f not in ARRAYS | AUTHENTICATION]
    assert list(MESSAGE_FIELDS) == scalars


def test_stats_row_round_trips_through_the_message():
    values = {name: i + 0.5 for i, name in enumerate(MESSAGE_FIELDS)}
    values.update(run_id="r", algorithm="openai_es", task="cartpole/LongDoublePole",
                  generation=4, steps_used=100, step_budget=1000, evaluators_alive=2,
                  stamp=1_700_000_000.25)
    row = StatsRow(**values)
    msg = convert.stats_msg(row, np.arange(3.0), np.zeros(3), ("a",), np.zeros(1))
    back = StatsRow.from_message(msg, elapsed_s=2.0)
    assert back == StatsRow(**{**values, "elapsed_s": 2.0})


def test_best_policy_round_trips_through_the_message():
    best = BestPolicy(run_id="r", generation=3, task="cartpole/LongDoublePole",
                      task_options={"variant": "eme"}, policy_spec={"type": "recurrent"},
                      obs_dim=3, act_dim=1, genome=np.arange(5, dtype=np.float32),
                      normaliser=Normaliser(np.zeros(3), np.ones(3)), fitness=0.5,
                      behaviour_names=("x",), behaviour=np.array([2.0]),
                      action_low=np.array([-2.0]), action_high=np.array([3.0]))
    msg = convert.policy_msg(best, now_s=10.0)
    covered = {"run_id", "generation", "task", "task_options_yaml", "policy_spec_yaml",
               "obs_dim", "act_dim", "genome", "normalise", "obs_mean", "obs_std", "fitness",
               "behaviour_names", "behaviour", "stamp", "action_low", "action_high"}
    assert covered | AUTHENTICATION == set(Policy.get_fields_and_field_types())
    back = BestPolicy.from_message(msg)
    assert (back.run_id, back.generation, back.task_options, back.policy_spec, back.fitness) == (
        "r", 3, {"variant": "eme"}, {"type": "recurrent"}, 0.5)
    np.testing.assert_array_equal(back.genome, best.genome)
    np.testing.assert_array_equal(back.normaliser.std, best.normaliser.std)
    np.testing.assert_array_equal(back.action_low, [-2.0])
    np.testing.assert_array_equal(back.action_high, [3.0])
    assert back.stamp == 10.0
