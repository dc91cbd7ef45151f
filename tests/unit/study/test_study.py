"""Study files expand into runs as documented, and es-report's statistics say what synthetic
runs with a known outcome should give."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import REPO
from es_optimizer.evolve_cli import read_params
from es_optimizer.study.spec import StudyError, load_study, parse_run_id, run_id, shard
from es_optimizer.study.stats import bootstrap_band, compare_to_baseline, compare_to_best


def write(tmp_path, text: str):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


def test_shipped_studies_expand_with_the_papers_replication_counts():
    table1 = load_study(REPO / "studies/table1.yaml")
    runs = table1.runs(read_params)
    counts = {p: sum(r.problem == p for r in runs) for p in table1.problems}
    assert counts == {"swimmer": 80, "hopper": 80, "halfcheetah": 80, "walker2d": 80,
                      "humanoid": 20, "double_pole": 200, "foraging": 120}
    assert not [r for r in runs if r.problem == "humanoid" and r.algorithm in ("cma_es", "xnes")]
    table3 = load_study(REPO / "studies/table3.yaml").runs(read_params)
    cells = {(r.problem, r.variant) for r in table3}
    assert {v for _, v in cells} == {"standard", "no_weight_decay", "no_normalisation",
                                     "popsize_40", "popsize_100", "popsize_200", "popsize_500"}
    # the standard's own population size is not run twice (40; HumanoidBullet 500)
    assert ("hopper_bullet", "popsize_40") not in cells
    assert ("hopper_bullet", "popsize_500") in cells
    assert ("humanoid_bullet", "popsize_500") not in cells
    assert ("humanoid_bullet", "popsize_40") in cells
    assert len(table3) == 10 * 6 * 5  # 10 runs of six settings on five problems
    popsize = {r.overrides.get("popsize") for r in table3 if r.variant == "popsize_200"}
    assert popsize == {200} and {r.overrides.get("total_steps") for r in table3
                                 if r.problem == "ant"} == {None}  # the params file's budget
    rewards = load_study(REPO / "studies/rewards.yaml").runs(read_params)
    assert {r.overrides.get("task_options") for r in rewards} == {None, "{reward: rl}"}
    section5 = load_study(REPO / "studies/section5.yaml").runs(read_params)
    assert len(section5) == 5 * 2 * 2 * 10  # robots × algorithms × rewards × seeds
    assert {r.overrides["total_steps"] for r in section5} == {50_000_000}


def test_run_ids_are_a_pure_function_of_the_cell():
    study = load_study(REPO / "studies/table3.yaml", budget_scale=0.01)
    runs = study.runs(read_params)
    assert runs[0].run_id == "hopper_bullet-openai_es-standard-s1"
    assert runs[0].overrides["total_steps"] == 500_000  # 5e7 × 0.01
    assert parse_run_id(runs[1].run_id) == {"problem": "hopper_bullet", "algorithm": "openai_es",
                                            "variant": "no_weight_decay", "seed": 1}
    assert parse_run_id("not-a-study-run") is None
    assert run_id("a", "b", "c", 3) == "a-b-c-s3"
    assert [r.run_id for r in shard(runs, 1, 3)] == [r.run_id for r in runs[1::3]]
    together = sorted(r.run_id for i in range(3) for r in shard(runs, i, 3))
    assert together == sorted(r.run_id for r in runs)


def test_problem_overrides_and_the_scale_compose(tmp_path):
    path = write(tmp_path, f"""
name: t
problems:
  dp: {{params: {REPO}/params/double_pole.yaml, overrides: {{total_steps: 1000}}}}
algorithms: [openai_es]
seeds: 2
overrides: {{episodes: 3}}
""")
    runs = load_study(path, budget_scale=0.5).runs(read_params)
    assert [r.overrides for r in runs] == [
        {"episodes": 3, "total_steps": 500, "algorithm": "openai_es", "seed": s} for s in (1, 2)]


def test_algorithms_with_options_of_their_own_merge_with_the_variants(tmp_path):
    path = write(tmp_path, f"""
name: t
problems: {{hb: {REPO}/params/hopper_bullet.yaml}}
algorithms:
  openai_es: {{}}
  ppo: {{algorithm_options: "{{n_envs: 2}}", total_steps: 4096}}
variants:
  es: {{}}
  rl: {{task_options: "{{reward: rl}}", algorithm_options: "{{torch_threads: 2}}"}}
