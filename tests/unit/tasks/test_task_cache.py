"""es_tasks.task_for: one task per (name, options) and process, options told apart by type,
the least recently used dropped first."""

from __future__ import annotations

import pytest

import es_tasks
from es_tasks import registry

NAME = "load/DoublePole"  # a load generator: nothing to simulate, cheap to build


def test_the_same_options_give_the_same_task_and_typed_values_do_not():
    registry._CACHE.clear()
    first = es_tasks.task_for(NAME, {"episode_steps": 5})
    assert es_tasks.task_for(NAME, {"episode_steps": 5}) is first
    with pytest.raises(ValueError, match=r"must be an integer >= 1, got 5\.0"):
        es_tasks.task_for(NAME, {"episode_steps": 5.0})  # 5.0 == 5, but not to the check


def test_the_least_recently_used_task_goes_first():
    registry._CACHE.clear()
    kept = es_tasks.task_for(NAME, {"episode_steps": 1})
    for steps in range(2, registry._CACHE_SIZE + 1):
        es_tasks.task_for(NAME, {"episode_steps": steps})
    assert es_tasks.task_for(NAME, {"episode_steps": 1}) is kept  # used again: now the newest
    es_tasks.task_for(NAME, {"episode_steps": 100})  # one more than the cache holds
    assert es_tasks.task_for(NAME, {"episode_steps": 1}) is kept
    assert len(registry._CACHE) == registry._CACHE_SIZE
