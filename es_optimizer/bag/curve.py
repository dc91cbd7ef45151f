"""The learning-curve picture of a run: post-evaluated reward against environment steps.

Drawn on a bare ``Figure`` with the Agg canvas rather than through pyplot, so it works
headless and never changes the matplotlib backend of a program that imports it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .reader import RunRecord


def learning_curve_png(run: RunRecord, path: Path | str, *, dpi: int = 110) -> Path:
    """Write ``run``'s learning curve to ``path`` (PNG) and return the path.

    The post-evaluated best (the run's result, as the paper reports it) is the bold line;
    each generation's post-evaluated champion, best and mean candidate fitness are shown
    with it against the steps spent so far.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not run.rows:
        raise ValueError(f"{run.path}: no completed generation to plot")
    steps = [row.steps_used for row in run.rows]
    fig = Figure(figsize=(7.0, 4.2), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(steps, [r.fitness_mean for r in run.rows], lw=0.8, color="0.6", label="mean fitness")
    ax.plot(steps, [r.fitness_best for r in run.rows], lw=0.8, color="C0", label="best fitness")
    post = [
        (r.steps_used, r.post_eval_fitness) for r in run.rows if math.isfinite(r.post_eval_fitness)
    ]
    if post:
        ax.scatter(*zip(*post, strict=True), s=8, color="C1", label="post-evaluated champion")
    best = [(r.steps_used, r.post_eval_best) for r in run.rows if math.isfinite(r.post_eval_best)]
    if best:
        ax.step(
            *zip(*best, strict=True), where="post", lw=2.0, color="C3", label="post-evaluated best"
        )
    params = run.parameters
    title = " · ".join(
        str(x) for x in (params.get("task"), params.get("algorithm"), run.run_id) if x
    )
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("reward")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, format="png")
    return path
