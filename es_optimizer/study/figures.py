"""The paper's figures from a study's complete runs: a panel per problem, a line per
condition, the mean over runs and its 90 % bootstrapped confidence band.

- reward over training: the best post-evaluated reward so far (Figure 1; Figures 2 and 4,
  one figure per reward function);
- distance over training: the distance toward the target of the policy that holds that best
  reward (Figures 3 and 5);
- every run's final test, dot by dot (what no mean can show).
Incomplete runs are not drawn and not counted in a line's n. Drawn on bare ``Figure`` objects
with the Agg canvas, so nothing changes the matplotlib backend of the caller.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from es_optimizer.study import paper
from es_optimizer.study.results import RunResult, complete
from es_optimizer.study.stats import Band, bootstrap_band
from es_optimizer.study.tables import ordered_problems, problem_labels, variant_order

UNIT_WORDS = {"steps": "environment steps", "episodes": "episodes"}
#: The paper's figures of each reward function: (reward over training, distance over training).
FIGURE_NUMBERS = {"rl": (2, 3), "es": (4, 5)}
REWARD_WORDS = {"rl": "the reward functions optimised for reinforcement learning (RL reward)",
                "es": "the reward functions optimised for evolutionary strategies (ES reward)"}


@dataclass(frozen=True)
class Figure:
    """A written figure and the caption the report prints under it."""

    path: Path
    caption: str


def budget_label(runs: list[RunResult], section5: bool) -> str:
    """The x axis: the budget's unit, and the study's budget as a fraction of the paper's."""
    unit = UNIT_WORDS.get(runs[0].budget_unit, runs[0].budget_unit)
    ours = max((r.step_budget or (r.steps[-1] if len(r.steps) else 0)) for r in runs)
    theirs = paper.budget(runs[0].task, section5)
    if not theirs or not ours:
        return unit
    return (f"{unit} (this study {ours:.2g} = {100 * ours / theirs:.2g} % of the paper's "
            f"{theirs:.2g})")


def _curve(run: RunResult, measure: str) -> tuple[np.ndarray, np.ndarray] | None:
    ys = run.best_so_far if measure == "reward" else run.distance_so_far
    if len(ys) != len(run.steps):
        return None
    ok = np.isfinite(ys)
    return (run.steps[ok], ys[ok]) if ok.any() else None


