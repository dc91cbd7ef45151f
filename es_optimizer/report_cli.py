"""``es-report studies/<name> [--out DIR]``: a study's tables and figures from its bags.

Writes ``report.md`` and one self-contained ``report.html`` (the same tables and figures), a
CSV per table (``table1.csv``, ``table2.csv``, ``table3.csv``, ``behaviour.csv``), ``runs.csv``
(every run's values, so each test can be recomputed) and the paper's figures
(``figure_reward*.png``, ``figure_distance*.png``: Figure 1, Figures 2–5 one per reward
function; ``final_<problem>.png``: every run's final test) into ``studies/<name>/report/``
(or ``--out``); es_optimizer.study.tables and .figures say what each holds. ``--tensorboard
DIR`` also writes every run's per-generation scalars as the TensorBoard run ``DIR/<cell>``
(``tensorboard --logdir DIR`` draws them side by side).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from es_optimizer.bag import tensorboard
from es_optimizer.ros.foreign import use_own_ros
from es_optimizer.study.report import write_report
from es_optimizer.study.results import StudyRuns, read_study_runs


def write_tensorboard(study_runs: StudyRuns, logdir: Path) -> list[str]:
    """Every run of a study as the TensorBoard run named by its cell; returns one line per
    run (what was written, or why a run was left out)."""
    runs, unreadable = study_runs
    lines = [f"wrote {tensorboard.write_run(run, logdir, run_id)} ({len(run.rows)} generations)"
             for run_id, _, run in runs]
    return lines + [f"left out {line}" for line in unreadable]


def main(argv: list[str] | None = None) -> int:
    use_own_ros("es-report")
    parser = argparse.ArgumentParser(prog="es-report", description=__doc__.split("\n\n")[0])
    parser.add_argument("study_dir", type=Path, help="a study directory, e.g. studies/table1")
    parser.add_argument("--out", type=Path, default=None, help="output directory "
                        "(default: <study_dir>/report)")
    parser.add_argument("--tensorboard", type=Path, metavar="DIR", default=None,
                        help="also write each run's scalars as TensorBoard run DIR/<cell>")
    args = parser.parse_args(argv)
    if not (args.study_dir / "runs").is_dir():
        parser.error(f"{args.study_dir} has no runs/ directory; is it a study directory?")
    if args.tensorboard is not None:
        try:
            tensorboard.check_logdir(args.tensorboard)
        except ValueError as err:
            parser.error(str(err))
    study_runs = read_study_runs(args.study_dir)  # once, for the report and TensorBoard
    report = write_report(args.study_dir, args.out, study_runs)
    print(report.read_text())
    print(f"es-report: wrote {report} and {report.with_suffix('.html')}")
    if args.tensorboard is not None:
        for line in write_tensorboard(study_runs, args.tensorboard):
            print(f"es-report: {line}")
        print(f"es-report: look at them with: tensorboard --logdir {args.tensorboard}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
