"""Atomic checkpoints: a crash mid-write leaves the previous checkpoint intact."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

from es_optimizer.run.writes import write_atomic


def serialised(state: dict[str, Any]) -> bytes:
    return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)


def save(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically (temporary file, fsync, rename)."""
    write_atomic(path, serialised(state))


def load(path: Path) -> dict[str, Any]:
    with open(path, "rb") as handle:
        return pickle.load(handle)
