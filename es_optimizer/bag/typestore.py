"""A rosbags type store that knows the es_interfaces messages.

The definitions come from the installed ``.msg`` files (share/es_interfaces/msg), the very
files rosidl generated the runtime types from, so a bag's metadata records the same names
(``es_interfaces/msg/Generation``) and type hashes a ROS 2 recorder would. The definition a
bag embeds for each topic (the MCAP schema record, the ``ros2msg`` text that Foxglove and
Lichtblick decode by) is likewise the installed text, comments included, followed by that of
every message it nests, each after the separator line and ``MSG: <package>/<Name>`` of the
``ros2msg`` format; rosbags alone would embed a definition regenerated from the parsed fields,
constants first and without the comments that document each field.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from rosbags.typesys import get_types_from_msg
from rosbags.typesys.store import Typestore
from rosbags.typesys.stores import ros2_jazzy

INTERFACE_PACKAGE = "es_interfaces"
#: What separates the nested definitions of a ``ros2msg`` text (rosbag2's and rosbags' line).
SEPARATOR = "=" * 80


def interface_dir() -> Path:
    """Directory of the installed es_interfaces .msg files."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(INTERFACE_PACKAGE)) / "msg"


def installed_text(typename: str) -> str:
    """The installed ``.msg`` file of ``typename`` (``pkg/msg/Name``), ending in a newline."""
    from ament_index_python.packages import get_package_share_directory

    package, _, name = typename.partition("/msg/")
    text = (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text()
    return text if text.endswith("\n") else text + "\n"


class InstalledDefinitions(Typestore):
    """ROS 2 Jazzy's types, whose ROS 2 message definitions are the installed ``.msg`` texts."""

    def __init__(self) -> None:
        super().__init__(ros2_jazzy)
        #: Definitions and hashes already made: every bag piece adds its topics again (a
        #: piece a second), and making them reads the .msg files and walks the types anew.
        #: A registered type cannot change (rosbags refuses another definition of it).
        self._definitions: dict[tuple[str, int], tuple[str, str]] = {}
        self._hashes: dict[str, str] = {}

    def hash_rihs01(self, typename: str) -> str:
        """rosbags' RIHS01 hash of ``typename``, made once."""
        if typename not in self._hashes:
            self._hashes[typename] = super().hash_rihs01(typename)
        return self._hashes[typename]

    def generate_msgdef(self, typename: str, ros_version: int = 1) -> tuple[str, str]:
        """``typename``'s installed definition and those of the messages it nests (depth
        first, each once, in rosbags' order); for ROS 1, or a type whose package is not
        installed, rosbags' regenerated one. The hash is rosbags' either way. Made once."""
        key = (typename, ros_version)
        if key not in self._definitions:
            self._definitions[key] = self._definition(typename, ros_version)
        return self._definitions[key]

    def _definition(self, typename: str, ros_version: int) -> tuple[str, str]:
        generated, md5sum = super().generate_msgdef(typename, ros_version)
        if ros_version != 2:
            return generated, md5sum
        nested: dict[str, tuple[str, str]] = {}
        self.gendefhash(typename, nested, ros_version)
        try:
            texts = [installed_text(typename)] + [
                f"{SEPARATOR}\nMSG: {name.replace('/msg/', '/')}\n{installed_text(name)}"
                for name in nested]
        except (LookupError, OSError):  # PackageNotFoundError is a KeyError
            return generated, md5sum
        return "".join(texts), md5sum


@functools.cache
def es_typestore() -> Typestore:
    """ROS 2 Jazzy's standard types plus every es_interfaces message."""
    store = InstalledDefinitions()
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
    return decode_cdr(store, raw, typename)[0]


def decode_cdr(store: Typestore, raw: bytes | memoryview, typename: str) -> tuple[bytes, Any]:
    """The message trimmed as :func:`trim_cdr` does, and the message itself: finding its end
    decodes it, so a caller that needs both decodes once."""
    data = memoryview(raw)
    if len(data) < 4 or bytes(data[:2]) not in {b"\x00\x00", b"\x00\x01"}:
        raise ValueError(f"not a CDR payload for {typename}")
    msgdef = store.get_msgdef(typename)
    decode = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    message, end = decode(data[4:], 0, msgdef.cls, store)
    return bytes(data[: 4 + end]), message


def peek_run_id(raw: bytes | memoryview) -> str | None:
    """The ``run_id`` of a serialized message whose first fields are ``builtin_interfaces/Time
    stamp`` and ``string run_id`` (Generation, GenerationStats, Policy, FinalTest), read from
    its bytes without decoding the rest; None where the bytes do not look like that (the
    caller then decodes the whole message, which says what is wrong)."""
    data = bytes(raw[:4096])
    if len(data) < 20 or data[:2] != b"\x00\x01":  # little-endian CDR: what rmw_fastrtps sends
        return None
    length = int.from_bytes(data[12:16], "little")  # after the header and the 8-byte stamp
    if not 1 <= length <= len(data) - 16 or data[16 + length - 1] != 0:
        return None
    try:
        return data[16:16 + length - 1].decode()
    except UnicodeDecodeError:
        return None
