"""Parameters: what a params file sets on a node (strictly: unknown or mistyped entries stop
it), and params/ itself: one file per problem of the paper's Table 4, consistent with the
tasks' settings."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import yaml

import es_tasks
from conftest import REPO, finish, python_process, ros_peer_path
from es_optimizer.evolve_cli import read_params
from es_optimizer.run.config import PARAMETERS, resolve

# --- a params file on a node --------------------------------------------------------------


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


# --- params/ ------------------------------------------------------------------------------

PAPER_PROBLEMS = {
    "swimmer": "mujoco/Swimmer", "hopper": "mujoco/Hopper", "halfcheetah": "mujoco/HalfCheetah",
    "walker2d": "mujoco/Walker2d", "humanoid": "mujoco/Humanoid",
    "double_pole": "cartpole/LongDoublePole", "foraging": "swarm/Foraging",
    "hopper_bullet": "pybullet/Hopper", "halfcheetah_bullet": "pybullet/HalfCheetah",
    "ant": "pybullet/Ant", "walker_bullet": "pybullet/Walker2d",
    "humanoid_bullet": "pybullet/Humanoid",
}
TABLE4_KEYS = ("popsize", "total_steps", "episodes", "max_steps", "normalise", "action_noise")


def test_one_file_per_problem():
    assert sorted(p.stem for p in (REPO / "params").glob("*.yaml")) == sorted(PAPER_PROBLEMS)


def test_every_task_name_starts_with_its_family():
    """es-evolve picks the evaluator executable from the name's prefix."""
    for name in es_tasks.names():
        family = name.split("/")[0]
        assert family in {"mujoco", "pybullet", "cartpole", "swarm", "load"}, name
        assert importlib.util.find_spec(f"es_evaluators.{family}_evaluator") is not None, name


@pytest.mark.parametrize("stem", sorted(PAPER_PROBLEMS))
def test_params_file_matches_the_papers_settings(stem):
    path = Path(REPO / "params" / f"{stem}.yaml")
    params = read_params(path)
    assert params["task"] == PAPER_PROBLEMS[stem]
    assert set(params) <= {spec.name for spec in PARAMETERS}, "unknown parameter"
    task = es_tasks.make(params["task"], **(yaml.safe_load(params.get("task_options", "{}"))))
    settings = task.settings
    for key in TABLE4_KEYS:
        if key in params:
            assert params[key] == settings[key], (stem, key)
    config = resolve({**{s.name: s.default for s in PARAMETERS}, **params}, task)
    assert config.policy == settings["policy"], stem
    assert config.algorithm == "openai_es"


def test_yaml_text_overrides_reach_a_string_parameter(ros_env):
    """``task_options:='{reward: rl}'`` on the es-evolve/es-experiment command line: rcl reads
    override values as YAML, so the text is passed quoted and arrives as the string."""
    from es_optimizer.evolve_cli import parameter_override

    proc = python_process([ros_peer_path(), "params", "--ros-args",
                           *parameter_override("task", "{reward: rl}"),
                           *parameter_override("popsize", 80)], ros_env)
    rc, out = finish(proc, timeout=30)
    assert rc == 0, out
    values = next(json.loads(line)["values"] for line in out.splitlines() if line.startswith("{"))
    assert values["task"] == "{reward: rl}" and values["popsize"] == 80
