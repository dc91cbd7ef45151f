"""The checkpoint's bytes: written atomically by the run directory
(:meth:`~es_optimizer.storage.run_dir.RunDirectory.checkpoint_state`, through
:func:`~es_optimizer.storage.writes.write_atomic`), so a crash mid-write leaves the previous
checkpoint intact."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any


def serialised(state: dict[str, Any]) -> bytes:
    return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)


def load(path: Path) -> dict[str, Any]:
    with open(path, "rb") as handle:
        return pickle.load(handle)
