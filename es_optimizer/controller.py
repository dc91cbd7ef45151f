"""The evolved controller without ROS: where its policy comes from, and how an observation
becomes a command.

- :func:`load_policy_source`: a run directory, its ``best_policy.yaml``, or a bag alone
  (its last ``/es/best``): the Policy message carries all a controller needs, the action
  bounds of bin outputs included, so a robot needs nothing but the bag;
- :class:`Controller`: normaliser (clip ±5), network and recurrent state, exactly as during
  evolution but without action noise; refuses observations of the wrong size or with
  non-finite values (:class:`ObservationError`), so a bad message never reaches the motors.

The controller node (:mod:`es_evaluators.controller_node`) runs it on a robot and es-replay
(:mod:`es_optimizer.replay_cli`) in a rendered simulator, the same code in both.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from es_optimizer.run.records import BestPolicy
from es_optimizer.storage.policy_file import YAML_NAME, load_best_policy
from es_tasks.normaliser import normalise
from es_tasks.policies import make_policy, num_params


class DeployError(ValueError):
    """A policy or setting the controller cannot run (the message is one line)."""


class ObservationError(ValueError):
    """An observation the controller refuses (the message says why)."""


def load_policy_source(source: str | Path) -> tuple[BestPolicy, str]:
    """The policy at ``source`` and a word for where it came from.

    ``source`` is a run directory (its ``best_policy.yaml`` if present, else its ``bag/``), a
    ``best_policy.yaml`` file, a bag directory or one bag storage file (``.mcap``/``.db3``).
    """
    from es_optimizer.bag.best_policy import best_policy_from_bag
    from es_optimizer.bag.reader import BagError

    path = Path(source)
    if not str(source):
        raise DeployError("no policy given: a run directory, its best_policy.yaml, or a bag")
    if not path.exists():
        raise DeployError(f"policy {source}: no such file or directory")
    try:
        if path.is_file() and path.suffix in (".yaml", ".yml"):
            if path.name != YAML_NAME:
                raise DeployError(f"policy {source}: expected a file named {YAML_NAME} (with "
                                  f"its arrays beside it), a run directory or a bag")
            return load_best_policy(path.parent), f"file {path}"
        if path.is_dir() and (path / YAML_NAME).is_file():
            return load_best_policy(path), f"run directory {path}"
        return best_policy_from_bag(path), f"bag {path}"
    except BagError as err:
        raise DeployError(f"policy {source}: {err}") from err
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as err:
        if isinstance(err, DeployError):
            raise
        raise DeployError(f"policy {source}: unreadable ({type(err).__name__}: {err})") from err


class Controller:
    """The policy of ``best`` as a stateful observation → command function (no ROS)."""

    def __init__(self, best: BestPolicy) -> None:
        self.best = best
        self.obs_dim, self.act_dim = int(best.obs_dim), int(best.act_dim)
        try:
            expected = num_params(best.policy_spec, self.obs_dim, self.act_dim)
        except (KeyError, TypeError, ValueError) as err:
            raise DeployError(f"policy spec {best.policy_spec}: {err}") from err
        if best.genome.size != expected:
            raise DeployError(f"genome has {best.genome.size} values, the policy spec "
                              f"{best.policy_spec} needs {expected}")
        normaliser = best.normaliser
        if normaliser is not None and not (normaliser.mean.shape == normaliser.std.shape
                                           == (self.obs_dim,)):
            raise DeployError(f"normaliser has {normaliser.mean.size} means and "
                              f"{normaliser.std.size} stds for {self.obs_dim} observations")
        self.normaliser = normaliser
        bins = best.policy_spec.get("output") == "bins"
        if bins and (best.action_low is None or best.action_high is None):
            raise DeployError("the policy has bin outputs but no action bounds (a policy "
                              "saved before the bounds were recorded: re-export it)")
        self.policy = make_policy(best.policy_spec, self.obs_dim, self.act_dim,
                                  best.genome[None, :], best.action_low, best.action_high)
        self.reset()

    def reset(self) -> None:
        """A new episode: the recurrent state back to zeros."""
        self.policy.reset(())

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The command [act_dim] for ``observation`` [obs_dim] (advances recurrent state)."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape != (self.obs_dim,):
            raise ObservationError(f"observation has {obs.size} values, the policy expects "
                                   f"{self.obs_dim}")
        if not np.isfinite(obs).all():
            raise ObservationError(f"observation has non-finite values at indices "
                                   f"{np.flatnonzero(~np.isfinite(obs)).tolist()[:5]}")
        return self.policy.act(normalise(obs, self.normaliser)[None, :])[0]
