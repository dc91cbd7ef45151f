"""Slow: the algorithms actually learn on the paper's tasks (run with ``pytest -m slow``).

In-process runs (es_optimizer.run.local, the nodes' own cycle) with the paper's settings and a
short budget; each asserts that the post-evaluated reward of the last generations clearly
exceeds that of the first, which a broken gradient, sign or seed scheme would not give.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import es_tasks
from conftest import REPO
from es_optimizer.evolve_cli import read_params
from es_optimizer.run.config import PARAMETERS, resolve
from es_optimizer.run.local import evolve_locally


def run(params: str, generations: int, **overrides):
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update(read_params(REPO / "params" / params))
    values.update(overrides)
    task = es_tasks.make(values["task"], **yaml.safe_load(values.get("task_options", "{}")))
    return [g.post_eval_fitness for g in evolve_locally(resolve(values, task), task, generations)]


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["openai_es", "snes"])
def test_half_cheetah_learns(algorithm):
    # sNES as Wierstra wrote it (protocol standard) with σ0 = 0.1: the authors' variant (σ0 = 1,
    # a centre step without σ) pays a huge control cost for far longer than 12 generations
    # (docs/replication: still −23,000 after 1e6 steps), so it cannot show learning this soon.
    protocol = "paper" if algorithm == "openai_es" else "standard"
    curve = run("halfcheetah.yaml", 12, algorithm=algorithm, max_steps=300, protocol=protocol,
                post_eval_episodes=3, sigma=None if algorithm == "openai_es" else 0.1)
    assert np.mean(curve[-3:]) > np.mean(curve[:3]) + 20.0, curve


@pytest.mark.slow
def test_swarm_foraging_learns():
    curve = run("foraging.yaml", 24)  # 24 of the paper budget's ~5,600 generations
    assert max(curve[-6:]) > max(curve[:3]), curve
