"""Reading an es_ros2 run back from its bag alone: parameters, per-generation table, arrays,
evaluators seen and the best policy.

The message types come from the definitions the bag embeds (rosbags' ``AnyReader``), so
reading needs neither ROS nor the es_interfaces package. A generation counts as completed
when its GenerationStats message is in the bag; a Generation without stats is listed as
incomplete (the one running when the recorder stopped). When a message for a generation
occurs twice (a resumed run re-announces the generation it resumes), the later one wins.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError

from es_optimizer import fast_yaml
from es_optimizer.run.records import ROW_FIELDS, BestPolicy, FinalTest, StatsRow

from .curve import learning_curve_png
from .topics import BEST, FINAL, GENERATION, STATS, STATUS

__all__ = [
    "ROW_FIELDS",
    "BagError",
    "BestPolicy",
    "EvaluatorSeen",
    "FinalTest",
    "RunRecord",
    "StatsRow",
    "find_bag",
    "learning_curve_png",
    "read_run",
]


class BagError(ValueError):
    """The path is not a readable rosbag2 bag."""


@dataclass(frozen=True)
class EvaluatorSeen:
    """An evaluator as its last heartbeat of this run described it."""

    evaluator_id: str
    hostname: str
    pid: int
    families: tuple[str, ...]
    capacity: int
    state: str
    candidates_done: int
    steps_done: int
    steps_per_s: float
    last_error: str
    heartbeats: int
    first_seen_s: float
    last_seen_s: float


@dataclass
class RunRecord:
    """Everything a bag says about one run."""

    path: Path
    run_id: str
    storage: str
    files: int
    message_count: int
    duration_s: float
    started_s: float = math.nan  # bag time (epoch s) of the run's first recorded message
    parameters: dict[str, Any] = field(default_factory=dict)
    rows: list[StatsRow] = field(default_factory=list)
    #: names of the task's behaviour measures (PyBullet: distance_m), as the stats name them
    behaviour_names: tuple[str, ...] = ()
    #: [len(rows), len(behaviour_names)] behaviour of each completed generation's
    #: post-evaluated champion, row for row with ``rows`` (NaN where a generation had none)
    post_eval_behaviour: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    centres: dict[int, np.ndarray] = field(default_factory=dict)
    fitness: dict[int, np.ndarray] = field(default_factory=dict)
    incomplete: list[int] = field(default_factory=list)
    evaluators: list[EvaluatorSeen] = field(default_factory=list)
    best: BestPolicy | None = None
    best_history: list[tuple[int, float]] = field(default_factory=list)
    final_test: FinalTest | None = None  # the run's result, once the run has finished
    topic_counts: dict[str, int] = field(default_factory=dict)
    ignored: int = 0  # messages of another run in the bag

    @property
    def generations(self) -> list[int]:
        """Completed generations, ascending."""
        return [row.generation for row in self.rows]

    def post_eval_measure(self, name: str) -> np.ndarray:
        """[len(rows)] behaviour measure ``name`` of each generation's post-evaluated champion
        (the training-time counterpart of the final test's measure); NaN where the task has no
        such measure or a generation was not post-evaluated."""
        if name not in self.behaviour_names:
            return np.full(len(self.rows), np.nan)
        return self.post_eval_behaviour[:, self.behaviour_names.index(name)].copy()


def find_bag(path: Path | str) -> Path:
    """The bag at ``path``: a rosbag2 directory, a run directory holding ``bag/``, or one
    storage file (.mcap/.db3). Raises :class:`BagError` for anything else."""
    path = Path(path)
    if path.is_dir():
        for candidate in (path, path / "bag"):
            if (candidate / "metadata.yaml").is_file():
                return candidate
        raise BagError(f"{path} is not a rosbag2 bag (no metadata.yaml in it or in {path}/bag)")
    if path.is_file() and path.suffix in {".mcap", ".db3"}:
        return path
    if not path.exists():
        raise BagError(f"{path} does not exist")
    raise BagError(f"{path} is not a rosbag2 bag (a directory with metadata.yaml)")


def _time_s(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _parameters(msg: Any) -> dict[str, Any]:
    def mapping(text: str) -> Any:
        try:
            return fast_yaml.load(text) if text else {}
        except yaml.YAMLError:
            return text

    sigma = np.asarray(msg.sigma, dtype=np.float64)
    return {
        "run_id": msg.run_id,
        "run_seed": int(msg.run_seed),
        "algorithm": msg.algorithm,
        "protocol": msg.protocol,
        "task": msg.task,
        "family": msg.family,
        "task_options": mapping(msg.task_options_yaml),
        "policy_spec": mapping(msg.policy_spec_yaml),
        "candidate_mode": "explicit" if msg.candidate_mode == 1 else "seeded",
        "popsize": int(msg.num_candidates),
        "num_params": int(msg.num_params),
        "sigma": float(sigma.mean()) if sigma.size else math.nan,  # explicit mode: none sent
        "mirrored": bool(msg.mirrored),
        "noise_seed": int(msg.noise_seed),
        "noise_table_size": int(msg.noise_table_size),
        "evaluate_centre": bool(msg.evaluate_centre),
        "episodes": int(msg.episodes),
        "max_steps": int(msg.max_steps),
        "per_candidate_episodes": bool(msg.per_candidate_episodes),
        "episode_seeds": [int(s) for s in msg.episode_seeds][: int(msg.episodes)],
        "budget_unit": msg.budget_unit,
        "action_noise": float(msg.action_noise),
        "normalise": bool(msg.normalise),
        "obs_sample_probability": float(msg.obs_sample_probability),
        "step_budget": int(msg.step_budget),
        "lease_timeout_s": float(msg.lease_timeout_s),
        "first_generation": int(msg.generation),
        "started": _time_s(msg.stamp),
    }


class _Collector:
    """Folds the messages of one run, in bag order, into a :class:`RunRecord`."""

    def __init__(self, record: RunRecord, arrays: bool) -> None:
        self.record, self.arrays = record, arrays
        self.t0: int | None = None
        self.first_gen: Any = None
        self.started: set[int] = set()
        self.stats: dict[int, StatsRow] = {}
        self.behaviour: dict[int, tuple[tuple[str, ...], np.ndarray]] = {}
        self.status: dict[str, tuple[Any, int, int, int]] = {}

    def take(self, topic: str, t_ns: int, msg: Any) -> None:
        rec = self.record
        if topic == STATUS:
            if msg.run_id not in ("", rec.run_id) and rec.run_id:
                rec.ignored += 1
                return
        elif not rec.run_id:
            rec.run_id = msg.run_id
        elif msg.run_id != rec.run_id:
            rec.ignored += 1
            return
        self.t0 = t_ns if self.t0 is None else self.t0
        if topic == GENERATION:
            if self.first_gen is None or msg.generation < self.first_gen.generation:
                self.first_gen = msg
            self.started.add(int(msg.generation))
            if self.arrays:
                rec.centres[int(msg.generation)] = np.array(msg.centre, dtype=np.float64)
        elif topic == STATS:
            g = int(msg.generation)
            self.stats[g] = StatsRow.from_message(msg, (t_ns - self.t0) * 1e-9)
            self.behaviour[g] = (tuple(msg.behaviour_names),
                                 np.array(msg.post_eval_behaviour, dtype=np.float64))
            if self.arrays:
                rec.fitness[g] = np.array(msg.fitness, dtype=np.float64)
        elif topic == BEST:
            rec.best = BestPolicy.from_message(msg)
            rec.best_history.append((int(msg.generation), float(msg.fitness)))
        elif topic == FINAL:
            rec.final_test = FinalTest.from_message(msg)
        elif topic == STATUS:
            seen = self.status.get(msg.evaluator_id)
            first, count = (seen[1], seen[3]) if seen else (t_ns, 0)
            self.status[msg.evaluator_id] = (msg, first, t_ns, count + 1)

    def finish(self) -> RunRecord:
        rec = self.record
        if self.first_gen is not None:
            rec.parameters = _parameters(self.first_gen)
        rec.rows = [self.stats[g] for g in sorted(self.stats)]
        rec.behaviour_names, rec.post_eval_behaviour = self._behaviour_table()
        rec.incomplete = sorted(self.started - set(self.stats))
        t0 = self.t0 or 0
        rec.started_s = t0 * 1e-9 if self.t0 is not None else math.nan
        rec.evaluators = [
            EvaluatorSeen(
                evaluator_id=msg.evaluator_id,
                hostname=msg.hostname,
                pid=int(msg.pid),
                families=tuple(msg.families),
                capacity=int(msg.capacity),
                state=msg.state,
                candidates_done=int(msg.candidates_done),
                steps_done=int(msg.steps_done),
                steps_per_s=float(msg.steps_per_s),
                last_error=msg.last_error,
                heartbeats=count,
                first_seen_s=(first - t0) * 1e-9,
                last_seen_s=(last - t0) * 1e-9,
            )
            for msg, first, last, count in (self.status[k] for k in sorted(self.status))
        ]
        return rec


    def _behaviour_table(self) -> tuple[tuple[str, ...], np.ndarray]:
        """The measures' names (those of the first generation that names any) and one row of
        post-evaluated behaviour per completed generation; a generation with no post-evaluation
        (an empty array, or another set of names) is a row of NaN."""
        names = next((n for n, _ in (self.behaviour[g] for g in sorted(self.behaviour)) if n), ())
        table = np.full((len(self.stats), len(names)), np.nan)
        for i, g in enumerate(sorted(self.stats)):
            these, values = self.behaviour[g]
            if these == names and values.size == len(names):
                table[i] = values
        return names, table


def _layout(bag: Path) -> tuple[str, int]:
    """Storage identifier and number of storage files of ``bag``."""
    if bag.is_file():
        return ("mcap" if bag.suffix == ".mcap" else "sqlite3"), 1
    try:
        meta = fast_yaml.load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return str(meta["storage_identifier"]), len(meta["relative_file_paths"])
    except (yaml.YAMLError, KeyError, TypeError) as err:
        raise BagError(f"{bag}: unreadable metadata.yaml: {err}") from err


def _read(bag: Path, arrays: bool) -> RunRecord:
    storage, files = _layout(bag)
    with AnyReader([bag]) as reader:
        count = reader.message_count
        record = RunRecord(
            path=bag,
            run_id="",
            storage=storage,
            files=files,
            message_count=count,
            duration_s=reader.duration * 1e-9 if count else 0.0,
            topic_counts={topic: info.msgcount for topic, info in reader.topics.items()},
        )
        collector = _Collector(record, arrays)
        wanted = [c for c in reader.connections
                  if c.topic in (GENERATION, STATS, BEST, STATUS, FINAL)]
        for conn, t_ns, raw in reader.messages(connections=wanted) if wanted else ():
            collector.take(conn.topic, t_ns, reader.deserialize(raw, conn.msgtype))
    return collector.finish()


def read_run(path: Path | str, *, arrays: bool = True) -> RunRecord:
    """Read the run recorded in the bag at ``path`` (see :func:`find_bag`).

    ``arrays=False`` skips the per-generation centre and fitness arrays (a Humanoid centre is
    1.3 MB a generation) when only the table, evaluators and best policy are wanted.
    """
    bag = find_bag(path)
    for attempt in range(3):
        try:
            return _read(bag, arrays)
        except (AnyReaderError, ReaderError) as err:
            # A live recorder may have compacted files between our reading of metadata.yaml
            # and of the files it names; the next attempt sees the new metadata.
            if "missing" in str(err) and attempt < 2:
                time.sleep(0.2)
                continue
            raise BagError(f"{bag}: cannot read the bag: {err}") from err
    raise AssertionError("unreachable")
