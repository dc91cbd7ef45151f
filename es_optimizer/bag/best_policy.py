"""A run's best policy from its bag alone: the last ``/es/best`` Policy message.

A robot may have nothing but the bag (no run directory): the Policy message carries all a
controller needs (task, policy spec, genome, normaliser, action bounds of bin outputs). Only
the ``/es/best`` connection is read, so a Humanoid bag's hundreds of 1.3 MB Generation
messages are skipped rather than decoded as :func:`es_optimizer.bag.reader.read_run` would.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError

from es_optimizer.run.records import BestPolicy

from .reader import BagError, find_bag
from .topics import BEST


def best_policy_from_bag(path: Path | str) -> BestPolicy:
    """The last Policy on ``/es/best`` in the bag at ``path`` (a bag directory, a run
    directory holding ``bag/``, or one .mcap/.db3 file: see :func:`find_bag`).

    Raises :class:`BagError` (one line) when the bag cannot be read or holds no policy.
    """
    bag = find_bag(path)
    last = None
    try:
        with AnyReader([bag]) as reader:
            wanted = [c for c in reader.connections if c.topic == BEST]
            for conn, _t_ns, raw in reader.messages(connections=wanted) if wanted else ():
                last = reader.deserialize(raw, conn.msgtype)
    except (AnyReaderError, ReaderError) as err:
        raise BagError(f"{bag}: cannot read the bag: {err}") from err
    if last is None:
        raise BagError(f"{bag}: no {BEST} message in the bag (the run found no best policy "
                       f"yet)")
    return BestPolicy.from_message(last)
