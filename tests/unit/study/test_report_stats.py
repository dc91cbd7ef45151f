"""The report's statistics rules on synthetic groups: the bold set, the direction of Table 3's
mark and its Bonferroni families, incomplete runs, impossible significance, Table 2's two
spreads and the per-run CSV. No bags and no ROS: the runs are built in memory."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from es_optimizer.study.figures import panel_bands
from es_optimizer.study.report import render
from es_optimizer.study.results import RunResult
from es_optimizer.study.stats import bold_set, can_be_significant, smallest_p
from es_optimizer.study.tables import LOWER_MARK, WORSE_MARK, table1, table2, table3

TASKS = {"hopper": "mujoco/Hopper", "hopper_bullet": "pybullet/Hopper",
         "humanoid_bullet": "pybullet/Humanoid"}


def run(problem: str, algorithm: str, variant: str, seed: int, final: float, *,
        complete: bool = True, generations: int = 10, popsize: int = 40,
        abs_w: tuple[float, float] = (0.1, 0.2), reward: str = "es") -> RunResult:
    steps = np.linspace(100.0, 100.0 * generations, generations)
    best = np.linspace(0.0, final, generations)
    return RunResult(
        run_id=f"{problem}-{algorithm}-{variant}-s{seed}", problem=problem, algorithm=algorithm,
        variant=variant, seed=seed, task=TASKS[problem], reward=reward, steps=steps,
        best_so_far=best, distance_so_far=best / 100, final_fitness=final if complete else math.nan,
        final_abs_weight=abs_w[0], abs_weight_sd=abs_w[1], final_behaviour={"distance_m": 1.0},
        generations=generations, popsize=popsize, step_budget=1000, num_params=100)


def group(problem: str, algorithm: str, variant: str, values, **kw) -> list[RunResult]:
    return [run(problem, algorithm, variant, i, float(v), **kw) for i, v in enumerate(values, 1)]


def cells_by_column(table, row: int) -> dict[str, object]:
    return dict(zip(table.headers, table.rows[row], strict=True))


def test_the_bold_set_is_every_group_not_significantly_worse_than_the_best():
    rng = np.random.default_rng(3)
    groups = {"best": rng.normal(10, 1, 10), "tied": rng.normal(9.9, 1, 10),
              "worse": rng.normal(5, 1, 10)}
    bold, tests = bold_set(groups)
    assert bold == {"best", "tied"} or bold == {"tied", "best"}
    assert tests["worse"].significantly_lower and not tests["tied"].significant
    results = (group("hopper", "cma_es", "base", groups["tied"])
               + group("hopper", "openai_es", "base", groups["best"])
               + group("hopper", "xnes", "base", groups["worse"]))
    t1, records = table1(results)
    row = cells_by_column(t1, 0)
    assert row["CMA-ES"].bold and row["OpenAI-ES"].bold and not row["xNES"].bold
    assert row["xNES"].mark == WORSE_MARK and not row["CMA-ES"].mark
    assert row["OpenAI-ES"].paper == "3284.11 ± 764.2"  # the paper's value beside ours
    assert {r["algorithm"] for r in records if r["bold"]} == {"cma_es", "openai_es"}


def table3_study(standard, lower, higher, popsize_lower, popsize_same) -> list[RunResult]:
    return (group("hopper_bullet", "openai_es", "standard", standard)
            + group("hopper_bullet", "openai_es", "no_weight_decay", lower)
            + group("hopper_bullet", "openai_es", "no_normalisation", higher)
            + group("hopper_bullet", "openai_es", "popsize_100", popsize_same, popsize=100)
            + group("hopper_bullet", "openai_es", "popsize_200", popsize_same, popsize=200)
            + group("hopper_bullet", "openai_es", "popsize_500", popsize_lower, popsize=500))


def test_table3_marks_only_settings_significantly_lower_than_the_standard():
    rng = np.random.default_rng(4)
    results = table3_study(rng.normal(100, 5, 10), rng.normal(50, 5, 10),
                           rng.normal(200, 5, 10), rng.normal(40, 5, 10),
                           rng.normal(100, 5, 10))
    t3, records = table3(results)
    marks = {row[0]: row[1].mark for row in t3.rows}
    assert marks == {"Standard": "", "No-weight-decay": LOWER_MARK, "No-input-norm.": "",
                     "Popsize = 40": "", "Popsize = 100": "", "Popsize = 200": "",
                     "Popsize = 500": LOWER_MARK}
    by = {r["variant"]: r for r in records if r["setting"] != "Popsize = 40"}
    # higher than the standard: significant two-sided, but not marked
    assert by["no_normalisation"]["p_corrected"] < 0.05 and not by["no_normalisation"]["lower"]
    # two Bonferroni families: the two ablations, the three population sizes run apart
    assert {by[v]["comparisons"] for v in ("no_weight_decay", "no_normalisation")} == {2}
    assert {by[v]["comparisons"] for v in ("popsize_100", "popsize_200", "popsize_500")} == {3}
    assert by["no_weight_decay"]["p_corrected"] == pytest.approx(
        min(1.0, 2 * by["no_weight_decay"]["p_raw"]))
    # the standard's own popsize row is the standard runs, beside the paper's value
    row40 = next(row for row in t3.rows if row[0] == "Popsize = 40")[1]
    assert "the Standard runs" in row40.note and row40.paper == "2293.4 ± 315.5"
    assert row40.text == next(row for row in t3.rows if row[0] == "Standard")[1].text
    assert "two-sided" in t3.notes[0] and "Bonferroni families" in t3.notes[0]


def test_humanoid_popsize_rows_put_the_standard_in_its_own_row():
    rng = np.random.default_rng(5)
    results = (group("humanoid_bullet", "openai_es", "standard", rng.normal(100, 5, 4),
                     popsize=500)
               + group("humanoid_bullet", "openai_es", "popsize_40", rng.normal(10, 5, 4)))
    t3, _ = table3(results)
    rows = {row[0]: row[1] for row in t3.rows}
    assert set(rows) == {"Standard", "Popsize = 40", "Popsize = 500"}
    assert "the Standard runs" in rows["Popsize = 500"].note
    assert rows["Popsize = 40"].paper == "176.2 ± 285.7"


def test_incomplete_runs_are_left_out_of_tables_curves_and_counts():
    results = [*group("hopper", "openai_es", "base", [10, 11, 12]),
               run("hopper", "openai_es", "base", 4, 0.0, complete=False, generations=3)]
    bands = panel_bands(results, "reward", lambda r: r.algorithm)
    band = bands["hopper"]["openai_es"]
    assert band.runs == 3
    assert band.steps[-1] == pytest.approx(1000.0)  # not cut at the incomplete run's 300
    _, records = table1(results)
    assert records[0]["n"] == 3 and records[0]["mean"] == pytest.approx(11.0)


def test_where_group_sizes_make_significance_impossible_the_report_says_so():
    assert smallest_p(3, 3) == pytest.approx(0.1)
    assert not can_be_significant(3, 3, 1) and can_be_significant(5, 5, 3)
    assert smallest_p(5, 5) == pytest.approx(2 / 252)  # exact: 2 of the C(10, 5) orderings
    assert can_be_significant(5, 5, 6) and not can_be_significant(5, 5, 7)
    small = group("hopper", "openai_es", "base", [1, 2, 3]) + group("hopper", "xnes", "base",
                                                                    [7, 8, 9])
    t1, _ = table1(small)
    assert any("no difference can be significant" in n and "3 against 3" in n for n in t1.notes)
    rng = np.random.default_rng(6)
    large = (group("hopper", "openai_es", "base", rng.normal(0, 1, 10))
             + group("hopper", "xnes", "base", rng.normal(0, 1, 10)))
    t1, _ = table1(large)
    assert not any("no difference can be significant" in n for n in t1.notes)


def test_table2_shows_the_sd_over_runs_and_the_spread_over_weights():
    weights = [np.array([0.0, 0.2, 0.4, 0.6]), np.array([1.0, 1.0, 1.4, 1.8])]
    results = [run("hopper", "openai_es", "base", i, 1.0,
                   abs_w=(float(w.mean()), float(w.std())))
               for i, w in enumerate(weights, 1)]
    results = [r.__class__(**{**r.__dict__, "num_params": 4}) for r in results]
    t2, records = table2(results)
    pooled = np.concatenate(weights)
    assert records[0]["mean_abs_w"] == pytest.approx(pooled.mean())
    assert records[0]["sd_over_weights"] == pytest.approx(pooled.std())
    assert records[0]["sd_over_runs"] == pytest.approx(np.std([0.3, 1.3], ddof=1))
    assert "(runs)" in t2.rows[0][1].text and "(weights)" in t2.rows[0][1].text
    assert t2.rows[0][1].paper == "0.169 ± 0.149"


def test_the_per_run_csv_holds_every_run(tmp_path):
    results = [*group("hopper", "openai_es", "base", [10, 11]),
               run("hopper", "openai_es", "base", 3, 0.0, complete=False)]
    render(results, [], "synthetic", "memory", tmp_path)
    rows = list(csv.DictReader((tmp_path / "runs.csv").read_text().splitlines()))
    assert [(r["run_id"], r["seed"], r["complete"]) for r in rows] == [
        ("hopper-openai_es-base-s1", "1", "True"), ("hopper-openai_es-base-s2", "2", "True"),
        ("hopper-openai_es-base-s3", "3", "False")]
    assert [float(r["final_test_reward"]) for r in rows[:2]] == [10.0, 11.0]
    assert rows[2]["final_test_reward"] == "" and rows[0]["distance_m"] == "1.0"
    assert rows[2]["selection_reward"] == rows[2]["best_generation"] == ""  # incomplete
    text = (tmp_path / "report.md").read_text()
    assert "2 complete runs of 3" in text and "hopper-openai_es-base-s3" in text
