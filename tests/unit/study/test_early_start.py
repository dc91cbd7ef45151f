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


def _progress(fraction: float) -> str:
    return LINE.format(used=2e7 * fraction, percent=100 * fraction)


def test_a_resumed_run_is_not_judged_by_the_progress_its_earlier_sittings_logged(tmp_path):
    log = tmp_path / "optimizer.log"
    log.write_text(_progress(0.07))  # the last line of the sitting that was interrupted
    run = Running(spec=None, optimizer=None, recorder=None, log=log,  # type: ignore[arg-type]
                  started=1000.0, resumed=True, log_start=log.stat().st_size)
    assert not ending_soon(run, 1000.5)  # read as this sitting's, it looked done in 0.04 s


def test_a_resumed_run_is_paced_from_its_first_progress_line_of_this_sitting(tmp_path):
    log = tmp_path / "optimizer.log"
    log.write_text(_progress(0.07))
    run = Running(spec=None, optimizer=None, recorder=None, log=log,  # type: ignore[arg-type]
                  started=1000.0, resumed=True, log_start=log.stat().st_size)
    with open(log, "a") as out:
        out.write(_progress(0.5))
    assert not ending_soon(run, 1010.0)  # the pace's first line
    with open(log, "a") as out:
        out.write(_progress(0.6))
    assert not ending_soon(run, 1110.0)  # 10 % per 100 s: 400 s to go
    with open(log, "a") as out:
        out.write(_progress(0.995))
    assert ending_soon(run, 1505.0)  # 49.5 % in 495 s: 5 s to go
