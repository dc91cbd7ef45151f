"""QoS profiles of the es topics, in one place so that every node agrees.

Large generation messages need RELIABLE delivery (best effort lost half of 680 KB messages on
loopback); TRANSIENT_LOCAL lets an evaluator that joins late receive the current generation.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def kept(depth: int) -> QoSProfile:
    """RELIABLE and TRANSIENT_LOCAL, the last ``depth`` samples kept: the es topics differ only
    in how many samples a late joiner (or a lagging reader) may still need."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def volatile(depth: int) -> QoSProfile:
    """RELIABLE and VOLATILE, the last ``depth`` samples kept: for those listening now only
    (heartbeats, service calls), nothing kept for late joiners."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


#: /es/final_test and the recorder's acknowledgements: the latest value matters, late joiners
#: must get it.
LATCHED = kept(1)

#: /es/generation and /es/best: latched, and the last few kept. A RELIABLE writer that keeps
#: one sample drops it, unacknowledged, as soon as the next is written, so a recorder one
#: generation behind (a busy core, a slow disk, another run on the same cores) would lose
#: that generation's centre. Eight generations of slack cost 8 × 1.3 MB at Humanoid scale; a
#: late joiner receives up to eight, and evaluators keep only the newest of each run.
RECENT = kept(8)

#: Readers of the latched topics: several runs share them (one latched sample per optimizer),
#: so a reader must hold more than one sample, or one run's generation could hide another's.
LATCHED_READER = kept(64)

#: /es/stats: every generation's summary must reach the recorder, none dropped; a recorder or
#: monitor that (re)joins late still receives the last thousand generations.
STREAM = kept(1000)

#: /es/evaluator_status heartbeats: losing one is harmless.
HEARTBEAT = volatile(10)

#: Every es service (request_work, submit_results, ~/evaluate) and its clients. rclpy's
#: default keeps ten samples. When dozens of evaluators ask at once, the service's reader
#: drops the oldest requests before the node takes them; and since every reply reaches every
#: client of a service on rmw_fastrtps, a client's reader can lose its own reply among ten
#: others'. Each loser waits for its re-send (2 s) (docs/scaling.md, "Service queues deep
#: enough for every evaluator"). Requests and replies are small (but a post-evaluation's
#: genome); keep more than any pool of evaluators sends at once.
SERVICE = volatile(1024)
