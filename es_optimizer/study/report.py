"""A study's report from its bags alone: the paper's tables and figures, one Markdown file,
one self-contained HTML page, a CSV per table and one of every run.

What each table and figure holds, and the statistics behind the marks: es_optimizer.study.tables
and es_optimizer.study.figures. Every number is made of the complete runs only (those with a
final test); the others are listed by name and counted nowhere. ``runs.csv`` holds every
run's values (run id, seed, final-test reward, |w|, behaviour), so each test can be recomputed
from the committed files.
"""

from __future__ import annotations

import base64
import csv
import html
from pathlib import Path

from es_optimizer.study.figures import Figure, final_figures, paper_figures
from es_optimizer.study.results import RunResult, StudyRuns, read_study_runs, results_of
from es_optimizer.study.tables import (
    Table,
    behaviour_table,
    reward_notes,
    run_records,
    table1,
    table2,
    table3,
)

STYLE = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto}"
         "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px}"
         "img{max-width:100%}")


def write_csv(path: Path, records: list[dict]) -> None:
    if not records:
        return
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)


def write_report(study_dir: Path, out_dir: Path | None = None,
                 study_runs: StudyRuns | None = None) -> Path:
    """report.md, report.html, table*.csv, runs.csv and the figures under ``out_dir``
    (default: the study's ``report/``) from ``study_runs`` (default: the study's runs, read
    now); returns the Markdown file's path."""
    study_dir = Path(study_dir)
    results, unreadable = results_of(
        read_study_runs(study_dir) if study_runs is None else study_runs)
    return render(results, unreadable, study_dir.name, f"study {study_dir.name}",
                  Path(out_dir) if out_dir else study_dir / "report")


def render(results: list[RunResult], unreadable: list[str], name: str, source: str,
           out: Path) -> Path:
    """The report of ``results`` (runs of study ``name`` read from ``source``) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    t1, r1 = table1(results)
    t2, r2 = table2(results)
    t3, r3 = table3(results)
    tb, rb = behaviour_table(results)
    one_algorithm = len({r.algorithm for r in results}) == 1
    tables = [t for t in ((t3, t2) if t3 is not None and one_algorithm else (t1, t2, t3))
              + (tb,) if t is not None]
    for file, records in (("table1.csv", r1), ("table2.csv", r2), ("table3.csv", r3),
                          ("behaviour.csv", rb), ("runs.csv", run_records(results))):
        write_csv(out / file, records)
    figures = paper_figures(results, out) + final_figures(results, out)
    complete_runs = [r for r in results if r.complete]
    missing = [f"{r.run_id} ({r.generations} generations, no final test)"
               for r in results if not r.complete] + unreadable
    summary = (f"{len(complete_runs)} complete runs of {len(results)} in {source}"
               + (f"; incomplete, left out of every table, curve and n: {', '.join(missing)}"
                  if missing else ""))
    notes = reward_notes(results)
    (out / "report.md").write_text(_markdown(name, summary, notes, tables, figures))
    (out / "report.html").write_text(_html(name, summary, notes, tables, figures))
    return out / "report.md"


def _markdown(name: str, summary: str, notes: list[str], tables: list[Table],
              figures: list[Figure]) -> str:
    md = [f"# Study {name}", "", summary, "", *[f"- {n}" for n in notes], ""]
    for table in tables:
        md += [table.markdown(), ""]
    for figure in figures:
        md += [f"![{figure.path.stem}]({figure.path.name})", "", f"*{figure.caption}*", ""]
    md += ["Per-run values: `runs.csv`; the tables' cells and tests: `table*.csv`, "
           "`behaviour.csv`."]
    return "\n".join(md) + "\n"


def _html(name: str, summary: str, notes: list[str], tables: list[Table],
          figures: list[Figure]) -> str:
    images = "".join(
        f'<figure><img src="data:image/png;base64,{base64.b64encode(f.path.read_bytes()).decode()}"'
        f' alt="{html.escape(f.path.stem)}"><figcaption>{html.escape(f.caption)}</figcaption>'
        "</figure>" for f in figures)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>Study {html.escape(name)}"
            f"</title><style>{STYLE}</style></head><body><h1>Study {html.escape(name)}</h1>"
            f"<p>{html.escape(summary)}</p>"
            + "".join(f"<p>{html.escape(n)}</p>" for n in notes)
            + "".join(t.html() for t in tables) + images + "</body></html>")
