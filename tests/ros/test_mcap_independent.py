"""A real run's bag as tools outside the project see it: Foxglove and Lichtblick open MCAP files
by the schemas they embed, and decode with nothing else. Here the independent ``mcap`` and
``mcap-ros2-support`` readers (no rosbags, no es_optimizer) decode every message of every topic
of a run made by real recorder, evaluator and optimizer processes; each schema record holds the
complete ``ros2msg`` definition of its es_interfaces message as installed, the definitions of
the messages it nests included. The same bag's TensorBoard events (es-inspect --tensorboard)
read back equal to its rows."""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from system import run_short
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from conftest import REPO, isolated_ros_env
from es_optimizer.bag import tensorboard
from es_optimizer.bag.reader import read_run

RUN = "mcap-independent"
#: Every topic the recorder writes and the message each carries.
TOPICS = {"/es/generation": "es_interfaces/msg/Generation",
          "/es/stats": "es_interfaces/msg/GenerationStats",
          "/es/best": "es_interfaces/msg/Policy",
          "/es/evaluator_status": "es_interfaces/msg/EvaluatorStatus",
          "/es/final_test": "es_interfaces/msg/FinalTest"}
SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("mcap")
    return run_short(tmp, isolated_ros_env(), RUN, evaluators=1, max_generations=3,
                     final_test_episodes=2)


def storage_files(bag: Path) -> list[Path]:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    return [bag / name for name in meta["relative_file_paths"]]


def installed_text(typename: str) -> str:
    """The installed .msg file of ``typename`` (``pkg/msg/Name`` or ``pkg/Name``)."""
    package, _, name = typename.replace("/msg/", "/").partition("/")
    return (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text()


def lines_of(text: str) -> list[str]:
    """The fields and constants of a definition, comments and blank lines dropped."""
    lines = (re.sub(r"\s*=\s*", "=", line.split("#", 1)[0].strip()) for line in
             text.splitlines())
    return [" ".join(line.split()) for line in lines if line]


def sections(schema: str, name: str) -> dict[str, str]:
    """A ``ros2msg`` schema as {message type (``pkg/Name``): its text}, nested ones included."""
    parts = schema.split(SEPARATOR + "\n")
    found = {name.replace("/msg/", "/"): parts[0]}
    for part in parts[1:]:
        header, _, body = part.partition("\n")
        assert header.startswith("MSG: "), header
        found[header[5:].strip()] = body
    return found


def nested_types(text: str, package: str) -> set[str]:
    """The message types (``pkg/Name``) the fields of a definition use."""
    out = set()
    for line in lines_of(text):
        kind = re.sub(r"(\[[^]]*\]|<=\d+)$", "", line.split()[0])
        if "=" in line or kind in PRIMITIVES:
            continue  # a constant, or a primitive
        out.add(kind.replace("/msg/", "/") if "/" in kind else f"{package}/{kind}")
    return out


def test_every_schema_is_the_complete_installed_definition(bag):
    seen = set()
    for path in storage_files(bag):
        with open(path, "rb") as handle:
            summary = make_reader(handle).get_summary()
        assert summary is not None, path
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg", schema
            assert schema.name in TOPICS.values(), schema.name
            defined = sections(schema.data.decode(), schema.name)
            for section, text in defined.items():
                # the installed file as it is, comments and all; nothing left out
                assert text.rstrip("\n") == installed_text(section).rstrip("\n"), section
                missing = nested_types(text, section.split("/")[0]) - set(defined)
                assert not missing, f"{schema.name}: no definition of {missing}"
            seen.add(schema.name)
    assert seen == set(TOPICS.values())
    # every es message stamps a builtin_interfaces/Time, so every schema nests a definition
    assert all(nested_types(installed_text(t), "es_interfaces") == {"builtin_interfaces/Time"}
               for t in seen)


def test_every_message_decodes_with_the_independent_readers(bag):
    counts: Counter[str] = Counter()
    stats = []
    for path in storage_files(bag):
        with open(path, "rb") as handle:
            reader = make_reader(handle, decoder_factories=[DecoderFactory()])
            for schema, channel, _message, decoded in reader.iter_decoded_messages():
                assert channel.message_encoding == "cdr" and schema.name == TOPICS[channel.topic]
                assert decoded.run_id in (RUN, ""), channel.topic
                counts[channel.topic] += 1
                if channel.topic == "/es/stats":
                    stats.append(decoded)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert dict(counts) == {t: n for t, n in listed.items() if n}
    assert set(counts) == set(TOPICS), counts  # a message of every topic was decoded
    assert sum(counts.values()) == meta["message_count"]
    run = read_run(bag, arrays=False)
    assert [(m.generation, m.steps_used, m.fitness_best, m.post_eval_best) for m in stats] == \
        [(r.generation, r.steps_used, r.fitness_best, r.post_eval_best) for r in run.rows]


def test_es_inspect_tensorboard_of_the_real_run_equals_its_rows(bag, tmp_path):
    result = subprocess.run([sys.executable, "-m", "es_optimizer.inspect_cli", str(bag.parent),
                             "--tensorboard", str(tmp_path)], cwd=REPO, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    run = read_run(bag, arrays=False)
    events = EventAccumulator(str(tmp_path / RUN), size_guidance={"scalars": 0})
    events.Reload()
    assert {"reward/best", "reward/mean", "reward/post_eval", "weights/centre_abs_mean",
            "search/sigma_mean", "time/generation_s"} <= set(events.Tags()["scalars"])
    for tag, name in tensorboard.SCALARS:
        expected = [(r.steps_used, float(np.float32(getattr(r, name)))) for r in run.rows
                    if np.isfinite(getattr(r, name))]
        got = [(e.step, e.value) for e in events.Scalars(tag)] if expected else []
        assert got == expected, tag
