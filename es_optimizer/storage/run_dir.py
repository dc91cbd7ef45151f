"""``runs/<run_id>/``: where a run's configuration, checkpoint and best policy live.

The checkpoint is written atomically after every generation, so a killed optimizer resumes
exactly (``resume: true``); a directory that already holds a run is never overwritten.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

from es_optimizer.run.config import ConfigError, RunConfig
from es_optimizer.run.evolution import Evolution
from es_optimizer.run.records import BestPolicy, FinalTest
from es_optimizer.storage import checkpoint
from es_optimizer.storage.policy_file import save_best_policy, save_final_test
from es_optimizer.storage.writes import Writes, write_atomic
from es_tasks.base import Task

#: Settings a resumed run may change: how long it runs and how it is operated, not what it
#: computes. Any other difference from the checkpoint's configuration is refused, because the
#: resumed state (algorithm, seeds, normaliser) belongs to the old settings and config.yaml
#: would otherwise record settings the run does not use.
RESUME_MAY_CHANGE = frozenset({
    "total_steps", "max_generations", "final_test_episodes", "resume", "run_id", "runs_dir",
    "lease_timeout_s", "heartbeat_timeout_s", "log_interval_s", "wait_for_recorder",
    "recorder_timeout_s", "pipeline_depth", "checkpoint_interval_s", "evaluate_in_process",
    "record_in_process", "record_piece_interval_s",
})


def resume_changes(saved: dict[str, Any], config: RunConfig) -> list[str]:
    """The allowed changes of ``config`` against the checkpoint's ``saved`` configuration, as
    log lines; raises ConfigError naming every other setting that differs."""
    refused, allowed = [], []
    for name, value in config.__dict__.items():
        if name == "resume" or name not in saved or saved[name] == value:
            continue  # resuming itself, a setting the checkpoint predates, or unchanged
        shown = "(hidden)" if "secret" in name else f"{saved[name]!r} -> {value!r}"
        (allowed if name in RESUME_MAY_CHANGE else refused).append(f"{name} {shown}")
    if refused:
        raise ConfigError(
            f"resume: run {config.run_id} was started with other settings: "
            f"{'; '.join(refused)} (saved -> asked). A resumed run keeps the settings it "
            f"started with: drop these overrides, or start a new run with another run_id")
    return [f"changed {item}" for item in allowed]


class RunDirectory:
    def __init__(self, path: Path, writes: Writes | None = None) -> None:
        """``writes``: where the checkpoint and best-policy writes go (default: done at once);
        the optimizer node passes a background one (es_optimizer.storage.writes)."""
        self.path = Path(path)
        self.checkpoint_path = self.path / "checkpoint.pkl"
        self.writes = writes if writes is not None else Writes()

    def open(self, config: RunConfig, task: Task, log: Callable[[str], None]) -> Evolution:
        """The run's evolution: fresh, or resumed from the checkpoint when ``config.resume``."""
        state = None
        if config.resume:
            if not self.checkpoint_path.exists():
                raise ConfigError(f"resume: true but {self.checkpoint_path} does not exist")
            try:
                state = checkpoint.load(self.checkpoint_path)
            except Exception as exc:  # a torn or foreign file: say which, not a pickle trace
                raise ConfigError(f"resume: cannot read checkpoint {self.checkpoint_path}: "
                                  f"{type(exc).__name__}: {exc}") from exc
            for change in resume_changes(state.get("config") or {}, config):
                log(f"resume: {change}")
        try:
            evolution = Evolution(config, task)
        except (ValueError, TypeError) as exc:  # the algorithm's own checks of its options
            raise ConfigError(str(exc)) from exc
        if state is not None:
            try:
                evolution.load_state_dict(state)
            except (ValueError, TypeError, KeyError) as exc:
                raise ConfigError(f"resume: checkpoint {self.checkpoint_path} does not fit "
                                  f"this run: {type(exc).__name__}: {exc}") from exc
            log(f"resumed {config.run_id} after generation {evolution.generation - 1} "
                f"({evolution.steps_used} steps used)")
        elif self.checkpoint_path.exists():
            raise ConfigError(f"run directory {self.path} already holds a run; pass "
                              f"resume:=true to continue it or choose another run_id")
        self._write_config(config)
        return evolution

    def open_fresh(self, config: RunConfig, kind: str) -> None:
        """A run of ``kind`` that cannot resume (PPO: its envs' mid-episode states are not
        saved): refuse a directory that already holds a run, whatever ``config.resume`` says."""
        if self.checkpoint_path.exists():
            raise ConfigError(f"run directory {self.path} already holds a run; choose "
                              f"another run_id (a {kind} run does not resume)")
        self._write_config(config)

    def _write_config(self, config: RunConfig) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "config.yaml").write_text(config.as_yaml())

    def checkpoint(self, evolution: Evolution) -> None:
        self.checkpoint_state(evolution.state_dict())

    def checkpoint_state(self, state: dict[str, Any]) -> None:
        """Write a state taken earlier (a pipelined generation's, es_optimizer.run.pipeline),
        serialised now: the run goes on changing it."""
        self.writes.submit(functools.partial(write_atomic, self.checkpoint_path,
                                             checkpoint.serialised(state)))

    def save_best(self, best: BestPolicy, task: Task) -> None:
        """Queue the best policy's files (the record is never changed once made)."""
        self.writes.submit(functools.partial(save_best_policy, self.path, best,
                                             task.action_low, task.action_high))

    def save_final_test(self, test: FinalTest) -> Path:
        """``final_test.yaml``: the run's result, beside the bag's FinalTest message."""
        return save_final_test(self.path, test)
