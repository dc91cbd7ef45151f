"""``es-report studies/<name> [--out DIR]``: a study's tables and figures from its bags.

Writes ``report.md`` and one self-contained ``report.html`` (the same tables and figures), a
CSV per table (``table1.csv``, ``table2.csv``, ``table3.csv``, ``behaviour.csv``), ``runs.csv``
(every run's values, so each test can be recomputed) and the paper's figures
(``figure_reward*.png``, ``figure_distance*.png``: Figure 1, Figures 2–5 one per reward
function; ``final_<problem>.png``: every run's final test) into ``studies/<name>/report/``
(or ``--out``); es_optimizer.study.tables and .figures say what each holds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from es_optimizer.study.report import write_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="es-report", description=__doc__.split("\n\n")[0])
    parser.add_argument("study_dir", type=Path, help="a study directory, e.g. studies/table1")
    parser.add_argument("--out", type=Path, default=None, help="output directory "
                        "(default: <study_dir>/report)")
    args = parser.parse_args(argv)
    if not (args.study_dir / "runs").is_dir():
        parser.error(f"{args.study_dir} has no runs/ directory; is it a study directory?")
    report = write_report(args.study_dir, args.out)
    print(report.read_text())
    print(f"es-report: wrote {report} and {report.with_suffix('.html')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
