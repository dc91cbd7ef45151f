"""es-experiment starts the next run when one is about to end (es_optimizer.experiment_cli):
the estimate reads the run's own progress lines, at the pace they show."""

from __future__ import annotations

from pathlib import Path

import pytest

from es_optimizer.experiment_cli import EARLY_START_S, Running, ending_soon

LINE = ("[INFO] [1798107612.954940268] [optimizer]: gen   123 | steps {used:.3g}/2e+07 "
        "({percent:5.1f}%) | best 0.0448 mean 0.04175 | evaluators 2 | 1.53e+06 steps/s\n")


def _run(tmp_path: Path, fraction: float | None, elapsed_s: float) -> tuple[Running, float]:
    log = tmp_path / "optimizer.log"
    log.write_text("[INFO] [1798107603.6] [optimizer]: run r: openai_es ...\n" + (
        "" if fraction is None else LINE.format(used=2e7 * fraction, percent=100 * fraction)))
    now = 1000.0
    return Running(spec=None, optimizer=None, recorder=None, log=log,  # type: ignore[arg-type]
                   started=now - elapsed_s), now


@pytest.mark.parametrize(("fraction", "expected"), [
    (None, False),  # no progress line yet: no estimate
    (0.5, False),  # as long again to go: 3 early starts
    (0.8, True),  # a quarter of the time so far to go: 0.75 of an early start
    (1.0, True),  # the budget is spent: the final test and the bag's end remain
])
def test_a_run_is_ending_soon_when_its_pace_leaves_less_than_the_early_start(
        tmp_path, fraction, expected):
    run, now = _run(tmp_path, fraction, elapsed_s=3 * EARLY_START_S)
    assert ending_soon(run, now) is expected
