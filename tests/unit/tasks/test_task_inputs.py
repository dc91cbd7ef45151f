"""Bad evaluate() arguments are refused with a message naming the value and what was expected."""

import numpy as np
import pytest

import es_tasks
from es_tasks import EvalConditions

SPEC = {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"}


@pytest.fixture(scope="module")
def task():
    return es_tasks.make("cartpole/LongDoublePole")


def call(task, **changes):
    args = {"genomes": np.zeros((2, 165), np.float32), "policy_spec": SPEC,
            "episode_seeds": np.array([1, 2]), "noise_keys": np.array([0, 1]), "max_steps": 5}
    args.update(changes)
    genomes, spec = args.pop("genomes"), args.pop("policy_spec")
    return task.evaluate(genomes, spec, EvalConditions(**args))


def test_valid_call_works(task):
    assert call(task).episode_returns.shape == (2, 2)


@pytest.mark.parametrize(("changes", "message"), [
    ({"genomes": np.zeros((2, 7))}, "genomes must be [k, 165] for this spec on "
                                    "cartpole/LongDoublePole, got (2, 7)"),
    ({"noise_keys": np.array([0])}, "need one noise key per candidate (2), got 1"),
    ({"max_steps": 0}, "max_steps must be at least 1, got 0"),
    ({"episode_seeds": np.array([], dtype=np.int64)}, "need at least one episode seed"),
    ({"policy_spec": {"type": "feedforward", "hidden": [5]}},
     "cartpole/LongDoublePole runs recurrent policies only, got 'feedforward'"),
])
def test_bad_arguments_are_named(task, changes, message):
    with pytest.raises(ValueError) as info:
        call(task, **changes)
    assert message in str(info.value)
