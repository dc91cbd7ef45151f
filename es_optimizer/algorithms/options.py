"""Declarative option checking for the algorithms.

Options arrive from YAML parameter files and the command line, so a typo or an out-of-range
value must fail at construction with a message that names the option and its valid range,
not later as a ``TypeError`` deep inside an update. Each algorithm declares its options as a
mapping name -> :class:`Option`; :func:`parse_options` applies defaults and checks.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

# A checker gets (algorithm name, option name, value, num_params) and returns the clean value.
Checker = Callable[[str, str, Any, int], Any]


@dataclass(frozen=True)
class Option:
    """One option: its default (``None`` = derived by the algorithm) and its checker."""

    default: Any
    check: Checker
    doc: str


def _fail(algo: str, name: str, valid: str, value: Any) -> ValueError:
    return ValueError(f"{algo}: option {name!r} must be {valid}, got {value!r}")


def integer(low: int, high: int | None = None, even: bool = False) -> Checker:
    """An integer in [low, high] (high None: unbounded), optionally even."""
    valid = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"
    if even:
        valid = "an even " + valid.removeprefix("an ")

    def check(algo: str, name: str, value: Any, _n: int) -> int:
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        if not ok or value < low or (high is not None and value > high) or (even and value % 2):
            raise _fail(algo, name, valid, value)
        return int(value)

    return check


def real(low: float, high: float = math.inf, low_open: bool = False) -> Checker:
    """A finite real number in [low, high] (or (low, high] when low_open)."""
    bracket = "(" if low_open else "["
    valid = f"a finite number in {bracket}{low}, {high}]"

    def check(algo: str, name: str, value: Any, _n: int) -> float:
        ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if not ok or not math.isfinite(value):
            raise _fail(algo, name, valid, value)
        too_low = value <= low if low_open else value < low
        if too_low or value > high:
            raise _fail(algo, name, valid, value)
        return float(value)

    return check


def choice(*values: str) -> Checker:
    """One of a fixed set of strings."""
    valid = "one of " + ", ".join(repr(v) for v in values)

    def check(algo: str, name: str, value: Any, _n: int) -> str:
        if value not in values:
            raise _fail(algo, name, valid, value)
        return str(value)

    return check


def boolean() -> Checker:
    """A bool (YAML true/false)."""

    def check(algo: str, name: str, value: Any, _n: int) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise _fail(algo, name, "true or false", value)
        return bool(value)

    return check


def vector() -> Checker:
    """A finite float64 vector with num_params entries (copied)."""

    def check(algo: str, name: str, value: Any, n: int) -> np.ndarray:
        try:
            array = np.array(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise _fail(algo, name, f"a sequence of {n} finite numbers", value) from None
        if array.shape != (n,) or not np.all(np.isfinite(array)):
            shown = f"an array of shape {np.shape(value)}" if np.ndim(value) else value
            raise _fail(algo, name, f"a sequence of {n} finite numbers", shown)
        return array

    return check


def mapping() -> Checker:
    """A string-keyed mapping (copied into a dict)."""

    def check(algo: str, name: str, value: Any, _n: int) -> dict[str, Any]:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise _fail(algo, name, "a mapping with string keys", value)
        return dict(value)

    return check


def parse_options(
    algo: str, spec: Mapping[str, Option], given: Mapping[str, Any], num_params: int
) -> dict[str, Any]:
    """Defaults overridden by ``given``, every value checked; unknown names rejected."""
    unknown = sorted(set(given) - set(spec))
    if unknown:
        valid = ", ".join(sorted(spec))
        raise ValueError(f"{algo}: unknown option(s) {', '.join(unknown)}; valid options: {valid}")
    parsed: dict[str, Any] = {}
    for name, option in spec.items():
        value = given.get(name, option.default)
        # None is accepted only where the default is None: "let the algorithm derive it".
        derived = value is None and option.default is None
        parsed[name] = None if derived else option.check(algo, name, value, num_params)
    return parsed
