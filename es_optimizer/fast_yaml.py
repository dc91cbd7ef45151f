"""PyYAML with libyaml's C parser and emitter where PyYAML has them: the same documents and
values (the resolvers stay PyYAML's), about ten times faster. Used where YAML is on a hot path:
every finished bag piece rewrites the bag's metadata, every lease carries the task options and
policy spec as YAML, and reading a bag parses the YAML fields of each of its messages (the
study's status page reads the running runs' bags every few seconds)."""

from __future__ import annotations

from typing import Any

import yaml

SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
SafeDumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def load(text: str) -> Any:
    """``yaml.safe_load(text)``, with the C parser."""
    return yaml.load(text, Loader=SafeLoader)


def dump(data: Any, **options: Any) -> str:
    """``yaml.safe_dump(data, **options)``, with the C emitter."""
    return yaml.dump(data, Dumper=SafeDumper, **options)
