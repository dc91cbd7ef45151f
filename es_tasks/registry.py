"""Name → task factory registry.

Task modules register themselves lazily: the registry maps a name to the *module path*
of its factory, so that ``es_tasks.names()`` is cheap and importing ``es_tasks`` does not
import MuJoCo or PyBullet. A name whose module is not present yet (a task family still to
come) is not listed.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

# name -> "module:attribute" of a callable(**options) -> Task
_FACTORIES: dict[str, str] = {}
_LOADED: dict[str, Callable[..., Any]] = {}


def register(name: str, factory_path: str) -> None:
    """Register ``name`` as built by the callable at ``"package.module:attribute"``."""
    if name in _FACTORIES and _FACTORIES[name] != factory_path:
        raise ValueError(f"task {name!r} is already registered to {_FACTORIES[name]}")
    _FACTORIES[name] = factory_path


def names() -> list[str]:
    """Sorted names of every registered task."""
    return sorted(_FACTORIES)


def family_of(name: str) -> str:
    """The simulator family of task ``name``: registry names are ``<family>/<Problem>``, and
    the family names the evaluator executable that serves it (``<family>_evaluator``)."""
    if name not in _FACTORIES:
        valid = ", ".join(names()) or "(none registered)"
        raise KeyError(f"unknown task {name!r}; valid tasks: {valid}")
    return name.split("/", 1)[0]


def make(name: str, **options: Any) -> Any:
    """Build the task registered as ``name`` with its options (e.g. ``reward="es"``)."""
    if name not in _FACTORIES:
        valid = ", ".join(names()) or "(none registered)"
        raise KeyError(f"unknown task {name!r}; valid tasks: {valid}")
    if name not in _LOADED:
        module_name, attribute = _FACTORIES[name].split(":")
        _LOADED[name] = getattr(importlib.import_module(module_name), attribute)
    return _LOADED[name](**options)


def _frozen(value: Any) -> Any:
    """A hashable key that tells apart every pair of option values a task can tell apart:
    mappings by their sorted items, sequences element-wise, and each scalar with its type
    (``1``, ``1.0`` and ``True`` are equal in Python but not to an option check)."""
    if isinstance(value, dict):
        return ("dict", tuple(sorted((str(k), _frozen(v)) for k, v in value.items())))
    if isinstance(value, (list, tuple)):
        return ("seq", tuple(_frozen(v) for v in value))
    return (type(value).__name__, value)


_CACHE: dict[tuple[str, Any], Any] = {}
_CACHE_SIZE = 8


def task_for(name: str, options: dict[str, Any]) -> Any:
    """One task instance per (name, options) and process: simulators are costly to build, and
    every lease of a run names the same task."""
    key = (name, _frozen(options))
    task = _CACHE.pop(key, None)  # re-inserted below: the least recently used goes first
    if task is None:
        task = make(name, **options)
        if len(_CACHE) >= _CACHE_SIZE:
            del _CACHE[next(iter(_CACHE))]
    _CACHE[key] = task
    return task
