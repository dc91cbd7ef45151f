"""The bag reader gives each generation's post-evaluated behaviour (the distance curve of the
paper's Figures 3 and 5) and the study reads the distance of the policy holding the best reward.
The bag is written by the recorder's own code from messages serialized by rosbags: no ROS."""

from __future__ import annotations

import math

import numpy as np

from es_optimizer.bag.reader import read_run
from es_optimizer.bag.recording import FINAL, GENERATION, STATS, Recording
from es_optimizer.bag.typestore import es_typestore
from es_optimizer.study.results import from_record
from es_optimizer.study.spec import parse_run_id

RUN = "hopper-openai_es-standard-s1"


def _default(store, node: int, detail):
    if node == 2:  # a nested message
        return build(store, detail)
    if node == 1:
        kind = detail[0]
        return "" if kind == "string" else False if kind == "bool" else 0
    (inner, sub), size = detail
    if inner == 1 and sub[0] != "string":
        dtype = np.uint8 if sub[0] in ("byte", "char", "uint8") else np.dtype(sub[0])
        return np.zeros(size if node == 3 else 0, dtype=dtype)
    return [_default(store, inner, sub) for _ in range(size if node == 3 else 0)]


def build(store, typename: str, **values):
    """A message of ``typename`` with ``values`` and zero defaults for every other field."""
    msgdef = store.get_msgdef(typename)
    return msgdef.cls(**{name: values[name] if name in values else _default(store, node, det)
                         for name, (node, det) in msgdef.fields})


def write_run(tmp_path, post_eval: list[tuple[float, float, list[float]]], final: bool) -> None:
    store = es_typestore()
    rec = Recording(tmp_path, run_id=RUN, settle_s=0.0)
    t = 1_700_000_000 * 10**9
    for g, (fitness, best, behaviour) in enumerate(post_eval):
        for topic, typename, fields in (
                (GENERATION, "es_interfaces/msg/Generation", {}),
                (STATS, "es_interfaces/msg/GenerationStats", dict(
                    steps_used=1000 * (g + 1), post_eval_fitness=fitness, post_eval_best=best,
                    behaviour_names=["distance_m", "steps"] if behaviour else [],
                    post_eval_behaviour=np.array(behaviour, dtype=np.float64)))):
            t += 10**6
            msg = build(store, typename, run_id=RUN, generation=g, **fields)
            rec.feed(topic, store.serialize_cdr(msg, typename), t)
    if final:
        msg = build(store, "es_interfaces/msg/FinalTest", run_id=RUN, generation=1,
                    episode_returns=np.array([5.0, 7.0]), behaviour_names=["distance_m"],
                    behaviour=np.array([2.5]), abs_weight_mean=0.25, num_params=10)
        rec.feed(FINAL, store.serialize_cdr(msg, "es_interfaces/msg/FinalTest"), t + 10**6)
    rec.close()


def test_reader_gives_each_generations_post_evaluated_behaviour(tmp_path):
    nan = math.nan
    write_run(tmp_path, [(3.0, 3.0, [1.5, 900.0]), (nan, 3.0, []), (5.0, 5.0, [4.0, 1000.0]),
                         (4.0, 5.0, [9.0, 1000.0])], final=True)
    record = read_run(tmp_path / RUN / "bag", arrays=False)
    assert record.behaviour_names == ("distance_m", "steps")
    np.testing.assert_array_equal(record.post_eval_measure("distance_m"), [1.5, nan, 4.0, 9.0])
    np.testing.assert_array_equal(record.post_eval_measure("steps"), [900, nan, 1000, 1000])
    assert np.isnan(record.post_eval_measure("no_such_measure")).all()
    result = from_record(RUN, parse_run_id(RUN), record)
    # the distance follows the policy that holds the best reward: generation 3's champion
    # (distance 9) did not beat generation 2's, so the curve stays at 4
    np.testing.assert_array_equal(result.distance_so_far, [1.5, 1.5, 4.0, 4.0])
    np.testing.assert_array_equal(result.steps, [1000, 2000, 3000, 4000])
    assert result.complete and result.final_fitness == 6.0
    assert result.final_behaviour == {"distance_m": 2.5}


def test_a_run_without_final_test_is_incomplete(tmp_path):
    write_run(tmp_path, [(3.0, 3.0, [1.5, 900.0])], final=False)
    result = from_record(RUN, parse_run_id(RUN), read_run(tmp_path / RUN / "bag"))
    assert not result.complete and result.generations == 1
