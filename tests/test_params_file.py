"""``--ros-args --params-file`` sets node parameters; unknown or mistyped entries stop it."""

from __future__ import annotations

import json

from conftest import finish, python_process, ros_peer_path


def _run(tmp_path, env, text: str) -> tuple[int, str]:
    params = tmp_path / "p.yaml"
    params.write_text(text)
    proc = python_process(
        [ros_peer_path(), "params", "--ros-args", "--params-file", str(params)], env
    )
    return finish(proc, timeout=30)


def test_params_file_sets_parameters(tmp_path, ros_env):
    rc, out = _run(
        tmp_path,
        ros_env,
        "optimizer:\n  ros__parameters:\n    popsize: 80\n    sigma: 1\n    task: swarm/Foraging\n",
    )
    assert rc == 0, out
    values = next(json.loads(line)["values"] for line in out.splitlines() if line.startswith("{"))
    assert values == {"popsize": 80, "sigma": 1.0, "task": "swarm/Foraging", "normalise": False}


def test_wildcard_block_applies(tmp_path, ros_env):
    rc, out = _run(tmp_path, ros_env, "/**:\n  ros__parameters:\n    normalise: true\n")
    assert rc == 0, out
    assert '"normalise": true' in out


def test_unknown_parameter_is_named(tmp_path, ros_env):
    rc, out = _run(tmp_path, ros_env, "optimizer:\n  ros__parameters:\n    popsiz: 80\n")
    assert rc != 0
    assert "unknown parameter(s) 'popsiz'" in out and "valid parameters: normalise, popsize" in out


def test_mistyped_parameter_is_named(tmp_path, ros_env):
    rc, out = _run(tmp_path, ros_env, "optimizer:\n  ros__parameters:\n    popsize: many\n")
    assert rc != 0
    assert "parameter 'popsize' must be an integer, got 'many'" in out
