"""``es-inspect runs/<id>/bag``: what ran, how it went and which genome was best, read from
the bag alone (no ROS graph, no checkpoint, no es_interfaces needed).

Prints the run's parameters, a per-generation table (subsampled for long runs; ``--all`` for
every row), the evaluators seen and the best genome's summary. ``--csv FILE`` writes every
row of the table, ``--png FILE`` the learning curve.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from es_optimizer.bag import tensorboard
from es_optimizer.bag.reader import ROW_FIELDS, BagError, RunRecord, learning_curve_png, read_run
from es_optimizer.evaluation import canonical_yaml
from es_optimizer.ros.foreign import use_own_ros

#: (heading, StatsRow field, format) of the printed table.
COLUMNS = (
    ("gen", "generation", "d"),
    ("steps", "steps_used", ",d"),
    ("best", "fitness_best", ".4g"),
    ("mean", "fitness_mean", ".4g"),
    ("post-eval", "post_eval_fitness", ".4g"),
    ("post-best", "post_eval_best", ".4g"),
    ("|w| centre", "centre_abs_weight_mean", ".4g"),
    ("|w| best", "best_abs_weight_mean", ".4g"),
    ("sigma", "sigma_mean", ".3g"),
    ("evals", "evaluators_alive", "d"),
    ("wall_s", "generation_wall_s", ".2f"),
    ("steps/s", "env_steps_per_s", ",.0f"),
)


def _fmt(value: Any, spec: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    return format(value, spec)


def _table(headings: Sequence[str], rows: Sequence[Sequence[str]], out: TextIO) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headings)]
    print("  " + "  ".join(h.rjust(w) for h, w in zip(headings, widths, strict=True)), file=out)
    for row in rows:
        print("  " + "  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)), file=out)


def subsample(count: int, limit: int) -> list[int]:
    """At most ``limit`` indices of ``count`` rows, evenly spread, first and last included."""
    if count <= limit or limit < 2:
        return list(range(count if count <= limit else limit))
    return sorted({round(x) for x in np.linspace(0, count - 1, limit)})


def print_run(run: RunRecord, out: TextIO, rows_limit: int = 25) -> None:
    """The human-readable report of ``run``."""
    print(
        f"run {run.run_id}   bag {run.path} ({run.storage}, {run.files} file(s), "
        f"{run.message_count} messages over {run.duration_s:.1f} s)",
        file=out,
    )
    if math.isfinite(run.started_s):
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(run.started_s))
        print(f"  recorded from {started}", file=out)
    if run.ignored:
        print(f"  ({run.ignored} messages of other runs ignored)", file=out)
    print("\nparameters", file=out)
    for key, value in run.parameters.items():
        if key == "started":
            continue  # the optimizer's clock; the bag's time is printed above
        if key == "episode_seeds" and len(value) > 8:
            value = f"{value[:8]} ... ({len(value)} seeds)"
        print(f"  {key:<24} {value}", file=out)

    done = run.generations
    budget = run.rows[-1].step_budget if run.rows else run.parameters.get("step_budget", 0)
    steps = run.rows[-1].steps_used if run.rows else 0
    share = f" ({100.0 * steps / budget:.1f} % of {budget:,})" if budget else ""
    span = f" ({done[0]}..{done[-1]})" if done else ""
    print(f"\ngenerations: {len(done)} completed{span}; steps used {steps:,}{share}", file=out)
    if run.incomplete:
        print(f"  started but not completed: {run.incomplete}", file=out)
    if run.rows:
        best_row = max(run.rows, key=lambda r: r.fitness_best)
        print(
            f"  best candidate fitness {best_row.fitness_best:.6g} "
            f"(generation {best_row.generation})",
            file=out,
        )
        last = run.rows[-1]
        if math.isfinite(last.post_eval_best):
            role = "selection score" if run.final_test else "the run's result until its final test"
            print(f"  post-evaluated best {last.post_eval_best:.6g} ({role})", file=out)
        picks = subsample(len(run.rows), rows_limit)
        cells = [
            [_fmt(getattr(run.rows[i], name), spec) for _, name, spec in COLUMNS] for i in picks
        ]
        print("", file=out)
        _table([h for h, _, _ in COLUMNS], cells, out)
        if len(picks) < len(run.rows):
            print(
                f"  ({len(picks)} of {len(run.rows)} generations shown; --all for every one)",
                file=out,
            )

    print(f"\nevaluators seen: {len(run.evaluators)}", file=out)
    if run.evaluators:
        _table(
            ["id", "host", "pid", "families", "candidates", "steps", "last state"],
            [
                [
                    e.evaluator_id,
                    e.hostname,
                    str(e.pid),
                    ",".join(e.families),
                    f"{e.candidates_done:,}",
                    f"{e.steps_done:,}",
                    e.state + (f" ({e.last_error})" if e.last_error else ""),
                ]
                for e in run.evaluators
            ],
            out,
        )

    print("\nbest genome", file=out)
    if run.best is None:
        print("  none published on /es/best", file=out)
    else:
        b, s = run.best, run.best.summary
        print(
            f"  generation {b.generation}, post-evaluated fitness {b.fitness:.6g}, "
            f"length {s['length']}, mean |w| {s['abs_mean']:.4g}, "
            f"min {s['min']:.4g}, max {s['max']:.4g}",
            file=out,
        )
        print(
            f"  task {b.task}, obs_dim {b.obs_dim}, act_dim {b.act_dim}, "
            f"normalise {b.normaliser is not None}, policy {_flow(b.policy_spec)}",
            file=out,
        )
        if len(run.best_history) > 1:
            print(f"  improved {len(run.best_history)} times", file=out)

    print("\nfinal test (the run's result)", file=out)
    test = run.final_test
    if test is None:
        print("  none in the bag (the run has not finished, or final_test_episodes was 0)",
              file=out)
    else:
        behaviour = ", ".join(f"{k} {v:.4g}" for k, v in zip(test.behaviour_names, test.behaviour,
                                                               strict=True))
        print(f"  {test.fitness:.6g} ± {test.fitness_std:.3g} over {test.episodes} fresh episodes "
              f"(protocol {test.protocol}); policy of generation {test.generation}, selected at "
              f"{test.selection_fitness:.6g}; mean |w| {test.abs_weight_mean:.4g} of "
              f"{test.num_params:,} weights" + (f"; {behaviour}" if behaviour else ""), file=out)


def _flow(mapping: dict) -> str:
    """A mapping as one line of YAML (``{hidden: [50], type: feedforward}``), '-' if empty."""
    return canonical_yaml(mapping, flow=True) if mapping else "-"


def write_csv(run: RunRecord, path: Path) -> None:
    """Every completed generation's row, full precision, one line each."""
    with path.open("w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(ROW_FIELDS)
        for row in run.rows:
            writer.writerow([repr(getattr(row, name)) for name in ROW_FIELDS])


def main(argv: Sequence[str] | None = None) -> int:
    use_own_ros("es-inspect")
    parser = argparse.ArgumentParser(
        prog="es-inspect", description="Summarise an es_ros2 run from its bag."
    )
    parser.add_argument("bag", type=Path, help="runs/<run_id>/bag (or the run directory)")
    parser.add_argument("--csv", type=Path, metavar="FILE", help="write the per-generation table")
    parser.add_argument("--png", type=Path, metavar="FILE", help="write the learning curve")
    parser.add_argument("--tensorboard", type=Path, metavar="DIR",
                        help="write the per-generation scalars as TensorBoard run DIR/<run_id>")
    parser.add_argument("--rows", type=int, default=25, help="most table rows printed (25)")
    parser.add_argument("--all", action="store_true", help="print every generation's row")
    args = parser.parse_args(argv)
    if args.tensorboard is not None:
        try:
            tensorboard.check_logdir(args.tensorboard)
        except ValueError as err:
            print(f"es-inspect: error: {err}", file=sys.stderr)
            return 2
    try:
        run = read_run(args.bag, arrays=False)
    except BagError as err:
        print(f"es-inspect: error: {err}", file=sys.stderr)
        return 2
    if not run.run_id:
        print(f"es-inspect: {args.bag} holds no es_ros2 run messages", file=sys.stderr)
        return 1
    try:
        print_run(run, sys.stdout, len(run.rows) if args.all else args.rows)
    except BrokenPipeError:  # `es-inspect ... | head` closed the pipe: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if args.csv:
        write_csv(run, args.csv)
        print(f"\nwrote {args.csv} ({len(run.rows)} rows)")
    if args.png:
        if run.rows:
            learning_curve_png(run, args.png)
            print(f"wrote {args.png}")
        else:
            print("es-inspect: no completed generation, no learning curve", file=sys.stderr)
            return 1
    if args.tensorboard:
        written = tensorboard.write_run(run, args.tensorboard)
        print(f"wrote {written} ({len(run.rows)} generations; tensorboard --logdir "
              f"{args.tensorboard})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
