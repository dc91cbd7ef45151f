"""Bad parameter values stop a run at its start with one ConfigError naming the value and what
was expected (the optimizer prints it as one line and exits 2), never with a traceback from
deep inside an algorithm, a task or the first generation, and never by waiting for ever.

A resumed run refuses settings that differ from the ones it started with, naming them,
instead of writing them into config.yaml while it continues with the old ones."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import es_tasks
from es_optimizer.run.config import PARAMETERS, ConfigError, configure
from es_optimizer.storage.run_dir import RunDirectory

TASK = "cartpole/LongDoublePole"


def _values(**changes: object) -> dict:
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update({"task": TASK, "popsize": 4, "episodes": 2, "max_steps": 30,
                   "post_eval_episodes": 0, "final_test_episodes": 0, "run_id": "bad"})
    values.update(changes)
    return values


@pytest.mark.parametrize(("changes", "named", "expected"), [
    ({"sigma": -1.0}, "'sigma'", "> 0.0"),
    ({"sigma": float("nan")}, "'sigma'", "finite"),
    ({"action_noise": float("nan")}, "'action_noise'", "finite"),
    ({"action_noise": float("inf")}, "'action_noise'", "finite"),
    ({"heartbeat_timeout_s": -1.0}, "'heartbeat_timeout_s'", ">= 0.1"),
    ({"heartbeat_timeout_s": float("inf")}, "'heartbeat_timeout_s'", "finite"),
    ({"lease_timeout_s": float("nan")}, "'lease_timeout_s'", "finite"),
    ({"recorder_timeout_s": float("inf")}, "'recorder_timeout_s'", "finite"),
    ({"log_interval_s": -2.0}, "'log_interval_s'", ">= 0.0"),
    ({"obs_sample_probability": float("nan")}, "'obs_sample_probability'", "[0, 1]"),
    ({"seed": -3}, "'seed'", ">= 0"),
    ({"max_generations": -1}, "'max_generations'", ">= 0"),
    ({"pipeline_depth": 0}, "'pipeline_depth'", "in 1..8, got 0"),
    ({"pipeline_depth": 9}, "'pipeline_depth'", "in 1..8, got 9"),
    ({"algorithm_options": "{bogus: 1}"}, "'algorithm_options'", "unknown option(s) bogus"),
    ({"algorithm_options": "{stepsize: abc}"}, "'algorithm_options'", "'stepsize' must be"),
    ({"algorithm_options": "[1, 2]"}, "'algorithm_options'", "YAML mapping"),
    ({"algorithm_options": "{stepsize: [}"}, "'algorithm_options'", "not valid YAML"),
    ({"policy": "garbage"}, "'policy'", "YAML mapping"),
    ({"policy": "{hidden: abc}"}, "'policy'", "positive int"),
    ({"policy": "{type: quantum}"}, "'policy'", "'feedforward' or 'recurrent'"),
    ({"task_options": "garbage"}, "'task_options'", "YAML mapping"),
    ({"task_options": "{reward: zzz}"}, "'task_options'", "unknown options ['reward']"),
    ({"task_options": "{pole_masses: abc}"}, "'pole_masses'", "a list of 2 numbers"),
    ({"task_options": "{failure_angle: .nan}"}, "'failure_angle'", "finite number > 0"),
    ({"task_options": "{force_mapping: sideways}"}, "'force_mapping'", "'symmetric' or 'eme'"),
    ({"task": "cartpole/Nope"}, "'task'", "cartpole/LongDoublePole"),
    ({"algorithm": "sgd"}, "'algorithm'", "openai_es"),
])
def test_a_bad_value_is_one_config_error_naming_it(changes, named, expected):
    with pytest.raises(ConfigError) as caught:
        configure(_values(**changes))
    message = str(caught.value)
    assert named in message and expected in message, message
    assert "\n" not in message


@pytest.mark.parametrize(("options", "expected"), [
    ({"robots": "abc"}, "'robots' must be an integer >= 1"),
    ({"dt": 0.0}, "'dt' must be a finite number > 0"),
    ({"end_when_exhausted": "maybe"}, "true or false"),
    ({"nest_margin": float("inf")}, "finite number >= 0"),
])
def test_swarm_options_are_checked_by_type(options, expected):
    with pytest.raises(ValueError, match=expected):
        es_tasks.make("swarm/Foraging", **options)


def test_good_values_still_configure():
    config, _ = configure(_values(sigma=0.1, action_noise=0.0, heartbeat_timeout_s=0.5,
                                  algorithm_options="{stepsize: 0.02, weight_decay: 0.0}",
                                  task_options="{variant: evorobotpy}"))
    assert config.sigma == 0.1 and config.algorithm_options["weight_decay"] == 0.0


def test_an_algorithm_check_beyond_the_declared_ranges_is_a_config_error(tmp_path):
    """OpenAI-ES checks beta1 < 1 when it is built, not in its option table: RunDirectory.open
    turns that ValueError into the same one-line ConfigError."""
    config, task = configure(_values(runs_dir=str(tmp_path),
                                     algorithm_options="{beta1: 1.0}"))
    with pytest.raises(ConfigError, match="beta1"):
        RunDirectory(tmp_path / "bad").open(config, task, print)
    assert not (tmp_path / "bad").exists()  # nothing written for a refused start


# --- resume ---------------------------------------------------------------------------------


def _start(tmp_path: Path, **changes: object) -> RunDirectory:
    config, task = configure(_values(runs_dir=str(tmp_path), **changes))
    run_dir = RunDirectory(tmp_path / "bad")
    run_dir.checkpoint(run_dir.open(config, task, print))
    return run_dir


def _resume(tmp_path: Path, **changes: object) -> tuple[RunDirectory, list[str]]:
    config, task = configure(_values(runs_dir=str(tmp_path), resume=True, **changes))
    lines: list[str] = []
    run_dir = RunDirectory(tmp_path / "bad")
    run_dir.open(config, task, lines.append)
    return run_dir, lines


def test_resume_refuses_a_changed_setting_naming_it_and_keeps_config_yaml(tmp_path):
    run_dir = _start(tmp_path, popsize=40, seed=1)
    before = (run_dir.path / "config.yaml").read_text()
    with pytest.raises(ConfigError) as caught:
        _resume(tmp_path, popsize=80, seed=2)
    message = str(caught.value)
    assert "popsize 40 -> 80" in message and "seed 1 -> 2" in message, message
    assert "run_id" in message and "\n" not in message
    assert (run_dir.path / "config.yaml").read_text() == before


def test_resume_refuses_another_algorithm(tmp_path):
    _start(tmp_path)
    with pytest.raises(ConfigError, match="algorithm 'openai_es' -> 'snes'"):
        _resume(tmp_path, algorithm="snes")


def test_resume_may_extend_the_budget_and_says_so(tmp_path):
    _start(tmp_path, max_generations=2)
    run_dir, lines = _resume(tmp_path, max_generations=5, log_interval_s=0.5)
    assert "resume: changed max_generations 2 -> 5" in lines
    assert yaml.safe_load((run_dir.path / "config.yaml").read_text())["max_generations"] == 5


def test_resume_with_the_same_settings_is_silent(tmp_path):
    _start(tmp_path)
    _, lines = _resume(tmp_path)
    assert [line for line in lines if line.startswith("resume:")] == []


def test_resume_from_a_torn_checkpoint_is_one_line(tmp_path):
    run_dir = _start(tmp_path)
    run_dir.checkpoint_path.write_bytes(b"\x80\x05garbage")
    with pytest.raises(ConfigError, match="cannot read checkpoint"):
        _resume(tmp_path)


def test_resume_needs_the_checkpoint():
    config, task = configure(_values(resume=True, runs_dir="/nonexistent-es-runs"))
    with pytest.raises(ConfigError, match="does not exist"):
        RunDirectory(Path("/nonexistent-es-runs/bad")).open(config, task, print)


def test_the_task_registry_is_the_one_the_errors_name():
    assert TASK in es_tasks.names()
