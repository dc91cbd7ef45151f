"""The paper's tables from a study's complete runs, each cell beside the paper's value.

- Table 1: final-test reward per problem (and variant) and algorithm, mean ± sd over runs.
  Bold: the paper's rule, every cell not significantly worse than the row's best mean (two-sided
  Mann-Whitney U against the best, Bonferroni over the row's comparisons, the direction read
  from U); † marks the others. Columns that optimise different reward functions are compared
  only within their reward.
- Table 2: mean |w| of the tested policies, with both spreads one could mean by the paper's ±:
  the sd over runs of the runs' mean |w|, and the sd of |w| over all the weights of the best
  individuals (pooled over runs; the one the paper's numbers fit).
- Table 3: the paper's layout (a row per setting, a column per problem): each setting against
  the standard one. Two Bonferroni families per problem: the ablations (every non-popsize
  variant) and the population sizes (the ``popsize_<N>`` variants); the standard's own popsize
  row shows the standard runs. ▼ marks a setting significantly *lower* than the standard
  (two-sided test, lower ranks); a significantly higher one gets no mark.
- The behaviour table: the final test's behaviour measures (PyBullet's distance toward the
  target), the comparison across reward functions, with Table 1's rule.
Where group sizes make significance impossible, a note says so.
"""

from __future__ import annotations

import html
import math
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from es_optimizer.study import paper
from es_optimizer.study.results import RunResult, complete
from es_optimizer.study.stats import ALPHA, Comparison, bold_set, compare_to_baseline, smallest_p

#: Variant names taken as the standard setting of Table 3, in order of preference.
BASELINES = ("standard", "base", "default")
LOWER_MARK = "▼"
WORSE_MARK = "†"


@dataclass
class Cell:
    """One table cell: our value, its marks, and the paper's value beside it."""

    text: str = ""
    bold: bool = False
    mark: str = ""
    note: str = ""
    paper: str = ""

    def markdown(self) -> str:
        core = f"**{self.text}**" if self.bold and self.text else self.text
        parts = [core + (f" {self.mark}" if self.mark else "")] if core else []
        parts += [self.note] if self.note else []
        parts += [f"*paper {self.paper}*"] if self.paper else []
        return " · ".join(parts)

    def html(self) -> str:
        core = html.escape(self.text)
        core = f"<b>{core}</b>" if self.bold and self.text else core
        parts = [core + (f" {html.escape(self.mark)}" if self.mark else "")] if core else []
        parts += [html.escape(self.note)] if self.note else []
        parts += [f"<i>paper {html.escape(self.paper)}</i>"] if self.paper else []
        return " · ".join(parts)


@dataclass
class Table:
    title: str
    headers: list[str]
    rows: list[list[Cell | str]]
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        def text(c: Cell | str) -> str:
            return c.markdown() if isinstance(c, Cell) else c

        lines = [f"### {self.title}", "", "| " + " | ".join(self.headers) + " |",
                 "|" + "---|" * len(self.headers)]
        lines += ["| " + " | ".join(text(c) for c in row) + " |" for row in self.rows]
        return "\n".join(lines + [""] + [f"- {n}" for n in self.notes])

    def html(self) -> str:
        def text(c: Cell | str) -> str:
            return c.html() if isinstance(c, Cell) else html.escape(c)

        head = "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in self.headers) + "</tr>"
        body = "".join("<tr>" + "".join(f"<td>{text(c)}</td>" for c in row) + "</tr>"
                       for row in self.rows)
        notes = "".join(f"<li>{html.escape(n)}</li>" for n in self.notes)
        return (f"<h3>{html.escape(self.title)}</h3><table>{head}{body}</table>"
                + (f"<ul>{notes}</ul>" if notes else ""))



def _test_fields(test: Comparison | None) -> dict[str, Any]:
    """A cell's test as CSV fields (empty where the cell was not tested)."""
    return {"p_corrected": test.p_corrected if test else "",
            "significance_possible": test.possible if test else ""}


def _paper_fields(reported: tuple[float, float] | None, sd_name: str = "paper_sd"
                  ) -> dict[str, Any]:
    """The paper's value of a cell as CSV fields (empty where the paper has none)."""
    return {"paper_mean": reported[0] if reported else "",
            sd_name: reported[1] if reported else ""}

def fmt(x: float) -> str:
    return f"{x:.4g}" if math.isfinite(x) else "-"


def mean_sd(values: np.ndarray) -> tuple[float, float]:
    values = np.asarray(values, dtype=np.float64)
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else math.nan


