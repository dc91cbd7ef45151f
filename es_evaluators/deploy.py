"""The evolved controller on a robot, without ROS: how a robot's joint state becomes an
observation, which command is safe, and what happens when observations stop.

The controller node (:mod:`es_evaluators.controller_node`) is a thin shell around these and
the policy runtime :mod:`es_optimizer.controller` (where the policy comes from, how an
observation becomes a command):

- :class:`JointStateMap`: the observation rebuilt from a ``sensor_msgs/JointState``'s named
  positions, velocities and efforts, in a configured joint order (a robot's joint state
  publisher orders its joints as it likes);
- :class:`Watchdog`: notices when observations stop, so that the node sends the safe command
  once instead of leaving the motors on the last command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from es_optimizer.controller import DeployError, ObservationError
from es_optimizer.evaluation import BestPolicy


def joint_list(text: str) -> tuple[str, ...]:
    """Joint names from a comma-separated parameter (blanks ignored)."""
    return tuple(name.strip() for name in text.split(",") if name.strip())


@dataclass(frozen=True)
class JointStateMap:
    """The observation as JointState values: the positions of ``position`` joints, then the
    velocities of ``velocity`` joints, then the efforts of ``effort`` joints, each list in
    its own order (a name may be in several lists)."""

    position: tuple[str, ...] = ()
    velocity: tuple[str, ...] = ()
    effort: tuple[str, ...] = ()

    @property
    def size(self) -> int:
        return len(self.position) + len(self.velocity) + len(self.effort)

    def observation(self, names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float], effort: Sequence[float]) -> np.ndarray:
        """The observation from one JointState's fields; :class:`ObservationError` when a
        joint is missing or a field has fewer values than names."""
        index = {name: i for i, name in enumerate(names)}
        parts = []
        for field, wanted, values in (("position", self.position, position),
                                      ("velocity", self.velocity, velocity),
                                      ("effort", self.effort, effort)):
            if not wanted:
                continue
            if len(values) != len(names):
                raise ObservationError(f"JointState has {len(values)} {field} values for "
                                       f"{len(names)} joint names")
            missing = [name for name in wanted if name not in index]
            if missing:
                raise ObservationError(f"JointState lacks joint(s) {', '.join(missing)} "
                                       f"(it has {', '.join(names)})")
            data = np.asarray(values, dtype=np.float64)
            parts.append(data[[index[name] for name in wanted]])
        return np.concatenate(parts) if parts else np.zeros(0)


def default_joint_map(best: BestPolicy) -> JointStateMap | None:
    """The joints whose JointState makes the observation of ``best``'s task exactly (MuJoCo
    Swimmer and HalfCheetah, :func:`es_tasks.robot_io.observation_joints`); None otherwise."""
    import es_tasks
    from es_tasks.robot_io import observation_joints

    if not best.task.startswith("mujoco/"):  # the others have none; spare a simulator start
        return None
    try:
        task = es_tasks.make(best.task, **best.task_options)
    except (KeyError, TypeError, ValueError):
        return None
    joints = observation_joints(task)
    return None if joints is None else JointStateMap(position=joints[0], velocity=joints[1])


def parse_command(text: str, act_dim: int) -> np.ndarray:
    """The safe command: ``act_dim`` comma-separated numbers, or zeros for an empty text."""
    if not text.strip():
        return np.zeros(act_dim)
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=np.float64)
    except ValueError as err:
        raise DeployError(f"safe_command {text!r}: expected {act_dim} comma-separated "
                          f"numbers") from err
    if values.size != act_dim or not np.isfinite(values).all():
        raise DeployError(f"safe_command {text!r}: expected {act_dim} finite comma-separated "
                          f"numbers, got {values.size}")
    return values


class Watchdog:
    """Trips when no observation came for ``timeout_s`` seconds (0: never).

    It is armed by the first observation after a start or a :meth:`disarm` (a controller
    waiting for its first observation, or between episodes, is not a robot gone silent), and
    trips once per silence: the node then sends the safe command once, which a robot's
    forward command controller holds.
    """

    def __init__(self, timeout_s: float) -> None:
        if not (timeout_s >= 0 and math.isfinite(timeout_s)):
            raise DeployError(f"watchdog_s must be a finite number >= 0 (0: off), got "
                              f"{timeout_s}")
        self.timeout_s = float(timeout_s)
        self.last_s: float | None = None
        self.tripped = False
        self.trips = 0

    def observed(self, now_s: float) -> float | None:
        """An observation arrived; the silence it ends (seconds) if the watchdog had tripped."""
        silence = None
        if self.tripped and self.last_s is not None:
            silence = now_s - self.last_s
        self.last_s, self.tripped = now_s, False
        return silence

    def disarm(self) -> None:
        self.last_s, self.tripped = None, False

    def poll(self, now_s: float) -> float | None:
        """The silence so far (seconds) when the watchdog trips now, else None."""
        if self.timeout_s <= 0 or self.tripped or self.last_s is None:
            return None
        silence = now_s - self.last_s
        if silence < self.timeout_s:
            return None
        self.tripped = True
        self.trips += 1
        return silence
