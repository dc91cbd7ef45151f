"""The run's best policy on disk: ``best_policy.yaml`` (what it is) + ``best_policy.npz``
(its numbers).

Everything a controller needs: task, policy spec, observation/action sizes, the genome and
the normaliser. The arrays go to ``.npz`` because writing 166,673 floats as YAML text takes
seconds, and this is written whenever the post-evaluated best improves. Both files are
replaced atomically, the arrays first, so the YAML never names numbers that are not there.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from es_optimizer import fast_yaml
from es_optimizer.run.records import BestPolicy, FinalTest
from es_tasks.base import Normaliser

YAML_NAME, ARRAYS_NAME = "best_policy.yaml", "best_policy.npz"


def save_policy(run_dir: Path, meta: dict[str, Any], genome: np.ndarray,
                obs_mean: np.ndarray | None, obs_std: np.ndarray | None,
                action_low: np.ndarray | None = None,
                action_high: np.ndarray | None = None) -> None:
    """Write the policy of ``meta`` (plain values) with its arrays into ``run_dir``."""
    arrays = {"genome": np.asarray(genome, dtype=np.float32)}
    if obs_mean is not None:
        arrays.update(obs_mean=np.asarray(obs_mean, np.float64),
                      obs_std=np.asarray(obs_std, np.float64))
    if action_low is not None:
        arrays.update(action_low=np.asarray(action_low, np.float64),
                      action_high=np.asarray(action_high, np.float64))
    tmp = run_dir / (ARRAYS_NAME + ".tmp")
    with open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
    os.replace(tmp, run_dir / ARRAYS_NAME)
    text = fast_yaml.dump({**meta, "arrays": ARRAYS_NAME, "genome_length": int(genome.size)},
                          sort_keys=False)
    tmp = run_dir / (YAML_NAME + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, run_dir / YAML_NAME)


def save_best_policy(run_dir: Path, best: BestPolicy, action_low: np.ndarray | None = None,
                     action_high: np.ndarray | None = None) -> None:
    """Write the run's best policy record (see :func:`save_policy`); the action bounds are
    the record's own unless given (records of old checkpoints have none)."""
    if action_low is None or action_high is None:
        action_low, action_high = best.action_low, best.action_high
    meta = {
        "run_id": best.run_id, "generation": best.generation, "task": best.task,
        "task_options": best.task_options, "policy": best.policy_spec,
        "obs_dim": best.obs_dim, "act_dim": best.act_dim,
        "fitness": best.fitness, "normalise": best.normaliser is not None,
        "behaviour": dict(zip(best.behaviour_names, best.behaviour.tolist(), strict=True)),
    }
    normaliser = best.normaliser
    save_policy(run_dir, meta, best.genome, None if normaliser is None else normaliser.mean,
                None if normaliser is None else normaliser.std, action_low, action_high)


FINAL_TEST_NAME = "final_test.yaml"


def save_final_test(run_dir: Path, test: FinalTest) -> Path:
    """Write ``final_test.yaml`` (atomically) and return its path."""
    target = Path(run_dir) / FINAL_TEST_NAME
    tmp = target.with_suffix(".yaml.tmp")
    tmp.write_text(fast_yaml.dump(test.summary(), sort_keys=False))
    os.replace(tmp, target)
    return target


def load_policy(run_dir: Path) -> dict[str, Any]:
    """The saved policy: its metadata with ``genome`` (and ``obs_mean``/``obs_std``,
    ``action_low``/``action_high`` where saved) arrays."""
    meta = fast_yaml.load((Path(run_dir) / YAML_NAME).read_text())
    with np.load(Path(run_dir) / meta["arrays"]) as arrays:
        meta.update({name: arrays[name] for name in arrays.files})
    return meta


def load_best_policy(run_dir: Path) -> BestPolicy:
    """The run's best policy as the typed record (the files of :func:`save_best_policy`)."""
    meta = load_policy(run_dir)
    normaliser = (Normaliser(np.asarray(meta["obs_mean"], np.float64),
                             np.asarray(meta["obs_std"], np.float64))
                  if meta.get("normalise") else None)
    behaviour = meta.get("behaviour") or {}
    return BestPolicy(
        run_id=meta["run_id"], generation=int(meta["generation"]), task=meta["task"],
        task_options=meta.get("task_options") or {}, policy_spec=meta["policy"],
        obs_dim=int(meta["obs_dim"]), act_dim=int(meta["act_dim"]),
        genome=np.asarray(meta["genome"], np.float32), normaliser=normaliser,
        fitness=float(meta["fitness"]), behaviour_names=tuple(behaviour),
        behaviour=np.array(list(behaviour.values()), dtype=np.float64),
        action_low=_optional(meta, "action_low"), action_high=_optional(meta, "action_high"))


def _optional(meta: dict[str, Any], name: str) -> np.ndarray | None:
    return np.asarray(meta[name], np.float64) if name in meta else None