overrides: {{task_options: "{{reward: es, foo: 1}}", total_steps: 2048}}
""")
    runs = {r.run_id: r.overrides for r in load_study(path).runs(read_params)}
    assert runs["hb-openai_es-es-s1"] == {"task_options": "{reward: es, foo: 1}",
                                          "total_steps": 2048, "algorithm": "openai_es",
                                          "seed": 1}
    assert runs["hb-ppo-es-s1"]["algorithm_options"] == "{n_envs: 2}"  # as written
    assert runs["hb-ppo-es-s1"]["total_steps"] == 4096
    rl = runs["hb-ppo-rl-s1"]
    assert rl["algorithm_options"] == "{n_envs: 2, torch_threads: 2}"
    assert rl["task_options"] == "{foo: 1, reward: rl}"
    assert runs["hb-openai_es-rl-s1"]["algorithm_options"] == "{torch_threads: 2}"
    assert load_study(REPO / "studies/ppo.yaml").algorithms == ["openai_es", "ppo"]


@pytest.mark.parametrize(("text", "message"), [
    ("problems: {}", "'problems' must map problem names"),
    ("problems: {dp: params/nope.yaml}", "params file params/nope.yaml does not exist"),
    ("problems: {Bad-Name: params/double_pole.yaml}", "problem name 'Bad-Name'"),
    ("problems: {dp: params/double_pole.yaml}\nseeds: 0", "seeds must be integers >= 1"),
    ("problems: {dp: params/double_pole.yaml}\npopulation: 3", "unknown key(s) ['population']"),
    ("problems: {dp: params/double_pole.yaml}\nbudget_scale: -1", "budget_scale must be > 0"),
    ("problems: {dp: params/double_pole.yaml}\nalgorithms: {ppo: {algorithm: snes}}",
     "its overrides cannot set 'algorithm'"),
    ("problems: {dp: params/double_pole.yaml}\nalgorithms: ppo", "'algorithms' must be a list"),
    ("problems: {dp: params/double_pole.yaml}\nvariants: {a: {task_options: '[1]'}}",
     "task_options must be a YAML mapping"),
])
def test_bad_study_files_are_named(tmp_path, monkeypatch, text, message):
    monkeypatch.chdir(REPO)
    with pytest.raises(StudyError, match=__import__("re").escape(message)):
        load_study(write(tmp_path, text))


def test_groups_that_differ_are_significant_and_identical_ones_are_not():
    rng = np.random.default_rng(0)
    groups = {"good": rng.normal(10.0, 1.0, 20), "bad": rng.normal(5.0, 1.0, 20),
              "same": rng.normal(10.0, 1.0, 20)}
    best, tests = compare_to_best(groups)
    assert best in ("good", "same")
    other = "same" if best == "good" else "good"
    assert tests["bad"].significant and tests["bad"].p_corrected == min(
        1.0, 2 * tests["bad"].p_value)  # Bonferroni over the two comparisons
    assert not tests[other].significant
    constant = compare_to_best({"a": np.ones(5), "b": np.ones(5)})[1]
    assert not next(iter(constant.values())).significant
    ablation = compare_to_baseline(groups["good"], {"bad": groups["bad"],
                                                    "same": groups["same"]})
    assert ablation["bad"].significant and not ablation["same"].significant


def test_bootstrap_band_covers_the_known_mean():
    rng = np.random.default_rng(1)
    steps = np.arange(1.0, 51.0)
    curves = [(steps, 3.0 * steps + rng.normal(0.0, 5.0, steps.size)) for _ in range(30)]
    band = bootstrap_band(curves, points=20)
    truth = 3.0 * np.floor(band.steps)
    inside = (band.low <= truth) & (truth <= band.high)
    assert band.runs == 30 and inside.mean() >= 0.7  # a 90 % interval, 20 points
    assert np.all(band.low <= band.mean) and np.all(band.mean <= band.high)


def _result(column: str, reward: str, values: list[float], distance: list[float]) -> list:
    from es_optimizer.study.results import RunResult

    algorithm, variant = column.split("-")
    return [RunResult(run_id=f"p-{algorithm}-{variant}-s{i}", problem="p", algorithm=algorithm,
                      variant=variant, seed=i, task="pybullet/Hopper", reward=reward,
                      steps=np.array([1.0, 2.0]), best_so_far=np.array([v, v]),
                      final_fitness=v, final_abs_weight=0.1,
                      final_behaviour={"distance_m": d}, generations=2)
            for i, (v, d) in enumerate(zip(values, distance, strict=True), 1)]


def test_rewards_of_different_functions_are_compared_only_within_their_reward():
    from es_optimizer.study.tables import behaviour_table, reward_notes, table1

    results = (_result("openai_es-standard", "es", [10, 11, 12, 13, 14], [5, 6, 7, 8, 9])
               + _result("ppo-standard", "rl", [900, 950, 990, 1000, 1010], [0, 0.1, 0.2, 0, 0])
               + _result("xnes-standard", "es", [1, 2, 3, 2, 1], [1, 1, 2, 1, 1]))
    _, rows = table1(results)
    assert {r["algorithm"] for r in rows if r["bold"]} == {"openai_es", "ppo"}  # one per reward
    assert [r["significantly_worse"] for r in rows if r["algorithm"] == "xnes"] == [True]
    tb, rows_b = behaviour_table(results)
    assert tb.rows[0][:2] == ["HopperBullet", "distance_m"]
    assert {r["column"] for r in rows_b if r["bold"]} == {"OpenAI-ES"}  # one scale: metres
    assert "different rewards" in reward_notes(results)[0]
