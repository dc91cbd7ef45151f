"""One task's simulator as a robot, without ROS: episodes, commands and what a step reports.

The sim_bridge node (:mod:`es_evaluators.sim_bridge_node`) wraps this. The simulator is the
task's step-by-step env (:func:`es_tasks.gym_env.make_env`), which runs the batch evaluation's
own code, so a policy driven through the bridge meets the very dynamics it was evolved on.

Two ways to step, as the node's ``mode`` chooses:

- lock-step: :meth:`SimBridge.step` with each command as it arrives, one step per command
  (tests, fast evaluation: nothing depends on timing, so the return is the in-process one);
- real time: :meth:`SimBridge.take_command` keeps the newest command and :meth:`SimBridge.tick`
  steps once per control period with it, holding the last command when none came in time
  (as ros2_control's forward command controllers hold theirs); such ticks are counted as
  ``stale_commands``.

An ended episode (the task's own end or ``max_steps``) holds the robot still until the next
:meth:`SimBridge.reset`: commands are refused and ticks do nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from es_tasks.gym_env import TaskEnv, make_env
from es_tasks.robot_io import JointReader, control_period, joint_reader

#: The leading values of every step report, before the task's own reward terms and measures.
REPORT_HEAD = ("reward", "episode_return", "steps", "terminated", "truncated",
               "stale_commands", "episode_seed")


class CommandError(ValueError):
    """A command the bridge refuses (the message says why)."""


@dataclass
class StepReport:
    """What one step did: the named values of the node's step topic and the observation."""

    observation: np.ndarray  # flat float64
    names: tuple[str, ...]
    values: np.ndarray  # float64, one per name
    done: bool = field(default=False)


def _flat_info(info: dict[str, Any]) -> tuple[list[str], list[float]]:
    """The step's info as (names, numbers); sequences become ``name[i]``."""
    names, values = [], []
    for key, value in info.items():
        if isinstance(value, (tuple, list, np.ndarray)):
            for i, v in enumerate(np.ravel(value)):
                names.append(f"{key}[{i}]")
                values.append(float(v))
        else:
            names.append(key)
            values.append(float(value))
    return names, values


class SimBridge:
    """Task ``task`` with ``task_options`` as a robot; episodes take seeds ``first_seed``,
    ``first_seed + 1``, ... in the order they are started."""

    def __init__(self, task: str, task_options: dict[str, Any] | None = None,
                 max_steps: int | None = None, first_seed: int = 0) -> None:
        self.env: TaskEnv = make_env(task, max_steps=max_steps, **(task_options or {}))
        self.task_name = task
        self.period_s = control_period(self.env.task)
        self.joints: JointReader | None = joint_reader(self.env.task)
        self.obs_size = int(np.prod(self.env.observation_space.shape))
        self.act_size = int(np.prod(self.env.action_space.shape))
        self.next_seed = int(first_seed)
        self.episodes = 0
        self.running = False
        self.episode_return = 0.0
        self.stale_commands = 0
        self._command = np.zeros(self.act_size)
        self._fresh = False

    @property
    def max_steps(self) -> int:
        return self.env.max_steps

    def reset(self) -> np.ndarray:
        """Start the next episode; its first observation (flat float64)."""
        obs, _ = self.env.reset(seed=self.next_seed)
        self.next_seed += 1
        self.episodes += 1
        self.running = True
        self.episode_return, self.stale_commands = 0.0, 0
        self._command[:] = 0.0
        self._fresh = False
        return np.asarray(obs, dtype=np.float64).ravel()

    def check_command(self, values: Any) -> np.ndarray:
        """``values`` as a command, or :class:`CommandError` saying why not."""
        command = np.asarray(values, dtype=np.float64).ravel()
        if command.size != self.act_size:
            raise CommandError(f"command has {command.size} values, {self.task_name} takes "
                               f"{self.act_size}")
        if not np.isfinite(command).all():
            raise CommandError("command has non-finite values")
        if not self.running:
            raise CommandError("no episode running (the last one ended; call reset)")
        return command

    def step(self, values: Any) -> StepReport:
        """Lock-step: one control step with this command."""
        return self._step(self.check_command(values))

    def take_command(self, values: Any) -> None:
        """Real time: keep this command for the next tick."""
        self._command = self.check_command(values)
        self._fresh = True

    def tick(self) -> StepReport | None:
        """Real time: one control step with the newest command (the last one held if none
        came since the previous tick); None while no episode runs."""
        if not self.running:
            return None
        if not self._fresh:
            self.stale_commands += 1
        self._fresh = False
        return self._step(self._command)

    def _step(self, command: np.ndarray) -> StepReport:
        action = command.reshape(self.env.action_space.shape)
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_return += reward
        done = terminated or truncated
        if done:
            self.running = False
        names, values = _flat_info(info)
        head = [reward, self.episode_return, self.env.steps, terminated, truncated,
                self.stale_commands, self.env.episode_seed]
        return StepReport(np.asarray(obs, dtype=np.float64).ravel(), (*REPORT_HEAD, *names),
                          np.array([*head, *values], dtype=np.float64), done)

    def close(self) -> None:
        self.env.close()
