"""A rosbag2 bag written in finalised pieces, so that it stays readable after SIGKILL.

A rosbags ``Writer`` killed with SIGKILL leaves no ``metadata.yaml`` and a torn storage file
(docs/toolchain.md), so one long-lived writer would lose the whole run. Instead the bag directory
is one ordinary rosbag2 bag made of several storage files:

- Messages go to the *open piece*, a rosbags ``Writer`` in ``<bag>/.open/bag_<seq>/``.
- ``finish_piece()`` closes that writer (rosbags writes the piece's own metadata), moves its
  storage file into the bag directory as ``bag_<seq>.mcap`` (or ``.db3``) and then rewrites the
  bag's ``metadata.yaml`` atomically (temporary file, fsync, ``os.replace``) so that it lists
  every finished file in order, with summed topic counts, start time and duration.
- At every instant the metadata names only complete files, so a reader sees the bag as of the
  last finished piece; a SIGKILL loses only the open piece.
- Opening an existing bag appends to it (a resumed run). Leftovers of a crash are repaired
  first: a piece finalised but not yet listed is adopted (also one whose writer was killed
  after closing its storage file but before writing its metadata.yaml: rosbags embeds the
  piece's metadata in the file, and that is read back; and a finished file in the bag
  directory newer than every listed one), a torn open piece is moved to ``<bag>/.torn/``
  (``mcap recover`` may salvage it), an interrupted compaction is discarded. Afterwards the
  metadata lists exactly the storage files in the directory.
- rosbags' reader opens every file of a bag at once, so one file per generation would run into
  the open-file limit on long runs. Pieces are therefore *compacted*: when the last
  ``compact_fanout`` files have the same level they are merged into one file of the next level
  (``bag_<seq>_l<level>.<ext>``), written aside and swapped in by the same atomic metadata
  replacement. The number of files grows with the logarithm of the number of pieces.

Timestamps are forced to increase strictly in write order: both storage readers return
messages sorted by timestamp, so this keeps the order in which they were received.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys.store import Typestore

from es_optimizer import fast_yaml

VERSION = 9
EXTENSIONS = {"mcap": ".mcap", "sqlite3": ".db3"}
PLUGINS = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
FILE_RE = re.compile(r"^bag_(\d+)(?:_l(\d+))?\.(mcap|db3)$")
SEQ_RE = re.compile(r"^bag_(\d+)")
OPEN_DIR, COMPACT_DIR, TORN_DIR = ".open", ".compact", ".torn"


class Log(Protocol):
    """What the bag needs of a logger (rclpy's and the standard library's both fit)."""

    def info(self, message: str) -> Any: ...

    def warning(self, message: str) -> Any: ...


class SilentLog:
    """A log that says nothing (library use without a node)."""

    def info(self, message: str) -> None:
        pass

    def warning(self, message: str) -> None:
        pass


@dataclass(frozen=True)
class TopicSpec:
    """A topic the bag records: name, message type and the QoS its publisher offers."""

    topic: str
    msgtype: str
    qos: tuple[Qos, ...] = ()


@dataclass
class _FileEntry:
    path: str
    start: int
    duration: int
    count: int

    @property
    def end(self) -> int:
        return self.start + self.duration

    @property
    def level(self) -> int:
        match = FILE_RE.match(self.path)
        return int(match.group(2) or 0) if match else 0

    def dump(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "starting_time": {"nanoseconds_since_epoch": self.start},
            "duration": {"nanoseconds": self.duration},
            "message_count": self.count,
        }


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _embedded_metadata(path: Path, storage: str) -> dict[str, Any] | None:
    """The piece metadata rosbags embeds in a storage file when it closes it (mcap: the
    ``rosbag2`` metadata record; sqlite3: the ``metadata`` table), or None when the file is
    absent, torn (an mcap without its summary) or was never closed."""
    if not path.is_file():
        return None
    try:
        if storage == "mcap":
            texts = _mcap_metadata(path, "rosbag2", "serialized_metadata")
        else:
            import sqlite3

            with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
                texts = [row[0] for row in db.execute(
                    "SELECT metadata FROM metadata ORDER BY metadata_version DESC")]
        meta = fast_yaml.load(texts[0]) if texts and texts[0] else None
        needed = ("starting_time", "duration", "message_count", "topics_with_message_count")
        return meta if isinstance(meta, dict) and all(key in meta for key in needed) else None
    except Exception:  # any failure to read it means the file is not a complete piece
        return None


def _mcap_metadata(path: Path, name: str, key: str) -> list[str]:
    """The ``key`` values of the metadata records called ``name`` in the mcap file ``path``.

    rosbags' own reader checks first that the file is complete (its footer and summary): a
    torn file raises. Then the top-level records are walked (opcode, uint64 length, body);
    a Metadata record (0x0C) is a string name and a map of strings (mcap specification).
    """
    reader = McapReader(path)
    reader.open()  # raises ReaderError for a torn file
    reader.close()
    data = path.read_bytes()

    def string(at: int) -> tuple[str, int]:
        (size,) = struct.unpack_from("<I", data, at)
        return data[at + 4 : at + 4 + size].decode(), at + 4 + size

    found, pos = [], 8  # after the leading magic
    while pos + 9 <= len(data):
        opcode, (length,) = data[pos], struct.unpack_from("<Q", data, pos + 1)
        body = pos + 9
        if opcode in (0x0F, 0x02):  # DataEnd, Footer: no metadata after them
            break
        if opcode == 0x0C:
            record_name, at = string(body)
            (map_size,) = struct.unpack_from("<I", data, at)
            at, end = at + 4, at + 4 + map_size
            while record_name == name and at < end:
                item, at = string(at)
                value, at = string(at)
                if item == key:
                    found.append(value)
        pos = body + length
    return found


def load_metadata(bag: Path) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` mapping of ``bag``, or None when it has none."""
    path = bag / "metadata.yaml"
    if not path.exists():
        return None
    return fast_yaml.load(path.read_text())["rosbag2_bagfile_information"]