def curves_figure(results: list[RunResult], measure: str, line_of: Callable[[RunResult], str],
                  title: str, target: Path, section5: bool = False) -> Path | None:
    """One panel per problem, one line (mean, 90 % band) per ``line_of`` value; ``measure``
    is "reward" or "distance". None when no complete run has a curve of it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure
    from matplotlib.ticker import EngFormatter

    runs = [r for r in complete(results) if _curve(r, measure) is not None]
    if not runs:
        return None
    problems = ordered_problems(runs)
    labels = problem_labels(runs)
    lines = sorted({line_of(r) for r in runs}, key=lambda name: _line_order(runs, line_of, name))
    colour = {name: f"C{i % 10}" for i, name in enumerate(lines)}
    bands = panel_bands(runs, measure, line_of)
    ncols = min(len(problems), 3)
    nrows = math.ceil(len(problems) / ncols)
    fig = MplFigure(figsize=(4.6 * ncols, 3.6 * nrows + 0.5), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat[len(problems):]:
        ax.set_visible(False)
    for ax, problem in zip(axes.flat, problems, strict=False):
        here = [r for r in runs if r.problem == problem]
        for name in lines:
            band = bands[problem].get(name)
            if band is None:
                continue
            ax.plot(band.steps, band.mean, color=colour[name], lw=1.5,
                    marker="o" if len(band.steps) == 1 else None,  # a one-update run
                    label=f"{name} (n={band.runs})")
            ax.fill_between(band.steps, band.low, band.high, color=colour[name], alpha=0.25,
                            lw=0)
        ax.set_title(labels[problem], fontsize=10)
        ax.set_xlabel(budget_label(here, section5), fontsize=8)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 200k, 20M: no offset text on
        # the axis's end, where it ran into the label
        ax.set_ylabel("best post-evaluated reward so far" if measure == "reward"
                      else "distance toward the target (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{title} (mean, 90 % bootstrapped CI)", fontsize=10)
    fig.tight_layout()
    fig.savefig(target, format="png")
    return target


def panel_bands(results: list[RunResult], measure: str,
                line_of: Callable[[RunResult], str]) -> dict[str, dict[str, Band]]:
    """problem -> line -> the band a figure draws: the complete runs' curves only (an
    incomplete run neither shortens the band nor counts in its n)."""
    grouped: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in complete(results):
        curve = _curve(r, measure)
        if curve is not None:
            grouped[r.problem][line_of(r)].append(curve)
    return {p: {name: bootstrap_band(curves) for name, curves in lines.items()}
            for p, lines in grouped.items()}


def _line_order(runs: list[RunResult], line_of: Callable[[RunResult], str], name: str) -> tuple:
    first = next(r for r in runs if line_of(r) == name)
    variants = variant_order({r.variant for r in runs})
    return (paper.algorithm_order(first.algorithm), variants.index(first.variant), name)


def final_figure(results: list[RunResult], problem: str, column_of: Callable[[RunResult], str],
                 target: Path) -> Path | None:
    """Every complete run's final-test reward and behaviour measures, a panel each, a column
    of dots per condition with its mean: what the curves cannot show across rewards."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure

    runs = [r for r in complete(results) if r.problem == problem]
    if not runs:
        return None
    columns = sorted({column_of(r) for r in runs}, key=lambda c: _line_order(runs, column_of, c))
    measures = ["reward", *sorted({m for r in runs for m in r.final_behaviour})]
    fig = MplFigure(figsize=(3.4 * len(measures), 3.6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(measures), squeeze=False)
    for ax, measure in zip(axes[0], measures, strict=True):
        for i, column in enumerate(columns):
            values = [r.final_fitness if measure == "reward" else
                      r.final_behaviour.get(measure, math.nan)
                      for r in runs if column_of(r) == column]
            ax.scatter([i] * len(values), values, color=f"C{i % 10}", s=18, zorder=3)
            ax.hlines(np.nanmean(values), i - 0.3, i + 0.3, color=f"C{i % 10}", lw=2)
        ax.set_xticks(range(len(columns)), columns, rotation=30, ha="right", fontsize=7)
        ax.set_title(f"final test: {measure}", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(problem_labels(runs)[problem], fontsize=10)
    fig.tight_layout()
    fig.savefig(target, format="png")
    return target


def paper_figures(results: list[RunResult], out: Path) -> list[Figure]:
    """The figures of the paper that the study's runs make: with several reward functions one
    reward and one distance figure per reward (Figures 2–5), else one of each (Figure 1 where
    the problems are Table 1's)."""
    runs = complete(results)
    rewards = sorted({r.reward for r in runs}, key=lambda w: (w not in FIGURE_NUMBERS,
                                                             FIGURE_NUMBERS.get(w, ()), w))
    figures: list[Figure] = []
    if len(rewards) > 1:
        for reward in rewards:
            sub = [r for r in runs if r.reward == reward]
            several = len({r.variant for r in sub}) > 1

            def line(r: RunResult, several: bool = several) -> str:
                name = paper.algorithm_name(r.algorithm)
                return f"{name}, {paper.variant_name(r.variant)}" if several else name

            numbers = FIGURE_NUMBERS.get(reward)
            words = REWARD_WORDS.get(reward, f"reward {reward or '-'}")
            for measure, number in zip(("reward", "distance"), numbers or (None, None),
                                       strict=True):
                what = "Reward" if measure == "reward" else "Distance travelled toward the target"
                number_text = f"Figure {number} — " if number else ""
                short = f"{number_text}{what.split(' travelled')[0]}, {_short_reward(reward)}"
                caption = (f"{number_text}{what} during training with {words}; mean and 90 % "
                           f"bootstrapped CI of the mean over the complete runs (n)")
                path = curves_figure(sub, measure, line, short,
                                     out / f"figure_{measure}_{reward or 'none'}.png",
                                     section5=True)
                if path:
                    figures.append(Figure(path, caption))
        return figures
    several = len({r.variant for r in runs}) > 1

    def column(r: RunResult) -> str:
        name = paper.algorithm_name(r.algorithm)
        return f"{name}, {paper.variant_name(r.variant)}" if several else name

    table1_tasks = runs and all(r.task in paper.TABLE1 for r in runs)
    for measure in ("reward", "distance"):
        what = "Reward" if measure == "reward" else "Distance travelled toward the target"
        prefix = "Figure 1 — " if table1_tasks and measure == "reward" else ""
        caption = (f"{prefix}{what} during training; mean and 90 % bootstrapped CI of the "
                   "mean over the complete runs (n)")
        path = curves_figure(runs, measure, column, f"{prefix}{what.split(' travelled')[0]}",
                             out / f"figure_{measure}.png")
        if path:
            figures.append(Figure(path, caption))
    return figures


def _short_reward(reward: str) -> str:
    return paper.VARIANT_NAMES.get(reward, f"reward {reward or '-'}")


def final_figures(results: list[RunResult], out: Path) -> list[Figure]:
    runs = complete(results)
    several = len({r.variant for r in runs}) > 1

    def column(r: RunResult) -> str:
        name = paper.algorithm_name(r.algorithm)
        return f"{name}, {paper.variant_name(r.variant)}" if several else name

    figures = []
    labels = problem_labels(runs)
    for problem in ordered_problems(runs):
        path = final_figure(runs, problem, column, out / f"final_{problem}.png")
        if path:
            figures.append(Figure(path, f"{labels[problem]}: every run's final test"))
    return figures
