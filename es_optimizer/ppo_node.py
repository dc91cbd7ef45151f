"""The optimizer node of a PPO run: same node name, topics, services and run directory.

``optimizer_node.main`` starts this node instead of the ES one when ``algorithm`` is ``ppo``
(:func:`requested_algorithm`), so ``es-evolve params/hopper_bullet.yaml algorithm:=ppo`` and
``es-experiment`` run PPO like any other algorithm. It is an
:class:`~es_optimizer.optimizer_node.OptimizerNode` whose run is a
:class:`~es_optimizer.ppo.run.PPORun` and whose generation is one PPO update:

1. /es/generation announces the update (no candidates: evaluators get ``wait`` from the run's
   request_work until the run is over; the centre is the mean policy being trained, so the
   bag keeps its genome per update) and the first one waits for the run's recorder;
2. the update runs (SB3 rollout on the node's own vectorised envs, then training) in a worker
   thread while the node keeps spinning, so heartbeats and services are served meanwhile;
3. the mean policy is post-evaluated through the evaluators' ~/evaluate services on the ES
   runs' held-out episodes (``OptimizerNode.evaluate_spread``); /es/best and best_policy when
   it improved; /es/stats; checkpoint; progress line.

The loop, the final test and the shutdown are OptimizerNode's (``run``), unchanged.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np
import rclpy

from es_optimizer.optimizer_node import OptimizerNode, main
from es_optimizer.ppo.options import ALGORITHM
from es_optimizer.ppo.run import PPORun
from es_optimizer.ros import convert
from es_optimizer.ros import names as es_names
from es_optimizer.run.config import ConfigError

T = TypeVar("T")


def requested_algorithm() -> str:
    """The ``algorithm`` parameter the optimizer node will see, read by rcl from this
    process's ROS arguments (params files and ``-p`` overrides) through a short-lived probe
    node of the same name, so that the choice follows rcl's own precedence rules."""
    probe = rclpy.create_node("optimizer", automatically_declare_parameters_from_overrides=True,
                              start_parameter_services=False, enable_rosout=False)
    try:
        if probe.has_parameter("algorithm"):
            return str(probe.get_parameter("algorithm").value)
        return "openai_es"
    finally:
        probe.destroy_node()


class PPONode(OptimizerNode):
    """The optimizer node of ``algorithm: ppo`` (see the module doc)."""

    ALGORITHM = ALGORITHM

    def open_run(self) -> PPORun:
        if self.config.algorithm != ALGORITHM:
            raise ConfigError(f"the PPO node runs algorithm {ALGORITHM!r}, not "
                              f"{self.config.algorithm!r}")
        if self.run_dir.checkpoint_path.exists():
            raise ConfigError(f"run directory {self.run_dir.path} already holds a run; choose "
                              f"another run_id (a PPO run does not resume)")
        self.run_dir.path.mkdir(parents=True, exist_ok=True)
        (self.run_dir.path / "config.yaml").write_text(self.config.as_yaml())
        run = PPORun(self.config, self.task)
        run.start()  # envs and network now, not inside the first update's wait
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ppo")
        return run

    def while_spinning(self, work: Callable[[], T]) -> T:
        """``work()`` in the worker thread, spinning this node until it returns."""
        future = self._worker.submit(work)
        while not future.done():
            self.spin_for(0.05)
        return future.result()

    def evolve(self) -> None:
        """One update after another (PPO has no post-evaluation to overlap)."""
        while not self.evolution.done:
            self.step()

    def step(self) -> None:
        """One PPO update: announce, train, post-evaluate, publish, checkpoint."""
        t0 = time.monotonic()
        run: PPORun = self.evolution
        work = run.work()
        self.publish(es_names.GENERATION, convert.generation_msg(work, time.time()))
        while self.recorder is not None and self.recorder.holds_first_generation(
                work.generation):
            self.spin_for(0.05)
        update = self.while_spinning(run.update)
        post = None
        if run.evaluation_due(update):
            post = self.evaluate_spread(run.post_eval_conditions(update), update.genome)
        improved = run.record_post_eval(update, post)
        row = run.stats_row(update, post, wall_s=time.monotonic() - t0,
                            evaluators_alive=len(self.alive()), stamp=time.time())
        if improved:  # before the stats: the recorder closes a bag piece on the stats
            self.publish(es_names.BEST, convert.policy_msg(run.best, time.time()))
            self.run_dir.save_best(run.best, self.task)
        names = tuple(self.task.behaviour_names)
        self.publish(es_names.STATS, convert.stats_msg(
            row, update.episode_returns, update.episode_behaviour, names,
            post.mean_behaviour if post is not None else np.zeros(len(names))))
        if self.recorder is not None:
            self.recorder.generation_done(work.generation)
        self.run_dir.checkpoint(run)
        self.progress.generation(row, time.monotonic())

    def destroy_node(self) -> None:
        """Stop the env processes and the worker with the node."""
        run = getattr(self, "evolution", None)
        if isinstance(run, PPORun):
            run.close()
        worker = getattr(self, "_worker", None)
        if worker is not None:
            worker.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()


if __name__ == "__main__":
    sys.exit(main())
