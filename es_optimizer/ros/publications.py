"""What an optimizer publishes and saves, in the order the recorder and a resumed run need.

A finished generation's best policy (when it improved) goes out before its statistics, because
the recorder closes a bag piece on the statistics; the messages the recorder has not confirmed
are kept (:class:`~es_optimizer.ros.recorder_link.RecorderLink`) on disk before a checkpoint is
written, so every checkpointed generation can be re-sent to a recorder that missed it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from rclpy.node import Node

from es_interfaces.msg import FinalTest, Generation, GenerationStats, Policy
from es_optimizer.dispatch.driver import Outcome
from es_optimizer.evaluation import GenerationWork
from es_optimizer.ros import convert, names
from es_optimizer.ros.gate import RequestGate
from es_optimizer.ros.qos import LATCHED, RECENT, STREAM
from es_optimizer.ros.recorder_link import RecorderLink
from es_optimizer.run.config import RunConfig
from es_optimizer.run.post_eval import EpisodeResults
from es_optimizer.run.records import BestPolicy
from es_optimizer.run.records import FinalTest as FinalTestRecord
from es_optimizer.storage.outbox import Outbox
from es_optimizer.storage.run_dir import RunDirectory
from es_tasks.base import Task

if TYPE_CHECKING:
    from es_optimizer.bag.recording import Recording


class Publications:
    """The run's publishers, its recorder link (when it waits for a recorder) and its run
    directory's writes."""

    def __init__(self, node: Node, config: RunConfig, task: Task, run_dir: RunDirectory,
                 gate: RequestGate, spin: Callable[[float], None]) -> None:
        self.task, self.run_dir, self.sign = task, run_dir, gate.sign
        self.publishers_by_topic = {
            topic: (node.create_publisher(kind, topic, qos), kind) for topic, kind, qos in (
                (names.GENERATION, Generation, RECENT), (names.STATS, GenerationStats, STREAM),
                (names.BEST, Policy, RECENT))}
        self.pub_final = node.create_publisher(FinalTest, names.FINAL_TEST, LATCHED)
        self.recorder: RecorderLink | None = None
        self._unsaved_best: BestPolicy | None = None  # improved since the last checkpoint
        if config.wait_for_recorder or config.record_in_process:
            outbox = Outbox(run_dir.path / "outbox", run_dir.writes)
            self.recorder = RecorderLink(node, config.run_id, outbox, config.recorder_timeout_s,
                                         spin, self.publishers_by_topic,
                                         gate.acknowledgement,
                                         local=self._recording(config, node)
                                         if config.record_in_process else None)

    @staticmethod
    def _recording(config: RunConfig, node: Node) -> Recording:
        """The run's bag written here (``record_in_process``), with the recorder node's
        defaults but no settle time (a Policy is handed over before its statistics) and the
        run's ``record_piece_interval_s``. Imported
        here: rosbags is ~0.2 s of every other optimizer's start-up."""
        from es_optimizer.recorder_node import open_recording

        return open_recording({"runs_dir": config.runs_dir, "run_id": config.run_id,
                               "settle_s": 0.0,
                               "piece_interval_s": config.record_piece_interval_s},
                              node.get_logger())

    def publish(self, topic: str, msg: Any) -> None:
        """Sign and publish one of the run's messages (through the recorder link, which keeps
        it until the recorder has it on disk)."""
        self.sign(msg)
        if self.recorder is None:
            self.publishers_by_topic[topic][0].publish(msg)
        else:
            self.recorder.publish(topic, msg)

    def generation(self, work: GenerationWork) -> None:
        self.publish(names.GENERATION, convert.generation_msg(work, time.time()))

    def holds(self, generation: int) -> bool:
        """Whether ``generation`` must stay open until the recorder has it (the first)."""
        return self.recorder is not None and self.recorder.holds_first_generation(generation)

    def finished(self, done: Outcome, post: EpisodeResults | None) -> None:
        """A finished generation: best policy, statistics, checkpoint. The best policy's files
        are written with the checkpoint, not at every improvement (a quarter of the double
        pole's generations improve, each ~1.5 ms of CPU to write): they then always agree with
        the checkpoint, and the last generation has one."""
        if done.improved:  # before the stats: the recorder closes a bag piece on the stats
            self.publish(names.BEST, convert.policy_msg(done.best, time.time()))
            self._unsaved_best = done.best
        behaviour_names = tuple(self.task.behaviour_names)
        self.publish(names.STATS, convert.stats_msg(
            done.row, done.fitness, done.behaviour, behaviour_names,
            post.mean_behaviour if post is not None else np.zeros(len(behaviour_names))))
        if self.recorder is not None:
            self.recorder.generation_done(done.generation)
        if done.state is not None:  # checkpoint_interval_s: not every generation has one
            if self.recorder is not None:
                self.recorder.keep_through(done.generation)
            if self._unsaved_best is not None:
                self.run_dir.save_best(self._unsaved_best, self.task)
                self._unsaved_best = None
            self.run_dir.checkpoint_state(done.state)

    def final_test(self, test: FinalTestRecord) -> None:
        """The run's result: /es/final_test and ``final_test.yaml``."""
        msg = self.sign(convert.final_test_msg(test))
        self.pub_final.publish(msg)
        if self.recorder is not None:
            self.recorder.final_test(msg)
        self.run_dir.save_final_test(test)