def _pm(values: np.ndarray) -> str:
    mean, sd = mean_sd(values)
    return f"{fmt(mean)} ± {fmt(sd)} (n={len(values)})"


def problem_labels(results: list[RunResult]) -> dict[str, str]:
    """The paper's name of each problem's task; a problem key beside it where two problems of
    the study run one task."""
    task_of = {r.problem: r.task for r in results}
    names = {p: paper.task_name(t) for p, t in task_of.items()}
    shared = {n for n in names.values() if list(names.values()).count(n) > 1}
    return {p: f"{n} ({p})" if n in shared else n for p, n in names.items()}


def ordered_problems(results: list[RunResult]) -> list[str]:
    task_of = {r.problem: r.task for r in results}
    return sorted(task_of, key=lambda p: (paper.task_order(task_of[p]), p))


def column_label(algorithm: str, variant: str, several_variants: bool) -> str:
    name = paper.algorithm_name(algorithm)
    return f"{name}, {paper.variant_name(variant)}" if several_variants else name


def impossible_note(where: str, tests: dict[str, Comparison], sizes: dict[str, tuple[int, int]]
                    ) -> str | None:
    """A sentence for a family whose group sizes cannot reach significance, else None."""
    if not tests or any(t.possible for t in tests.values()):
        return None
    k = next(iter(tests.values())).comparisons
    pairs = sorted({sizes[key] for key in tests})
    listing = ", ".join(f"{a} against {b}" for a, b in pairs)
    best_p = min(min(1.0, smallest_p(a, b) * k) for a, b in pairs)
    return (f"{where}: with {listing} runs and {k} comparison{'s' if k > 1 else ''}, the "
            f"smallest corrected p any outcome can give is {best_p:.3g} ≥ {ALPHA}: no "
            f"difference can be significant here, so 'not significant' is no finding.")


