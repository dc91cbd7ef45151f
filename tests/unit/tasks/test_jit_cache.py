"""The numba kernels are cached on disk, keyed by a fingerprint of all our numba sources."""

from numba.core import caching

from es_tasks import _jit


def test_disk_cache_is_enabled_with_our_locators():
    assert _jit.CACHE, "numba caching internals changed: kernels recompile in every process"
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    assert impl._locator_classes[0].__name__.startswith("EsTasks")


def test_fingerprint_covers_every_numba_source():
    files = {p.name for name in _jit._NUMBA_SOURCES for p in
             ((_jit._ROOT / name).rglob("*.py") if (_jit._ROOT / name).is_dir()
              else [_jit._ROOT / name])}
    for module in ("dynamics.py", "rollout.py", "recurrent.py", "normaliser.py", "world.py"):
        assert module in files
    assert len(_jit.fingerprint()) == 64
