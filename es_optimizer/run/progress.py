"""What a run tells the person watching it: a banner, one line per few seconds, a summary.

Rate-limited with the time passed in, so a run of 35 ms generations prints a line every
``log_interval_s`` rather than thirty a second.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from es_optimizer.run.config import RunConfig
from es_optimizer.run.records import FinalTest, StatsRow

if TYPE_CHECKING:
    from es_optimizer.dispatch.driver import RunState

#: Seconds between two "waiting for evaluators" lines.
WAIT_LOG_INTERVAL_S = 5.0


class ProgressLog:
    def __init__(self, config: RunConfig, log: Callable[[str], None]) -> None:
        self.config, self.log = config, log
        self._last_line = -math.inf
        self._last_wait = -math.inf
        self._last_row: StatsRow | None = None
        self._logged_generation = -1

    def banner(self, num_params: int, run_dir: Path) -> str:
        c = self.config
        return (f"run {c.run_id}: {c.algorithm} on {c.task} ({num_params} parameters, popsize "
                f"{c.popsize}, budget {c.total_steps:.3g} steps) -> {run_dir}")

    def waiting(self, any_alive: bool, now: float) -> None:
        """Say, now and then, that no evaluator serves the run (and how to start one)."""
        if any_alive or now - self._last_wait < WAIT_LOG_INTERVAL_S:
            return
        self._last_wait = now
        family = self.config.family
        self.log(f"waiting for evaluators: no {family!r} evaluator is alive (start e.g. "
                 f"`ros2 run es_evaluators {family}_evaluator`)")

    def generation(self, row: StatsRow, now: float, force: bool = False) -> None:
        self._last_row = row
        if row.generation == self._logged_generation:
            return
        if not force and now - self._last_line < self.config.log_interval_s:
            return
        self._last_line, self._logged_generation = now, row.generation
        budget = self.config.total_steps
        self.log(
            f"gen {row.generation:>5} | steps {row.steps_used:.3g}/{budget:.3g} "
            f"({100.0 * row.steps_used / budget:5.1f}%) | best {row.fitness_best:.4g} "
            f"mean {row.fitness_mean:.4g} | post-eval {row.post_eval_fitness:.4g} "
            f"(best {row.post_eval_best:.4g}) | evaluators {row.evaluators_alive} | "
            f"{row.env_steps_per_s:.3g} steps/s")

    def final_test(self, test: FinalTest) -> None:
        self.log(f"final test of the best policy (generation {test.generation}, selected at "
                 f"{test.selection_fitness:.6g}): {test.fitness:.6g} ± {test.fitness_std:.3g} "
                 f"over {test.episodes} fresh episodes; mean |w| {test.abs_weight_mean:.4g}")

    def finished(self, run: RunState, run_dir: Path, now: float) -> None:
        if self._last_row is not None:
            self.generation(self._last_row, now, force=True)
        best = run.best
        self.log(f"finished {self.config.run_id}: {run.generation} generations, "
                 f"{run.steps_used} steps; best post-evaluated reward "
                 f"{best.fitness if best else float('nan'):.6g} (generation "
                 f"{best.generation if best else '-'}); results in {run_dir}")