def _grouped(runs: list[RunResult], value: str) -> dict[tuple[str, str], dict[str, list]]:
    """(problem, variant) -> algorithm -> values."""
    grouped: dict[tuple[str, str], dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        grouped[(r.problem, r.variant)][r.algorithm].append(getattr(r, value))
    return grouped


def _row_order(runs: list[RunResult]) -> list[tuple[str, str]]:
    problems = ordered_problems(runs)
    variants = variant_order({r.variant for r in runs})
    present = {(r.problem, r.variant) for r in runs}
    return [(p, v) for p in problems for v in variants if (p, v) in present]


def variant_order(variants: set[str]) -> list[str]:
    """The standard first, then the paper's ablations, the other variants, the population sizes
    by size."""
    named = list(paper.VARIANT_NAMES)
    return sorted(variants, key=lambda v: (v not in BASELINES, paper.popsize_of(v) is not None,
                                           named.index(v) if v in named else len(named),
                                           paper.popsize_of(v) or 0, v))


def table1(results: list[RunResult]) -> tuple[Table, list[dict]]:
    """Final-test reward per problem (× variant) and algorithm; bold = not significantly worse
    than the row's best, † = significantly worse."""
    runs = complete(results)
    several = len({r.variant for r in runs}) > 1
    labels = problem_labels(runs)
    algorithms = sorted({r.algorithm for r in runs}, key=paper.algorithm_order)
    grouped = _grouped(runs, "final_fitness")
    reward_of = {(r.problem, r.variant, r.algorithm): r.reward for r in runs}
    task_of = {r.problem: r.task for r in runs}
    rows, records, notes = [], [], []
    for problem, variant in _row_order(runs):
        cols = {a: np.array(v) for a, v in grouped[(problem, variant)].items()}
        label = labels[problem] + (f", {paper.variant_name(variant)}" if several else "")
        bold: set[str] = set()
        tests: dict[str, Comparison] = {}
        for reward in sorted({reward_of[(problem, variant, a)] for a in cols}):
            same = {a: v for a, v in cols.items() if reward_of[(problem, variant, a)] == reward}
            found_bold, found = bold_set(same)
            bold |= found_bold
            tests.update(found)
            best = next(a for a in found_bold if a not in found)
            note = impossible_note(label, found, {a: (len(same[a]), len(same[best]))
                                                  for a in found})
            notes += [note] if note else []
        row: list[Cell | str] = [label]
        for a in algorithms:
            values = cols.get(a)
            reported = paper.table1_value(task_of[problem], a) if not several else None
            if values is None:
                row.append(Cell(paper=paper.pm(reported)))
                continue
            test = tests.get(a)
            worse = bool(test and test.significantly_lower)
            row.append(Cell(_pm(values), bold=a in bold, mark=WORSE_MARK if worse else "",
                            paper=paper.pm(reported)))
            mean, sd = mean_sd(values)
            records.append({
                "problem": problem, "task": task_of[problem], "variant": variant,
                "algorithm": a, "reward_function": reward_of[(problem, variant, a)],
                "n": len(values), "mean": mean, "sd": sd, "bold": a in bold,
                "significantly_worse": worse, **_test_fields(test),
                **_paper_fields(reported)})
        rows.append(row)
    notes.insert(0, "Final-test reward of each run's best policy, mean ± sd over the complete "
                    "runs (n). Bold: every cell not significantly worse than the row's best mean; "
                    f"{WORSE_MARK}: worse than it, two-sided Mann-Whitney U with p < {ALPHA} "
                    "after Bonferroni over the row's comparisons, the direction read from U. "
                    "Columns that optimise different reward functions are compared only within "
                    "their reward (their rewards are not one scale).")
    return Table("Table 1 — final-test reward", ["problem", *map(paper.algorithm_name,
                                                                 algorithms)], rows, notes), records


def _pooled_weight_sd(group: list[RunResult]) -> float:
    """sd of |w| over every weight of every run's tested policy (NaN if one run's is unknown)."""
    k = np.array([max(r.num_params, 1) for r in group], dtype=np.float64)
    m = np.array([r.final_abs_weight for r in group])
    s = np.array([r.abs_weight_sd for r in group])
    if not np.isfinite(s).all():
        return math.nan
    grand = float((k * m).sum() / k.sum())
    return float(math.sqrt((k * (s ** 2 + (m - grand) ** 2)).sum() / k.sum()))


def table2(results: list[RunResult]) -> tuple[Table, list[dict]]:
    runs = complete(results)
    several = len({r.variant for r in runs}) > 1
    labels = problem_labels(runs)
    algorithms = sorted({r.algorithm for r in runs}, key=paper.algorithm_order)
    by_cell: dict[tuple[str, str, str], list[RunResult]] = defaultdict(list)
    for r in runs:
        by_cell[(r.problem, r.variant, r.algorithm)].append(r)
    rows, records = [], []
    for problem, variant in _row_order(runs):
        row: list[Cell | str] = [labels[problem] + (f", {paper.variant_name(variant)}"
                                                    if several else "")]
        for a in algorithms:
            group = by_cell.get((problem, variant, a), [])
            task = group[0].task if group else ""
            reported = paper.table2_value(task, a) if group and not several else None
            if not group:
                row.append("")
                continue
            mean, sd_runs = mean_sd(np.array([r.final_abs_weight for r in group]))
            sd_weights = _pooled_weight_sd(group)
            row.append(Cell(f"{fmt(mean)} ± {fmt(sd_runs)} (runs) ± {fmt(sd_weights)} "
                            f"(weights) (n={len(group)})", paper=paper.pm(reported)))
            records.append({"problem": problem, "task": task, "variant": variant,
                            "algorithm": a, "n": len(group), "mean_abs_w": mean,
                            "sd_over_runs": sd_runs, "sd_over_weights": sd_weights,
                            **_paper_fields(reported, "paper_pm")})
        rows.append(row)
    note = ("Mean |w| of each run's tested best policy, averaged over the complete runs (n). "
            "'± … (runs)': the sd over runs of the runs' mean |w|; '± … (weights)': the sd of "
            "|w| over all the weights of the runs' best individuals pooled together. The "
            "paper's ± is most likely the latter: its Humanoid OpenAI-ES 0.11 ± 1.524 over 10 "
            "runs cannot be an sd over runs of non-negative means (it would be at most "
            "0.11 × √10 ≈ 0.35).")
    return Table("Table 2 — mean |w| of the best policies",
                 ["problem", *map(paper.algorithm_name, algorithms)], rows, [note]), records


def baseline_of(variants: set[str]) -> str | None:
    return next((v for v in BASELINES if v in variants), None)


def table3(results: list[RunResult]) -> tuple[Table | None, list[dict]]:
    """Each setting against the standard, in the paper's layout (None: no standard variant)."""
    runs = complete(results)
    baseline = baseline_of({r.variant for r in runs})
    if baseline is None or len({r.variant for r in runs}) < 2:
        return None, []
    problems = ordered_problems(runs)
    labels = problem_labels(runs)
    algorithms = sorted({r.algorithm for r in runs}, key=paper.algorithm_order)
    values: dict[tuple[str, str, str], np.ndarray] = {}
    reward: dict[tuple[str, str, str], str] = {}
    popsize_of_run: dict[tuple[str, str], int] = {}
    for r in runs:
        key = (r.algorithm, r.problem, r.variant)
        values[key] = np.append(values.get(key, np.zeros(0)), r.final_fitness)
        reward[key] = r.reward
        if r.variant == baseline:
            popsize_of_run[(r.algorithm, r.problem)] = r.popsize
    variants = [v for v in variant_order({r.variant for r in runs}) if v != baseline]
    ablations = [v for v in variants if paper.popsize_of(v) is None]
    sizes = sorted({paper.popsize_of(v) for v in variants if paper.popsize_of(v) is not None}
                   | ({n for n in popsize_of_run.values() if n}
                      if any(paper.popsize_of(v) is not None for v in variants) else set()))
    rows: list[list[Cell | str]] = []
    records: list[dict] = []
    notes: list[str] = []
    several = len(algorithms) > 1
    for a in algorithms:
        tests: dict[tuple[str, str], Comparison] = {}
        for problem in problems:
            base = values.get((a, problem, baseline))
            if base is None:
                continue
            for family, members in (("ablation", ablations),
                                    ("popsize", [v for v in variants if v not in ablations])):
                same = {v: values[(a, problem, v)] for v in members if (a, problem, v) in values
                        and reward[(a, problem, v)] == reward[(a, problem, baseline)]}
                found = compare_to_baseline(base, same)
                tests.update({(problem, v): t for v, t in found.items()})
                note = impossible_note(f"{paper.algorithm_name(a)} on {labels[problem]}, "
                                       f"{family} family", found,
                                       {v: (len(same[v]), len(base)) for v in found})
                notes += [note] if note else []
        prefix = f"{paper.algorithm_name(a)}: " if several else ""
        setting_rows = [(baseline, None), *[(v, None) for v in ablations],
                        *[(None, n) for n in sizes]]
        for variant, size in setting_rows:
            name = paper.variant_name(variant) if variant else f"Popsize = {size}"
            row: list[Cell | str] = [prefix + name]
            for problem in problems:
                task = next(r.task for r in runs if r.problem == problem)
                chosen = variant if variant else f"popsize_{size}"
                note = ""
                if variant is None and (a, problem, chosen) not in values \
                        and popsize_of_run.get((a, problem)) == size:
                    chosen, note = baseline, f"the {paper.variant_name(baseline)} runs"
                reported = paper.table3_value(task, variant or f"popsize_{size}")
                vals = values.get((a, problem, chosen))
                if vals is None:
                    row.append(Cell(paper=paper.pm(reported)))
                    continue
                test = tests.get((problem, chosen))
                if chosen != baseline and test is None:
                    note = f"reward {reward[(a, problem, chosen)] or '-'}: not tested"
                lower = bool(test and test.significantly_lower)
                row.append(Cell(_pm(vals), mark=LOWER_MARK if lower else "", note=note,
                                paper=paper.pm(reported)))
                mean, sd = mean_sd(vals)
                records.append({
                    "algorithm": a, "problem": problem, "task": task, "setting": name,
                    "variant": chosen,
                    "family": "" if chosen == baseline else (
                        "ablation" if chosen in ablations else "popsize"),
                    "n": len(vals), "mean": mean, "sd": sd,
                    "baseline_n": len(values.get((a, problem, baseline), [])),
                    "p_raw": test.p_value if test else "",
                    "comparisons": test.comparisons if test else "",
                    "lower": test.lower if test else "",
                    "significantly_lower": lower, **_test_fields(test),
                    **_paper_fields(reported)})
            rows.append(row)
    notes.insert(0, f"Final-test reward, mean ± sd over the complete runs (n). {LOWER_MARK}: "
                    f"significantly lower than {paper.variant_name(baseline)} — a two-sided "
                    f"Mann-Whitney U test with p < {ALPHA} after Bonferroni, whose U puts the "
                    "setting below the standard (a significantly higher setting is not marked). "
                    "Two Bonferroni families per problem: the ablations "
                    f"({', '.join(map(paper.variant_name, ablations)) or 'none'}) and the "
                    "population sizes (every Popsize row run apart from the standard); the "
                    "standard's own popsize row shows the standard runs. The population sizes "
                    "keep the total budget of evaluation steps. A setting that optimises "
                    "another reward than the standard is not tested.")
    headers = ["setting", *[labels[p] for p in problems]]
    return Table(f"Table 3 — settings against {paper.variant_name(baseline)}", headers, rows,
                 notes), records


def behaviour_table(results: list[RunResult]) -> tuple[Table | None, list[dict]]:
    """Each final-test behaviour measure per problem and column, Table 1's rule: the
    comparison across reward functions, whose measures are one scale (metres)."""
    runs = complete(results)
    several = len({r.variant for r in runs}) > 1
    grouped: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    order: dict[str, tuple] = {}
    for r in runs:
        column = column_label(r.algorithm, r.variant, several)
        order[column] = (paper.algorithm_order(r.algorithm), variant_order(
            {x.variant for x in runs}).index(r.variant))
        for measure, value in r.final_behaviour.items():
            grouped[(r.problem, measure)][column].append(value)
    if not grouped:
        return None, []
    labels = problem_labels(runs)
    columns = sorted({c for cols in grouped.values() for c in cols}, key=order.__getitem__)
    rows, records, notes = [], [], []
    problems = ordered_problems(runs)
    for (problem, measure), cols in sorted(grouped.items(),
                                           key=lambda kv: (problems.index(kv[0][0]), kv[0][1])):
        groups = {c: np.array(v) for c, v in cols.items()}
        bold, tests = bold_set(groups)
        best = next(c for c in bold if c not in tests)
        note = impossible_note(f"{labels[problem]}, {measure}", tests,
                               {c: (len(groups[c]), len(groups[best])) for c in tests})
        notes += [note] if note else []
        row: list[Cell | str] = [labels[problem], measure]
        for col in columns:
            if col not in groups:
                row.append("")
                continue
            v, test = groups[col], tests.get(col)
            worse = bool(test and test.significantly_lower)
            row.append(Cell(_pm(v), bold=col in bold, mark=WORSE_MARK if worse else ""))
            mean, sd = mean_sd(v)
            records.append({"problem": problem, "measure": measure, "column": col,
                            "n": len(v), "mean": mean, "sd": sd, "bold": col in bold,
                            "significantly_worse": worse, **_test_fields(test)})
        rows.append(row)
    notes.insert(0, "Behaviour of each run's best policy in its final test (distance_m: metres "
                    "travelled toward the target, the paper's performance of Figures 3 and 5), "
                    "mean ± sd over the complete runs. Bold: every cell not significantly "
                    f"smaller than the row's largest mean; {WORSE_MARK}: smaller, two-sided "
                    f"Mann-Whitney U with p < {ALPHA} after Bonferroni over the row.")
    return Table("Behaviour of the best policies (final test)", ["problem", "measure", *columns],
                 rows, notes), records


def reward_notes(results: list[RunResult]) -> list[str]:
    """One line per problem whose runs optimise different reward functions."""
    runs = complete(results)
    several = len({r.variant for r in runs}) > 1
    labels = problem_labels(runs)
    notes = []
    for problem in ordered_problems(runs):
        rewards = {column_label(r.algorithm, r.variant, several): r.reward for r in runs
                   if r.problem == problem}
        if len(set(rewards.values())) > 1:
            listing = ", ".join(f"{c}: {w or '-'}" for c, w in sorted(rewards.items()))
            notes.append(f"{labels[problem]}: the runs optimise different rewards ({listing}); "
                         "their reward values are not one scale — rewards are compared within "
                         "a reward, and across rewards by the behaviour table.")
    return notes


def run_records(results: list[RunResult]) -> list[dict]:
    """One row per run, complete or not: what every test above is computed from."""
    measures = sorted({m for r in results for m in r.final_behaviour})
    out = []
    for r in sorted(results, key=lambda r: r.run_id):
        out.append({
            "run_id": r.run_id, "problem": r.problem, "task": r.task, "algorithm": r.algorithm,
            "variant": r.variant, "seed": r.seed, "reward_function": r.reward,
            "popsize": r.popsize, "complete": r.complete, "generations": r.generations,
            "budget_used": int(r.steps[-1]) if len(r.steps) else 0,
            "budget": r.step_budget, "budget_unit": r.budget_unit,
            "final_test_reward": r.final_fitness if r.complete else "",
            "selection_reward": r.selection_fitness if r.complete else "",
            "best_generation": r.best_generation if r.complete else "",
            "abs_w_mean": r.final_abs_weight if r.complete else "",
            "abs_w_sd_over_weights": r.abs_weight_sd if r.complete else "",
            "num_params": r.num_params or "",
            **{m: r.final_behaviour.get(m, "") for m in measures}})
    return out
