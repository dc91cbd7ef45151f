"""A rosbags type store that knows the es_interfaces messages.

The definitions come from the installed ``.msg`` files (share/es_interfaces/msg), the very
files rosidl generated the runtime types from, so a bag's metadata records the same names
(``es_interfaces/msg/Generation``) and type hashes a ROS 2 recorder would.
"""

from __future__ import annotations

import functools
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

INTERFACE_PACKAGE = "es_interfaces"


def interface_dir() -> Path:
    """Directory of the installed es_interfaces .msg files."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(INTERFACE_PACKAGE)) / "msg"


@functools.cache
def es_typestore() -> Typestore:
    """ROS 2 Jazzy's standard types plus every es_interfaces message."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for path in sorted(interface_dir().glob("*.msg")):
        name = f"{INTERFACE_PACKAGE}/msg/{path.stem}"
        types.update(get_types_from_msg(path.read_text(), name))
    store.register(types)
    return store


def trim_cdr(store: Typestore, raw: bytes | memoryview, typename: str) -> bytes:
    """Cut the trailing padding rmw_fastrtps leaves after a serialized message.

    rclpy/Fast DDS size the CDR buffer by an upper bound (e.g. alignment reserved for empty
    sequences of 8-byte values), so a serialized Generation can end in up to ~8 bytes per
    such sequence of zeros. rosbags' reader rejects more than 3 trailing bytes; cutting the
    payload at the end of its last field gives the exact message, byte for byte.
    """
    data = memoryview(raw)
    if len(data) < 4 or bytes(data[:2]) not in {b"\x00\x00", b"\x00\x01"}:
        raise ValueError(f"not a CDR payload for {typename}")
    msgdef = store.get_msgdef(typename)
    decode = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    _, end = decode(data[4:], 0, msgdef.cls, store)
    return bytes(data[: 4 + end])
