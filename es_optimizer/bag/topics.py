"""The topics an es_ros2 bag holds and their message types, in the bag's absolute names.

The names are those of ``es_optimizer.ros.names`` resolved in the root namespace (a bag
records ``/es/...``; a run started under ``-r __ns:=/lab`` records ``/lab/es/...``, which
these constants do not match). They live apart from both the reader and the recording so that
neither has to import the other to learn them.
"""

from __future__ import annotations

from es_optimizer.ros import names


def bag_topic(name: str) -> str:
    """The bag's name of the topic ``name`` (es_optimizer.ros.names) in the root namespace."""
    return "/" + name


GENERATION = bag_topic(names.GENERATION)
STATS = bag_topic(names.STATS)
BEST = bag_topic(names.BEST)
STATUS = bag_topic(names.EVALUATOR_STATUS)
FINAL = bag_topic(names.FINAL_TEST)

#: What each recorded topic carries.
MSGTYPES = {
    GENERATION: "es_interfaces/msg/Generation",
    STATS: "es_interfaces/msg/GenerationStats",
    BEST: "es_interfaces/msg/Policy",
    STATUS: "es_interfaces/msg/EvaluatorStatus",
    FINAL: "es_interfaces/msg/FinalTest",
}
