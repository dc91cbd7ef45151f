"""The paper's statistics, from scipy: bootstrapped confidence bands of learning curves and
Mann-Whitney U tests with Bonferroni correction.

Nothing here re-implements what scipy.stats does; the functions only put the study's numbers
into the shapes those tests take and read their answers the way the paper reports them
(curves: mean with a 90 % bootstrapped confidence interval; tables: p < 0.05 after
Bonferroni correction). Every test is two-sided; where a table marks only one direction
(a variant *lower* than the standard, a cell *worse* than the row's best) it asks the two-sided
test and then the direction of the difference (:attr:`Comparison.lower`), so a mark means
"different, and in that direction" at the two-sided level.

Small groups cannot reach significance at all: 3 runs against 3 give a smallest two-sided p of
0.1. :func:`smallest_p` says what the test can give at best, so a report can say "cannot be
significant" instead of presenting "not significant" as a finding.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np


def _scipy_stats() -> ModuleType:
    """scipy.stats, imported when a statistic is computed: ~0.8 s that es-experiment's start
    (whose status page shares the report's modules) would otherwise pay before any run."""
    from scipy import stats

    return stats

CONFIDENCE = 0.90
ALPHA = 0.05


@dataclass(frozen=True)
class Band:
    """Mean and confidence interval of several runs' curves on a common step grid."""

    steps: np.ndarray  # [g]
    mean: np.ndarray  # [g]
    low: np.ndarray  # [g]
    high: np.ndarray  # [g]
    runs: int


def on_grid(curves: list[tuple[np.ndarray, np.ndarray]], points: int = 100) -> tuple[
        np.ndarray, np.ndarray]:
    """Step-function values of each (steps, value) curve on a common grid up to the shortest
    curve's end: [g] steps and [runs, g] values (NaN before a curve's first value)."""
    end = min(float(s[-1]) for s, _ in curves)
    grid = np.linspace(0.0, end, points)
    values = np.full((len(curves), points), np.nan)
    for i, (steps, ys) in enumerate(curves):
        idx = np.searchsorted(np.asarray(steps, dtype=np.float64), grid, side="right") - 1
        ok = idx >= 0
        values[i, ok] = np.asarray(ys, dtype=np.float64)[idx[ok]]
    return grid, values


def bootstrap_band(curves: list[tuple[np.ndarray, np.ndarray]], points: int = 100,
                   resamples: int = 2000, seed: int = 0) -> Band:
    """Mean curve and the 90 % percentile-bootstrap interval of the mean at every grid point
    (runs resampled with replacement; the interval is the 5th and 95th percentile of the
    resampled means). Grid points before every run has a value are dropped; where all runs
    agree, or there is one run, the band is the mean itself."""
    grid, values = on_grid(curves, points)
    keep = ~np.isnan(values).any(axis=0)
    grid, values = grid[keep], values[:, keep]
    mean = values.mean(axis=0)
    if len(curves) < 2:
        return Band(grid, mean, mean.copy(), mean.copy(), len(curves))
    rng = np.random.default_rng(seed)
    low, high = mean.copy(), mean.copy()
    varying = values.std(axis=0) > 0
    if varying.any():
        result = _scipy_stats().bootstrap((values[:, varying],), np.mean, axis=0,
                                 confidence_level=CONFIDENCE, n_resamples=resamples,
                                 method="percentile", random_state=rng)
        low[varying] = result.confidence_interval.low
        high[varying] = result.confidence_interval.high
    return Band(grid, mean, low, high, len(curves))


@dataclass(frozen=True)
class Comparison:
    """One group against a reference group: two-sided Mann-Whitney U, Bonferroni-corrected
    over the ``comparisons`` of its family."""

    p_value: float  # raw two-sided p
    p_corrected: float  # × number of comparisons in the family, capped at 1
    significant: bool  # p_corrected < ALPHA
    lower: bool  # the group's ranks lie below the reference's (U < n1·n2 / 2)
    possible: bool  # whether these group sizes can give p_corrected < ALPHA at all
    comparisons: int

    @property
    def significantly_lower(self) -> bool:
        return self.significant and self.lower


def smallest_p(n1: int, n2: int) -> float:
    """The smallest two-sided p Mann-Whitney U gives for groups of ``n1`` and ``n2`` values
    without ties (completely separated groups), as scipy computes it for those sizes."""
    if n1 < 1 or n2 < 1:
        return 1.0
    a, b = np.arange(n1, dtype=np.float64), np.arange(n1, n1 + n2, dtype=np.float64)
    return float(_scipy_stats().mannwhitneyu(a, b, alternative="two-sided").pvalue)


def can_be_significant(n1: int, n2: int, comparisons: int) -> bool:
    """Whether any outcome of ``n1`` against ``n2`` runs can be significant after Bonferroni
    over ``comparisons``."""
    return min(1.0, smallest_p(n1, n2) * comparisons) < ALPHA


def mann_whitney(a: np.ndarray, b: np.ndarray, comparisons: int) -> Comparison:
    """``a`` against the reference ``b``, two-sided, Bonferroni over ``comparisons``."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if np.all(a == a[0]) and np.all(b == a[0]):
        p, u = 1.0, len(a) * len(b) / 2  # one constant on both sides: no evidence (scipy: NaN)
    else:
        result = _scipy_stats().mannwhitneyu(a, b, alternative="two-sided")
        p, u = float(result.pvalue), float(result.statistic)
    corrected = min(1.0, p * comparisons)
    return Comparison(p, corrected, corrected < ALPHA, u < len(a) * len(b) / 2,
                      can_be_significant(len(a), len(b), comparisons), comparisons)


def compare_to_best(groups: dict[str, np.ndarray]) -> tuple[str, dict[str, Comparison]]:
    """The group with the highest mean, and every other group tested against it (two-sided
    Mann-Whitney U; Bonferroni over the row's comparisons)."""
    usable = {k: np.asarray(v, dtype=np.float64) for k, v in groups.items() if len(v)}
    best = max(usable, key=lambda k: float(np.mean(usable[k])))
    others = [k for k in usable if k != best]
    return best, {key: mann_whitney(usable[key], usable[best], len(others)) for key in others}


def bold_set(groups: dict[str, np.ndarray]) -> tuple[set[str], dict[str, Comparison]]:
    """The paper's bold cells: the best group and every group not significantly worse than it
    (:func:`compare_to_best`), and the tests."""
    best, tests = compare_to_best(groups)
    return {best} | {k for k, t in tests.items() if not (t.significant and t.lower)}, tests


def compare_to_baseline(baseline: np.ndarray, variants: dict[str, np.ndarray]) -> dict[
        str, Comparison]:
    """Each variant against the baseline; the variants given are one Bonferroni family."""
    usable = {k: v for k, v in variants.items() if len(v)}
    return {key: mann_whitney(values, baseline, len(usable)) for key, values in usable.items()}
