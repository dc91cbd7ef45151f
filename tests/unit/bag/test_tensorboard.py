"""A run's scalars as TensorBoard events, read back with TensorBoard's own reader
(``EventAccumulator``): every point equals the bag's row, at the budget used as its step.
The bags are written by the recorder's own code from messages serialized by rosbags (a run
through real ROS processes: tests/ros/test_mcap_independent.py)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from test_bag_behaviour import build

from conftest import REPO
from es_optimizer.bag import tensorboard
from es_optimizer.bag.reader import RunRecord, read_run
from es_optimizer.bag.recording import FINAL, GENERATION, STATS, Recording
from es_optimizer.bag.typestore import es_typestore

RUN = "hopper_bullet-openai_es-base-s1"
GENERATIONS = 6
STAMP = 1_700_000_000


def stats_values(g: int, seed: int) -> dict:
    """GenerationStats fields of generation ``g``, distinct per field and generation; σ and
    the post-evaluation are missing (NaN) in some generations, as algorithms and
    post-evaluation intervals leave them."""
    rng = np.random.default_rng(seed * 100 + g)
    post = math.nan if g % 3 == 1 else float(rng.normal(50, 10))
    return dict(
        stamp=build(es_typestore(), "builtin_interfaces/msg/Time", sec=STAMP + 7 * g,
                    nanosec=250_000_000),
        steps_used=1234 * (g + 1), step_budget=1234 * GENERATIONS,
        fitness=rng.normal(size=4), fitness_best=float(rng.normal(60, 5)),
        fitness_mean=float(rng.normal(20, 5)), fitness_best_ever=float(70 + g),
        centre_fitness=float(rng.normal(30, 5)), post_eval_fitness=post,
        post_eval_best=float(40 + g), behaviour_names=["distance_m", "steps"],
        post_eval_behaviour=np.array([math.nan, math.nan] if math.isnan(post)
                                     else [rng.uniform(0, 3), 1000.0]),
        centre_abs_weight_mean=float(rng.uniform(0, 1)),
        best_abs_weight_mean=float(rng.uniform(0, 1)),
        sigma_mean=math.nan if g == 0 else 0.02 / (g + 1), evaluators_alive=2 + g % 2,
        generation_wall_s=float(rng.uniform(1, 2)), eval_seconds=float(rng.uniform(0, 1)),
        env_steps_per_s=float(rng.uniform(1e3, 1e4)))


def record_run(runs_dir, run_id: str, seed: int = 1) -> RunRecord:
    store = es_typestore()
    rec = Recording(runs_dir, run_id=run_id, settle_s=0.0)
    t = STAMP * 10**9
    for g in range(GENERATIONS):
        for topic, typename, values in (
                (GENERATION, "es_interfaces/msg/Generation", {}),
                (STATS, "es_interfaces/msg/GenerationStats", stats_values(g, seed))):
            t += 10**6
            msg = build(store, typename, run_id=run_id, generation=g, algorithm="openai_es",
                        **values)
            rec.feed(topic, store.serialize_cdr(msg, typename), t)
    msg = build(store, "es_interfaces/msg/FinalTest", run_id=run_id, generation=4,
                episode_returns=np.array([5.0, 7.0]), behaviour_names=["distance_m"],
                behaviour=np.array([2.5]), abs_weight_mean=0.25, num_params=10)
    rec.feed(FINAL, store.serialize_cdr(msg, "es_interfaces/msg/FinalTest"), t + 10**6)
    rec.close()
    return read_run(runs_dir / run_id / "bag", arrays=False)


def read_back(directory) -> EventAccumulator:
    events = EventAccumulator(str(directory), size_guidance={"scalars": 0})
    events.Reload()
    return events


def assert_events_equal_rows(events: EventAccumulator, run: RunRecord) -> None:
    """Each tag's points are the rows' finite values (float32, as TensorBoard keeps them) at
    each row's budget used, with the row's wall time; tags that never have a value are absent."""
    expected = {tag: [(row, getattr(row, name)) for row in run.rows]
                for tag, name in tensorboard.SCALARS}
    for name in run.behaviour_names:
        expected[tensorboard.BEHAVIOUR + name] = list(zip(run.rows, run.post_eval_measure(name),
                                                         strict=True))
    expected = {tag: [(row, v) for row, v in points if math.isfinite(v)]
                for tag, points in expected.items()}
    expected = {tag: points for tag, points in expected.items() if points}
    assert sorted(events.Tags()["scalars"]) == sorted(expected)
    for tag, points in expected.items():
        got = events.Scalars(tag)
        assert [e.step for e in got] == [row.steps_used for row, _ in points], tag
        assert [e.value for e in got] == [float(np.float32(v)) for _, v in points], tag
        np.testing.assert_allclose([e.wall_time for e in got], [row.stamp for row, _ in points],
                                   rtol=0, atol=1e-6, err_msg=tag)


def test_events_read_back_equal_the_bags_rows(tmp_path):
    run = record_run(tmp_path / "runs", RUN)
    assert len(run.rows) == GENERATIONS and run.behaviour_names == ("distance_m", "steps")
    written = tensorboard.write_run(run, tmp_path / "tb")
    assert written == tmp_path / "tb" / RUN
    events = read_back(written)
    assert_events_equal_rows(events, run)
    # what the rows leave out is left out: σ of generation 0, the missing post-evaluations
    assert [e.step for e in events.Scalars("search/sigma_mean")] == [1234 * g for g in
                                                                     range(2, 7)]
    assert len(events.Scalars("reward/post_eval")) == GENERATIONS - 2
    assert len(events.Scalars("behaviour/distance_m")) == GENERATIONS - 2
    # written again, the run is drawn once: the earlier event file is replaced
    tensorboard.write_run(run, tmp_path / "tb")
    assert len(list(written.glob("events.out.tfevents.*"))) == 1
    assert_events_equal_rows(read_back(written), run)


def test_es_inspect_writes_the_run_and_refuses_a_file_as_the_directory(tmp_path):
    run = record_run(tmp_path / "runs", RUN)
    bag = tmp_path / "runs" / RUN / "bag"
    command = [sys.executable, "-m", "es_optimizer.inspect_cli", str(bag)]
    result = subprocess.run([*command, "--tensorboard", str(tmp_path / "tb")], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"wrote {tmp_path / 'tb' / RUN} ({GENERATIONS} generations" in result.stdout
    assert_events_equal_rows(read_back(tmp_path / "tb" / RUN), run)
    (tmp_path / "file").write_text("")
    bad = subprocess.run([*command, "--tensorboard", str(tmp_path / "file")], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.strip().splitlines() == [
        f"es-inspect: error: --tensorboard {tmp_path / 'file'} is an existing file; expected a "
        "directory (made if missing) to hold one TensorBoard run per run"]


def test_es_report_writes_one_tensorboard_run_per_cell(tmp_path):
    study = tmp_path / "study"
    cells = [RUN, "hopper_bullet-snes-base-s1"]
    runs = {cell: record_run(study / "runs", cell, seed) for seed, cell in enumerate(cells)}
    (study / "runs" / "notes").mkdir()  # not a cell: not a TensorBoard run
    result = subprocess.run([sys.executable, "-m", "es_optimizer.report_cli", str(study),
                             "--out", str(tmp_path / "report"), "--tensorboard",
                             str(tmp_path / "tb")], cwd=REPO, capture_output=True, text=True,
                            timeout=180)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "tb").iterdir()) == sorted(cells)
    for cell, run in runs.items():
        assert_events_equal_rows(read_back(tmp_path / "tb" / cell), run)
    assert f"tensorboard --logdir {tmp_path / 'tb'}" in result.stdout


def test_es_report_refuses_a_file_as_the_directory(tmp_path):
    (tmp_path / "study" / "runs").mkdir(parents=True)
    (tmp_path / "file").write_text("")
    bad = subprocess.run([sys.executable, "-m", "es_optimizer.report_cli",
                          str(tmp_path / "study"), "--tensorboard", str(tmp_path / "file")],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert f"--tensorboard {tmp_path / 'file'} is an existing file" in bad.stderr
