"""A run host's input (es_optimizer.run_host): one JSON job per line, refused with a reason."""

from __future__ import annotations

import pytest

from es_optimizer.run_host import read_job


def test_a_job_is_the_runs_ros_arguments_and_its_log():
    assert read_job('{"ros_args": ["--params-file", "p.yaml", "-p", "seed:=3"], '
                    '"log": "runs/r/logs/optimizer.log"}\n') == (
        ["--params-file", "p.yaml", "-p", "seed:=3"], "runs/r/logs/optimizer.log")


@pytest.mark.parametrize(("line", "reason"), [
    ("not json", "one JSON object per line"),
    ('["--params-file"]', "exactly the keys 'ros_args' and 'log'"),
    ('{"ros_args": [], "log": "x", "extra": 1}', "exactly the keys"),
    ('{"ros_args": "--params-file p.yaml", "log": "x"}', "a list of strings"),
    ('{"ros_args": [1], "log": "x"}', "a list of strings"),
    ('{"ros_args": [], "log": ""}', "'log' a path"),
])
def test_a_malformed_job_is_refused_saying_what_is_wrong(line, reason):
    with pytest.raises(ValueError, match=reason):
        read_job(line)