class PieceBag:
    """Appends finalised pieces to the rosbag2 bag at ``path`` (see the module docstring)."""

    def __init__(
        self,
        path: Path | str,
        storage: str = "mcap",
        *,
        typestore: Typestore,
        topics: Sequence[TopicSpec],
        compact_fanout: int = 32,
        custom_data: dict[str, str] | None = None,
        log: Log | None = None,
    ) -> None:
        if storage not in PLUGINS:
            raise ValueError(f"storage must be one of {sorted(PLUGINS)}, got {storage!r}")
        if compact_fanout == 1 or compact_fanout < 0:
            raise ValueError("compact_fanout must be 0 (no compaction) or at least 2")
        self.path = Path(path)
        self.store = typestore
        self.topics = {spec.topic: spec for spec in topics}
        self.fanout = compact_fanout
        self.custom_data = dict(custom_data or {})
        self.log: Log = log or SilentLog()
        self.files: list[_FileEntry] = []
        self._topic_meta: dict[str, dict[str, Any]] = {}
        self._topic_counts: dict[str, int] = {}
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._piece_count = 0
        self._last_ts = 0
        self.path.mkdir(parents=True, exist_ok=True)
        self.storage = self._load(storage)
        self._seq = self._scan_seq()
        self._recover()

    # --- state ----------------------------------------------------------------------------
    @property
    def topic_counts(self) -> dict[str, int]:
        """Messages per topic in the finished files (the open piece not included)."""
        return dict(self._topic_counts)

    @property
    def message_count(self) -> int:
        return sum(entry.count for entry in self.files)

    def _load(self, storage: str) -> str:
        meta = load_metadata(self.path)
        if meta is None:
            return storage
        found = meta["storage_identifier"]
        if found != storage:
            self.log.warning(
                f"{self.path} is a {found} bag; appending {found} pieces, not {storage}"
            )
        for item in meta.get("files") or []:
            self.files.append(
                _FileEntry(
                    item["path"],
                    item["starting_time"]["nanoseconds_since_epoch"],
                    item["duration"]["nanoseconds"],
                    item["message_count"],
                )
            )
        for item in meta["topics_with_message_count"]:
            name = item["topic_metadata"]["name"]
            self._topic_meta[name] = item["topic_metadata"]
            self._topic_counts[name] = item["message_count"]
        self.custom_data = {**(meta.get("custom_data") or {}), **self.custom_data}
        self._last_ts = max((entry.end for entry in self.files), default=0)
        return found

    def _next_seq(self) -> int:
        seq, self._seq = self._seq, self._seq + 1
        return seq

    def _scan_seq(self) -> int:
        """One more than any sequence number in use (listed, open, torn or stray)."""
        names = [entry.path for entry in self.files]
        for folder in (self.path, self.path / OPEN_DIR, self.path / TORN_DIR):
            if folder.is_dir():
                names += [item.name for item in folder.iterdir()]
        return 1 + max((int(m.group(1)) for n in names if (m := SEQ_RE.match(n))), default=-1)

    # --- crash repair ---------------------------------------------------------------------
    def _recover(self) -> None:
        """Bring the directory back to "metadata lists exactly the finished files"."""
        open_dir = self.path / OPEN_DIR
        listed = {entry.path for entry in self.files}
        for piece in sorted(open_dir.iterdir()) if open_dir.is_dir() else []:
            name = piece.name + EXTENSIONS[self.storage]
            if not (piece / "metadata.yaml").exists() and name not in listed:
                # Killed inside Writer.close(), after the storage file was finalised (with the
                # piece's metadata embedded) but before metadata.yaml was written: complete.
                embedded = _embedded_metadata(piece / name, self.storage)
                if embedded is not None:
                    (piece / "metadata.yaml").write_text(
                        fast_yaml.dump({"rosbag2_bagfile_information": embedded}))
            if (piece / "metadata.yaml").exists():  # finalised, killed before it was listed
                if (piece / name).exists():
                    os.replace(piece / name, self.path / name)
                if name not in listed and (self.path / name).exists():
                    self._add_finished(load_metadata(piece) or {}, name)
                    self._write_metadata()
                    self.log.info(f"adopted finished piece {name} left by an interrupted recorder")
                shutil.rmtree(piece)
            else:
                torn = self.path / TORN_DIR / f"{piece.name}-{time.strftime('%Y%m%dT%H%M%S')}"
                torn.parent.mkdir(exist_ok=True)
                os.replace(piece, torn)
                self.log.warning(
                    f"moved the unfinished piece of an interrupted recorder to {torn} "
                    "(its messages came after the last completed generation)"
                )
        shutil.rmtree(self.path / COMPACT_DIR, ignore_errors=True)
        self._adopt_or_discard_orphans()

    def _adopt_or_discard_orphans(self) -> None:
        """Make the directory hold exactly the listed storage files.

        An unlisted level-0 file newer than every listed file is a finished piece whose
        listing was lost (its ``.open`` folder gone): adopted when complete, so that no finished
        generation is missing from metadata.yaml. Every other unlisted file is a compaction's
        merged output (its sources are still listed) or a source it already merged (the merged
        file is listed and newer): discarded, as is a torn one.
        """
        listed = {entry.path for entry in self.files}
        newest = max((int(m.group(1)) for n in listed if (m := SEQ_RE.match(n))), default=-1)
        orphans = sorted((item for item in self.path.iterdir() if item.is_file()
                          and (m := FILE_RE.match(item.name)) and item.name not in listed),
                         key=lambda item: int(FILE_RE.match(item.name).group(1)))
        for item in orphans:
            match = FILE_RE.match(item.name)
            assert match is not None
            fresh = int(match.group(1)) > newest and not match.group(2)
            embedded = _embedded_metadata(item, self.storage) if fresh else None
            if embedded is None:
                item.unlink()
                continue
            self._add_finished(embedded, item.name)
            self._write_metadata()
            newest = int(match.group(1))
            self.log.info(f"adopted finished piece {item.name} left unlisted by an "
                          "interrupted recorder")

    # --- writing --------------------------------------------------------------------------
    def write(self, topic: str, timestamp: int, data: bytes) -> int:
        """Write one serialized message to the open piece; returns the timestamp used."""
        if self._writer is None:
            self._open_piece()
        assert self._writer is not None
        connection = self._connections.get(topic)
        if connection is None:
            spec = self.topics[topic]
            connection = self._writer.add_connection(
                spec.topic, spec.msgtype, typestore=self.store, offered_qos_profiles=spec.qos
            )
            self._connections[topic] = connection
        timestamp = max(int(timestamp), self._last_ts + 1)
        self._writer.write(connection, timestamp, data)
        self._last_ts = timestamp
        self._piece_count += 1
        return timestamp

    def _open_piece(self) -> None:
        folder = self.path / OPEN_DIR / f"bag_{self._next_seq():06d}"
        folder.parent.mkdir(exist_ok=True)
        self._writer = Writer(folder, version=VERSION, storage_plugin=PLUGINS[self.storage])
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        self._connections = {}
        self._piece_count = 0

    def finish_piece(self) -> str | None:
        """Finalise the open piece and list it in the bag; returns its file name (None if empty)."""
        writer, self._writer = self._writer, None
        if writer is None:
            return None
        folder = writer.path
        if self._piece_count == 0:
            writer.abort()
            shutil.rmtree(folder, ignore_errors=True)
            return None
        writer.close()
        name = folder.name + EXTENSIONS[self.storage]
        _fsync(folder / name)
        os.replace(folder / name, self.path / name)
        _fsync(self.path)
        self._add_finished(load_metadata(folder) or {}, name)
        self._write_metadata()
        shutil.rmtree(folder)
        self._compact()
        return name

    def close(self) -> None:
        """Finalise the open piece (the clean end of a recording)."""
        self.finish_piece()
        for folder in (self.path / OPEN_DIR, self.path / COMPACT_DIR):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()

    # --- metadata -------------------------------------------------------------------------
    def _add_finished(self, piece: dict[str, Any], name: str) -> None:
        start = piece["starting_time"]["nanoseconds_since_epoch"]
        self.files.append(
            _FileEntry(name, start, piece["duration"]["nanoseconds"], piece["message_count"])
        )
        for item in piece["topics_with_message_count"]:
            topic = item["topic_metadata"]["name"]
            self._topic_meta.setdefault(topic, item["topic_metadata"])
            self._topic_counts[topic] = self._topic_counts.get(topic, 0) + item["message_count"]

    def _topic_dump(self, topic: str) -> dict[str, Any]:
        if topic in self._topic_meta:
            return self._topic_meta[topic]
        spec = self.topics[topic]
        return {
            "name": spec.topic,
            "type": spec.msgtype,
            "serialization_format": "cdr",
            "offered_qos_profiles": dump_qos_v9(list(spec.qos)),
            "type_description_hash": self.store.hash_rihs01(spec.msgtype),
        }

    def _write_metadata(self) -> None:
        start = min((entry.start for entry in self.files), default=0)
        end = max((entry.end for entry in self.files), default=0)
        info = {
            "version": VERSION,
            "storage_identifier": self.storage,
            "relative_file_paths": [entry.path for entry in self.files],
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": self._topic_dump(topic), "message_count": count}
                for topic, count in self._topic_counts.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [entry.dump() for entry in self.files],
            "custom_data": self.custom_data or None,
            "ros_distro": "rosbags",
        }
        text = fast_yaml.dump({"rosbag2_bagfile_information": info}, sort_keys=False)
        tmp = self.path / "metadata.yaml.tmp"
        with tmp.open("w", encoding="utf8") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, self.path / "metadata.yaml")
        _fsync(self.path)

    # --- compaction -----------------------------------------------------------------------
    def _compact(self) -> None:
        while self.fanout and len(self.files) >= self.fanout:
            tail = self.files[-self.fanout :]
            level = tail[0].level
            if any(entry.level != level for entry in tail):
                return
            self._merge(tail, level + 1)

    def _merge(self, sources: list[_FileEntry], level: int) -> None:
        stem = f"bag_{self._next_seq():06d}_l{level}"
        folder = self.path / COMPACT_DIR / stem
        folder.parent.mkdir(exist_ok=True)
        with Writer(folder, version=VERSION, storage_plugin=PLUGINS[self.storage]) as writer:
            for key, value in self.custom_data.items():
                writer.set_custom_data(key, value)
            connections: dict[str, Connection] = {}
            for entry in sources:
                with Reader(self.path / entry.path) as reader:
                    for conn, timestamp, data in reader.messages():
                        if conn.topic not in connections:
                            connections[conn.topic] = writer.add_connection(
                                conn.topic,
                                conn.msgtype,
                                typestore=self.store,  # storage files do not keep the hash
                                offered_qos_profiles=conn.ext.offered_qos_profiles,
                            )
                        writer.write(connections[conn.topic], timestamp, data)
        name = stem + EXTENSIONS[self.storage]
        _fsync(folder / name)
        os.replace(folder / name, self.path / name)
        merged = _FileEntry(
            name,
            min(entry.start for entry in sources),
            max(entry.end for entry in sources) - min(entry.start for entry in sources),
            sum(entry.count for entry in sources),
        )
        self.files = [*self.files[: -len(sources)], merged]
        self._write_metadata()
        for entry in sources:
            (self.path / entry.path).unlink()
        shutil.rmtree(folder)
