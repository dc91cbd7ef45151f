"""A run's per-generation scalars as TensorBoard events, so its curves sit beside those of
other learners (stable-baselines3 writes the same format) in ``tensorboard --logdir DIR``.

Each completed generation of the bag gives one point per scalar: the step is the budget used
after it (environment steps, or episodes for an episode budget), so runs of different
population sizes line up on the same axis; the wall time is the optimizer's clock when the
generation was told to the algorithm. A value that is not finite (no post-evaluation that
generation, no σ for an algorithm without one) is left out rather than drawn as a gap, so a
tag that never has a value does not appear. TensorBoard keeps scalars as float32.

The events are written with TensorBoard's own writer (``EventFileWriter`` and the protocol
buffers of ``tensorboard.compat.proto``): the package that reads them (and that the user runs
to look at them) also writes them, it needs neither TensorFlow nor torch, and no second
package (tensorboardX) is needed for the same file format.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from .reader import RunRecord

#: (tag, StatsRow field) of each scalar taken from the generation's stats.
SCALARS: tuple[tuple[str, str], ...] = (
    ("reward/best", "fitness_best"),
    ("reward/mean", "fitness_mean"),
    ("reward/best_ever", "fitness_best_ever"),
    ("reward/centre", "centre_fitness"),
    ("reward/post_eval", "post_eval_fitness"),
    ("reward/post_eval_best", "post_eval_best"),
    ("weights/centre_abs_mean", "centre_abs_weight_mean"),
    ("weights/best_abs_mean", "best_abs_weight_mean"),
    ("search/sigma_mean", "sigma_mean"),
    ("time/generation_s", "generation_wall_s"),
    ("time/eval_s", "eval_seconds"),
    ("time/env_steps_per_s", "env_steps_per_s"),
    ("run/generation", "generation"),
    ("run/evaluators_alive", "evaluators_alive"),
)
#: Prefix of the post-evaluated champion's behaviour measures (``behaviour/distance_m``).
BEHAVIOUR = "behaviour/"
EVENT_PREFIX = "events.out.tfevents."


@dataclass(frozen=True)
class Scalar:
    """One point of one TensorBoard scalar curve."""

    tag: str
    step: int
    value: float
    wall_time: float


def scalars(run: RunRecord) -> list[Scalar]:
    """Every finite per-generation scalar of ``run``, generation by generation."""
    measures = {name: run.post_eval_measure(name) for name in run.behaviour_names}
    points = []
    for i, row in enumerate(run.rows):
        values = [(tag, float(getattr(row, name))) for tag, name in SCALARS]
        values += [(BEHAVIOUR + name, float(column[i])) for name, column in measures.items()]
        points += [Scalar(tag, int(row.steps_used), value, float(row.stamp))
                   for tag, value in values if math.isfinite(value)]
    return points


def check_logdir(path: Path | str) -> Path:
    """``path`` as a log directory: one that exists or can be made. Raises ValueError naming
    the path when it is something else (an existing file)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--tensorboard {path} is an existing file; expected a directory "
                         "(made if missing) to hold one TensorBoard run per run")
    return path


def write_events(points: Iterable[Scalar], directory: Path) -> Path:
    """``points`` as the one event file of ``directory`` (a TensorBoard run), replacing the
    event files written there before, so that writing a run again does not draw it twice."""
    from tensorboard.compat.proto import event_pb2, summary_pb2
    from tensorboard.summary.writer.event_file_writer import EventFileWriter

    directory.mkdir(parents=True, exist_ok=True)
    for old in directory.glob(EVENT_PREFIX + "*"):
        old.unlink()
    writer = EventFileWriter(str(directory))
    try:
        for point in points:
            value = summary_pb2.Summary.Value(tag=point.tag, simple_value=point.value)
            writer.add_event(event_pb2.Event(wall_time=point.wall_time, step=point.step,
                                             summary=summary_pb2.Summary(value=[value])))
    finally:
        writer.close()
    return directory


def write_run(run: RunRecord, logdir: Path | str, name: str | None = None) -> Path:
    """``run``'s scalars as the TensorBoard run ``logdir/<name>`` (default: the run id);
    returns that directory."""
    return write_events(scalars(run), check_logdir(logdir) / (name or run.run_id))
