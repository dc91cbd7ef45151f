"""Fast DDS shared-memory files that no live process uses, found and removed.

Fast DDS carries messages between the processes of one machine through files in /dev/shm: a
segment per participant (``fastrtps_<16 hex>`` with its lock ``…_el``) and a port per listening
locator (``fastrtps_port<N>`` with ``…_el``/``…_sl`` locks and the semaphore
``sem.fastrtps_port<N>_mutex``). A process killed with SIGKILL leaves its files behind, and one
killed while it made a port leaves the port half-made: the next participant that opens that
port spins for ever (docs/toolchain.md, "Stale shared memory"). Fast DDS's own
``fastdds shm clean`` removes the groups whose lock file nobody holds, but a port killed before
its lock file existed has no lock to test and stays.

Here a group of files is stale when no live process has any of its files open or mapped (read
from ``/proc/<pid>/fd`` and ``/proc/<pid>/maps``, which covers the lock files Fast DDS holds
open and the segments and semaphores it maps), none of its lock files is locked, and every file
is older than a grace period (a process may be between creating a file and mapping it). Only
files of this user are considered: another user's are neither visible in its processes' /proc
entries nor removable from the sticky /dev/shm.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

SHM_DIR = Path("/dev/shm")
#: Seconds a file must have existed before it may be stale: longer than any participant takes
#: between creating a file and opening or mapping it.
GRACE_S = 30.0

_SEGMENT = re.compile(r"^fastrtps_([0-9a-z]{16})(_el|_sl)?$")
_PORT = re.compile(r"^(?:sem\.)?fastrtps_port(\d{1,5})(_el|_sl|_mutex)?$")


@dataclass(frozen=True)
class Cleaning:
    """What :func:`clean` found: groups removed, groups in use, files removed."""

    removed_groups: int
    in_use_groups: int
    removed_files: int

    def summary(self) -> str:
        return (f"removed {self.removed_groups} stale Fast DDS shared-memory group(s) "
                f"({self.removed_files} files) from {SHM_DIR}; {self.in_use_groups} in use")


def group_of(name: str) -> str | None:
    """The group a Fast DDS file belongs to (``segment:<id>`` or ``port:<n>``), or None for a
    file that is not Fast DDS's."""
    if match := _SEGMENT.match(name):
        return f"segment:{match.group(1)}"
    if match := _PORT.match(name):
        return f"port:{match.group(1)}"
    return None


def files_in_use(proc: Path = Path("/proc"), shm_dir: Path = SHM_DIR) -> set[str]:
    """Names of the files in ``shm_dir`` that a live process has open or mapped."""
    prefix = str(shm_dir).rstrip("/") + "/"
    used: set[str] = set()
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            for fd in (entry / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith(prefix):
                    used.add(target[len(prefix):].removesuffix(" (deleted)"))
            with open(entry / "maps") as maps:
                for line in maps:
                    path = line.rstrip("\n").partition(prefix)[2]
                    if path:
                        used.add(path.removesuffix(" (deleted)"))
        except OSError:  # the process ended while it was read, or is not ours to read
            continue
    return used


def _locked(path: Path) -> bool:
    """Whether another process holds a lock on ``path`` (Fast DDS's liveness test)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def stale_groups(shm_dir: Path = SHM_DIR, in_use: Iterable[str] | None = None,
                 now: float | None = None, grace_s: float = GRACE_S,
                 ) -> tuple[dict[str, list[Path]], int]:
    """The stale groups of ``shm_dir`` (group → its files) and how many groups are in use."""
    now = time.time() if now is None else now
    used = set(files_in_use(shm_dir=shm_dir) if in_use is None else in_use)
    groups: dict[str, list[Path]] = {}
    uid = os.getuid()
    try:
        names = os.listdir(shm_dir)
    except FileNotFoundError:
        return {}, 0
    for name in names:
        group = group_of(name)
        if group is not None:
            groups.setdefault(group, []).append(shm_dir / name)
    stale: dict[str, list[Path]] = {}
    for group, paths in groups.items():
        try:
            stats = [path.lstat() for path in paths]
        except FileNotFoundError:  # its owner is removing it right now
            continue
        if (any(st.st_uid != uid or now - st.st_mtime < grace_s for st in stats)
                or any(path.name in used for path in paths)
                or any(path.name.endswith(("_el", "_sl")) and _locked(path) for path in paths)):
            continue
        stale[group] = paths
    return stale, len(groups) - len(stale)


def clean(shm_dir: Path = SHM_DIR, grace_s: float = GRACE_S) -> Cleaning:
    """Remove the stale groups of ``shm_dir`` (see the module doc)."""
    stale, in_use = stale_groups(shm_dir, grace_s=grace_s)
    removed = 0
    for paths in stale.values():
        for path in paths:
            try:
                path.unlink()
                removed += 1
            except FileNotFoundError:
                pass
    return Cleaning(len(stale), in_use, removed)


def main() -> int:
    """``python -m es_optimizer.ros.shm``: clean, and say what was done."""
    print(clean().summary())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
