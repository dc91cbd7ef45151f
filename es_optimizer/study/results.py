"""One value object per run of a study, read from the run's bag alone.

A run's cell comes from its directory name (``spec.run_id``); everything else from the bag:
the learning curves (best post-evaluated reward so far against the budget used, and the
behaviour — PyBullet's distance toward the target — of the policy that holds that best), and
the result (the FinalTest of the best policy: reward, behaviour, mean |w|; and from the best
Policy itself the spread of |w| over its weights). A run without a final test is *incomplete*:
it is listed, and left out of every table, curve and count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from es_optimizer.bag.reader import BagError, RunRecord, read_run
from es_optimizer.study.spec import parse_run_id

#: The behaviour measure drawn over training and tested across reward functions.
DISTANCE = "distance_m"


@dataclass(frozen=True)
class RunResult:
    run_id: str
    problem: str
    algorithm: str
    variant: str
    seed: int
    task: str
    reward: str  # task_options' reward variant ('' where the task has none)
    steps: np.ndarray  # [g] budget used after each generation
    best_so_far: np.ndarray  # [g] best post-evaluated reward so far
    final_fitness: float  # NaN: no final test (incomplete)
    final_abs_weight: float
    final_behaviour: dict[str, float]
    generations: int
    #: [g] distance of the policy holding the best post-evaluated reward so far (NaN: none)
    distance_so_far: np.ndarray = field(default_factory=lambda: np.zeros(0))
    popsize: int = 0
    budget_unit: str = "steps"
    step_budget: int = 0
    abs_weight_sd: float = math.nan  # sd of |w| over the tested policy's weights
    num_params: int = 0
    #: the score that made the tested policy the run's best (its post-evaluation, or its
    #: training episodes where the run has none) and the generation it came from
    selection_fitness: float = math.nan
    best_generation: int = -1

    @property
    def complete(self) -> bool:
        return math.isfinite(self.final_fitness)


#: What :func:`read_study_runs` gives: (run id, cell, record) of each readable run, and one line
#: for each run directory whose bag cannot be read.
StudyRuns = tuple[list[tuple[str, dict, RunRecord]], list[str]]


def read_study_runs(study_dir: Path) -> StudyRuns:
    """(run id, its cell, its bag's record) of every run of ``study_dir``/runs, in run-id
    order, and one line for each run directory whose bag cannot be read."""
    runs, unreadable = [], []
    for run_dir in sorted((Path(study_dir) / "runs").glob("*")):
        cell = parse_run_id(run_dir.name)
        if cell is None or not run_dir.is_dir():
            continue
        try:
            runs.append((run_dir.name, cell, read_run(run_dir / "bag", arrays=False)))
        except BagError as exc:
            unreadable.append(f"{run_dir.name}: {exc}")
    return runs, unreadable


def results_of(study_runs: StudyRuns) -> tuple[list[RunResult], list[str]]:
    """The results of the runs :func:`read_study_runs` read, and the lines of those it could
    not."""
    runs, unreadable = study_runs
    return [from_record(run_id, cell, record) for run_id, cell, record in runs], unreadable


def from_record(run_id: str, cell: dict, record: RunRecord) -> RunResult:
    rows, test, params = record.rows, record.final_test, record.parameters
    best_so_far = np.array([r.post_eval_best for r in rows], dtype=np.float64)
    return RunResult(
        run_id=run_id, problem=cell["problem"], algorithm=cell["algorithm"],
        variant=cell["variant"], seed=cell["seed"], task=params.get("task", ""),
        reward=reward_of(params.get("task_options")),
        steps=np.array([r.steps_used for r in rows], dtype=np.float64),
        best_so_far=best_so_far,
        distance_so_far=holder_measure(best_so_far, record.post_eval_measure(DISTANCE)),
        final_fitness=test.fitness if test else math.nan,
        final_abs_weight=test.abs_weight_mean if test else math.nan,
        final_behaviour=dict(zip(test.behaviour_names, map(float, test.behaviour),
                                 strict=True)) if test else {},
        generations=len(rows), popsize=int(params.get("popsize", 0)),
        budget_unit=str(params.get("budget_unit", "steps")),
        step_budget=int(params.get("step_budget", 0)),
        abs_weight_sd=_tested_weights_sd(record),
        num_params=int(test.num_params) if test else 0,
        selection_fitness=test.selection_fitness if test else math.nan,
        best_generation=int(test.generation) if test else -1)


def holder_measure(best_so_far: np.ndarray, measure: np.ndarray) -> np.ndarray:
    """[g] the measure of the policy that holds the best-so-far reward at each generation: it
    changes where the best-so-far changes (that generation's champion took it over) and is
    carried forward otherwise; NaN before the first post-evaluation."""
    out = np.full(len(best_so_far), np.nan)
    current, previous = math.nan, math.nan
    for i, best in enumerate(best_so_far):
        if math.isfinite(best) and best != previous:
            current = float(measure[i]) if i < len(measure) else math.nan
        previous = best
        out[i] = current
    return out


def _tested_weights_sd(record: RunRecord) -> float:
    """sd of |w| over the weights of the tested policy: the last best Policy of the bag when
    it is the final test's (same generation), else unknown."""
    best, test = record.best, record.final_test
    if best is None or test is None or best.generation != test.generation or not best.genome.size:
        return math.nan
    return float(np.abs(best.genome.astype(np.float64)).std())


def reward_of(task_options: object) -> str:
    if isinstance(task_options, dict):
        return str(task_options.get("reward", ""))
    return ""


def complete(results: list[RunResult]) -> list[RunResult]:
    """The runs every number and curve is made of."""
    return [r for r in results if r.complete]
