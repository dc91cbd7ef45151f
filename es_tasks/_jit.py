"""``jit``: numba's ``njit`` with an on-disk cache that notices changes anywhere in our code.

numba's own cache key is the stamp of the file that defines the compiled function, so a
cached fused simulator keeps running a stale copy of a function it inlined from another file
(``recurrent_step`` from policies, the dynamics, the normaliser) after that file changes. The
locator below stamps every cached function of ``es_tasks`` with one fingerprint of all the
files holding numba code here instead, so any edit recompiles what depends on it. Should
numba's caching internals change shape, caching is switched off rather than risked.

fastmath stays off everywhere (numba's default): results must be deterministic and must not
depend on how a compiler chose to re-associate a sum.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numba

_ROOT = Path(__file__).resolve().parent
_NUMBA_SOURCES = (
    "_jit.py", "normaliser.py", "streams.py", "action_noise.py", "policies", "cartpole", "swarm",
    "pybullet",
)


@functools.lru_cache(maxsize=1)
def fingerprint() -> str:
    """sha256 over the names and contents of every file with numba code in ``es_tasks``."""
    digest = hashlib.sha256()
    for name in _NUMBA_SOURCES:
        path = _ROOT / name
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            digest.update(str(file.relative_to(_ROOT)).encode())
            digest.update(file.read_bytes())
    return digest.hexdigest()


def _install_locators() -> bool:
    try:
        from numba.core import caching

        bases = (
            caching.UserProvidedCacheLocator,
            caching.InTreeCacheLocator,
            caching.UserWideCacheLocator,
        )
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in 0.6x
        classes = impl._locator_classes
    except (ImportError, AttributeError):
        return False

    def make(base):
        class Locator(base):
            def get_source_stamp(self):
                return fingerprint()

            @classmethod
            def from_function(cls, py_func, py_file):
                if not Path(py_file).resolve().is_relative_to(_ROOT):
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = Locator.__qualname__ = f"EsTasks{base.__name__}"
        return Locator

    if not any(c.__name__.startswith("EsTasks") for c in classes):
        classes[:0] = [make(base) for base in bases]
    return True


CACHE = _install_locators()
jit = functools.partial(numba.njit, cache=CACHE)
