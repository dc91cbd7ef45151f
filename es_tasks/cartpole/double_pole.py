"""``cartpole/LongDoublePole``: the long double-pole balancing problem (paper §3, REFERENCE §5).

A 1 kg cart on a ±2.4 m track carries two poles on passive hinges; the network sees only
``(x / 4.8, θ1 / 0.52, θ2 / 0.52)`` (no velocities, so it needs memory) and sets the force every
0.02 s. An episode fails when |x| > 2.4 m or either |θ| exceeds the failure angle, and lasts at
most ``max_steps`` (1000) steps. Return = steps balanced / ``max_steps`` ∈ [0, 1] (the C++ pays
1 for every step after which the system is still within bounds, 0 for the failing step), so
fitness is the mean fraction of the episode survived. ``episode_steps`` counts every simulated
control step, the failing one included: that is what the budget counts.

Physical variants (``variant=``; each field can also be overridden by its own option):

============  =============  ============  ==================  ===========  ============
variant       pole masses    half-lengths  force from output a  θ1(0) range  failure angle
============  =============  ============  ==================  ===========  ============
evorobotpy    0.1, 0.05 kg   0.5, 0.25 m   F = 10 a             ±0.10472     0.628329
eme           0.1, 0.05 kg   0.5, 0.25 m   F = 20 (a − 0.5)     ±0.10472     0.628329
paper         0.5, 0.25 kg   0.5, 0.25 m   F = 10 a             ±0.0472      π / 5
============  =============  ============  ==================  ===========  ============

``eme`` is the authors' EfficacyModernES ``dpole.cpp`` that produced the paper's numbers,
defect included (its force spans [−30, +10] N); ``evorobotpy`` is the authors' later
``dpole.cpp`` (snolfi/evorobotpy), the same physics with the force fixed to the paper's stated
[−10, 10] N; ``paper`` is the paper's text (its lengths of 1.0 / 0.5 m are the full lengths, so
the half-lengths agree with the code). **Default: evorobotpy**, because it is the authors' own
simulator, agrees with every number the paper states about the controller (force range,
observation scaling) and with both of the authors' codes on physics and initial ranges, and has
no known defect; the paper's masses and its θ1 range (0.0472, most likely 0.10472 with a digit
dropped: θ2's range, 6°) disagree with both codes.

Initial state of an episode: ``numpy.random.default_rng(seed).uniform(-r, r)`` for
r = (1.944, 1.215, θ1 range, 0.135088, 0.10472, 0.135088), in the order x, ẋ, θ1, θ̇1, θ2, θ̇2;
the seeds are shared by every candidate ([e], the authors' ``sameenvcond = 1``) or one row per
candidate ([k, e]). Action noise (if any) is
N(0, action_noise²) added to the network output, drawn from the candidate's episode stream
after the statistics draw (``es_tasks.normaliser``), ``max_steps`` values per episode.

Policies: recurrent specs only (the fused simulator runs evonet's fully recurrent network).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from es_tasks.base import BatchResult, EvalConditions, Task
from es_tasks.cartpole import rollout
from es_tasks.inputs import batch_inputs
from es_tasks.normaliser import ObsSums, normaliser_arrays, stats_episodes
from es_tasks.options import checked
from es_tasks.policies import recurrent_weights
from es_tasks.streams import seeded_uniforms

TRACK_EDGE = 2.4
X_RANGE, XDOT_RANGE, THETA2_RANGE, THETADOT_RANGE = 1.944, 1.215, 0.10472, 0.135088
FORCE_MAGNITUDE = 10.0


@dataclass(frozen=True)
class PoleVariant:
    """The parameters that distinguish the paper's text from the authors' two codes."""

    pole_masses: tuple[float, float]
    half_lengths: tuple[float, float]
    force_mapping: str  # "symmetric": F = 10 a;  "eme": F = 20 (a - 0.5)
    theta1_range: float
    failure_angle: float

    @property
    def force_affine(self) -> tuple[float, float]:
        """(scale, offset) with F = (a − offset) · scale."""
        if self.force_mapping == "symmetric":
            return FORCE_MAGNITUDE, 0.0
        if self.force_mapping == "eme":
            return 2.0 * FORCE_MAGNITUDE, 0.5
        raise ValueError(f"force_mapping must be 'symmetric' or 'eme', got {self.force_mapping!r}")


VARIANTS: dict[str, PoleVariant] = {
    "evorobotpy": PoleVariant((0.1, 0.05), (0.5, 0.25), "symmetric", 0.10472, 0.628329),
    "eme": PoleVariant((0.1, 0.05), (0.5, 0.25), "eme", 0.10472, 0.628329),
    "paper": PoleVariant((0.5, 0.25), (0.5, 0.25), "symmetric", 0.0472, math.pi / 5),
}
DEFAULT_VARIANT = "evorobotpy"

SETTINGS: dict[str, Any] = {  # Table 4
    "policy": {"type": "recurrent", "hidden": 10, "output": "tanh", "init": "xavier"},
    "normalise": False,
    "episodes": 50,
    "action_noise": 0.0,
    "max_steps": 1000,
    "popsize": 40,
    "total_steps": 10**10,
    # What the authors' code did here (EME ErDpole.ini), followed by protocol: paper:
    "weight_decay": 0.0,  # wdecay = 0
    "shared_episodes": True,  # sameenvcond = 1
    "evaluate_centre": True,  # evalcenter = 1
    "centre_after_update": True,  # salimans.py evaluates self.center after `center += dCenter`
    "post_eval_episodes": 500,  # nttrials = 500
    "final_test_episodes": 500,  # its test mode runs nttrials episodes
}


class LongDoublePole(Task):
    """The long double pole, vectorised over candidates × episodes by a fused numba kernel."""

    name = "cartpole/LongDoublePole"
    family = "cartpole"
    obs_dim = 3
    act_dim = 1
    behaviour_names = ("balanced_steps", "mean_abs_x", "failure")

    def __init__(self, variant: PoleVariant) -> None:
        variant.force_affine  # noqa: B018 (validates the mapping name early)
        self.variant = variant
        self.settings = {**SETTINGS, "policy": dict(SETTINGS["policy"])}

    def initial_states(self, episode_seeds: np.ndarray) -> np.ndarray:
        """[e, 6] initial states, a function of each seed alone (see module doc)."""
        ranges = np.array(
            [X_RANGE, XDOT_RANGE, self.variant.theta1_range, THETADOT_RANGE, THETA2_RANGE,
             THETADOT_RANGE]
        )
        return seeded_uniforms(episode_seeds, -ranges, ranges)  # default_rng(s).uniform

    def evaluate(
        self, genomes: np.ndarray, policy_spec: dict[str, Any], conditions: EvalConditions
    ) -> BatchResult:
        result, _, _ = self._run(genomes, policy_spec, conditions, trace=False)
        return result

    def trace(
        self,
        genomes: np.ndarray,
        policy_spec: dict[str, Any],
        *,
        episode_seeds: np.ndarray,
        max_steps: int,
        initial_states: np.ndarray | None = None,
    ) -> tuple[BatchResult, np.ndarray, np.ndarray]:
        """``evaluate`` without noise, plus the states [k, e, T + 1, 6] and network outputs
        [k, e, T] of every step (steps after an episode's end are left at zero).

        ``initial_states`` [e, 6] replaces the seeded ones (hand-made scenes for tests, tools).
        """
        keys = np.zeros(np.atleast_2d(genomes).shape[0], dtype=np.int64)
        conditions = EvalConditions(episode_seeds, keys, max_steps)
        return self._run(genomes, policy_spec, conditions, trace=True,
                         initial_states=initial_states)

    def _run(self, genomes, policy_spec, conditions, *, trace, initial_states=None):
        inputs = batch_inputs(self, genomes, policy_spec, conditions, policy_types=("recurrent",))
        spec, genomes, c = inputs.spec, inputs.genomes, inputs.conditions
        episode_seeds, max_steps, action_noise = c.episode_seeds, c.max_steps, c.action_noise
        k = genomes.shape[0]
        e = episode_seeds.shape[-1]
        w, b = recurrent_weights(spec, self.obs_dim, self.act_dim, genomes)
        sampled, streams = stats_episodes(
            c.noise_keys, episode_seeds, c.obs_sample_probability, keep_streams=action_noise > 0
        )
        sampled = inputs.sampled(sampled)
        noise = noise_draws(streams, max_steps) if action_noise > 0 else np.zeros((1, 1, 1))
        use_norm, mean, std, clip = normaliser_arrays(c.normaliser, self.obs_dim)
        shape = (k, e, max_steps) if trace else (1, 1, 1)
        trace_states = np.zeros((*shape[:2], shape[2] + 1, 6))
        trace_actions = np.zeros(shape)
        if initial_states is None:
            # [k, e, 6]: computed once per seed where the candidates share their episodes
            initial = (np.broadcast_to(self.initial_states(episode_seeds), (k, e, 6))
                       if inputs.shared_episodes else
                       self.initial_states(episode_seeds.reshape(-1)).reshape(k, e, 6))
        else:
            initial = np.broadcast_to(np.asarray(initial_states, dtype=np.float64).reshape(e, 6),
                                      (k, e, 6))
        initial = np.ascontiguousarray(initial)
        v = self.variant
        scale, offset = v.force_affine
        steps, balanced, failure, abs_x, s, sq, counts = rollout.simulate(
            w, b, spec["hidden"], spec["output"] == "tanh", initial,
            int(max_steps), (*v.pole_masses, *v.half_lengths), scale, offset, TRACK_EDGE,
            v.failure_angle, noise, float(action_noise), use_norm, mean, std, clip, sampled,
            trace, trace_states, trace_actions,
        )
        sums = ObsSums(sampled, self.obs_dim)
        sums.add_episode_sums(s, sq, counts)
        behaviour = np.stack(
            [balanced.astype(np.float64), abs_x / np.maximum(steps, 1), failure.astype(np.float64)],
            axis=-1,
        )
        result = BatchResult.observed(balanced / float(max_steps), steps, self.behaviour_names,
                                      behaviour, sums)
        return result, trace_states, trace_actions


def noise_draws(streams: list[list[np.random.Generator]], max_steps: int) -> np.ndarray:
    """[k, e, max_steps] standard normals of the episode streams (positioned after the
    statistics draw): the action noise of every step, drawn at once (see the module doc)."""
    return np.array([[rng.standard_normal(max_steps) for rng in row] for row in streams])


def make(variant: str = DEFAULT_VARIANT, **overrides: Any) -> LongDoublePole:
    """Build the task: ``variant`` (evorobotpy | eme | paper) plus field overrides
    (``pole_masses``, ``half_lengths``, ``force_mapping``, ``theta1_range``, ``failure_angle``)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; valid: {sorted(VARIANTS)}")
    fields = set(PoleVariant.__dataclass_fields__)
    unknown = set(overrides) - fields
    if unknown:
        raise ValueError(f"unknown options {sorted(unknown)}; valid: variant, {sorted(fields)}")
    base = VARIANTS[variant]
    overrides = {key: checked("cartpole/LongDoublePole", key, value, getattr(base, key),
                              positive=True) for key, value in overrides.items()}
    if overrides.get("force_mapping", "symmetric") not in ("symmetric", "eme"):
        raise ValueError("cartpole/LongDoublePole: option 'force_mapping' must be 'symmetric' "
                         f"or 'eme', got {overrides['force_mapping']!r}")
    return LongDoublePole(replace(VARIANTS[variant], **overrides))
