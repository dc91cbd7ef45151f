"""The type store makes each definition and hash once (every bag piece adds its topics anew),
and what it gives is what a store that never cached gives."""

from __future__ import annotations

from es_optimizer.bag.typestore import InstalledDefinitions, es_typestore

TYPES = ("es_interfaces/msg/Generation", "es_interfaces/msg/GenerationStats",
         "es_interfaces/msg/Policy", "std_msgs/msg/Header")


def test_cached_definitions_and_hashes_are_those_made_anew():
    store = es_typestore()
    for name in TYPES:
        first = store.generate_msgdef(name, ros_version=2)
        assert store.generate_msgdef(name, ros_version=2) is first  # made once
        fresh = InstalledDefinitions()
        fresh.register({k: v for k, v in store.fielddefs.items() if k.startswith("es_")})
        assert fresh.generate_msgdef(name, ros_version=2) == first
        assert fresh.hash_rihs01(name) == store.hash_rihs01(name)
        assert store.generate_msgdef(name, ros_version=1) != first  # keyed by ROS version

