"""Gymnasium v5's MuJoCo locomotion definitions, vectorised over a batch of simulations.

Each class mirrors one ``gymnasium.envs.mujoco.*_v5`` environment with its default keyword
arguments: the same XML asset and frame skip, the same initial-state noise drawn in the same
order from ``numpy.random.default_rng(seed)`` (so ``reset(seed=s)`` of the gymnasium env and
our episode seed ``s`` start from the same state), and the same observation, reward and
termination. The functions take the gathered arrays of the stepped rows of a
:class:`~es_tasks.mujoco.batch.BatchSim`, so the whole batch is handled by a few NumPy calls.

The reward's weights are class attributes named and valued as gymnasium's keyword arguments
(``forward_reward_weight``, ``ctrl_cost_weight``, ``healthy_reward``, ``contact_cost_weight``,
``contact_force_range``, ``contact_cost_range``, the ``healthy_*_range`` bounds), so a variant
is a subclass or an instance attribute away and can be checked against
``gymnasium.make(..., **same_kwargs)``. :meth:`LocomotionEnv.reward` returns the named terms of
each row (the ``reward_*`` keys of gymnasium's ``info``) beside their sum, which it forms in
gymnasium's order, ``(forward + survive) − (ctrl + contact)``, so the sum is the one gymnasium
returns, rounding included.

Task options: an env's :attr:`LocomotionEnv.option_values` maps each option it takes to its
valid values (the first is the default, gymnasium v5's behaviour); :meth:`LocomotionEnv.create`
rejects any other option by name. Every env takes ``control_cost``: ``"unclipped"`` (gymnasium:
the cost of the action the policy asked for, though MuJoCo applies it clipped to the actuators'
``ctrlrange``) or ``"clipped"`` (the cost of the action applied). :class:`Humanoid` also takes
``observation`` and ``reward`` (``"v5"`` or ``"v4"``), :class:`Walker2d` ``model`` (``"v5"`` or
``"v2"``: the feet frictions), see there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from es_tasks.mujoco.batch import BatchSim

REWARD_FORWARD = "reward_forward"
REWARD_CTRL = "reward_ctrl"
REWARD_SURVIVE = "reward_survive"
REWARD_CONTACT = "reward_contact"


@dataclass(frozen=True)
class StepReward:
    """One step's reward of the stepped rows, with the terms it is the sum of.

    ``terms`` maps gymnasium's ``info`` keys (``"reward_forward"``, ``"reward_ctrl"``, …, in
    the env's :attr:`LocomotionEnv.reward_terms` order) to [n] arrays, costs as negative
    terms like gymnasium's, so that a step-by-step Gymnasium env can pass row ``i`` of each on
    as its ``info``. Their sum equals ``reward`` up to rounding: ``reward`` itself is grouped
    as gymnasium groups it (see the module docstring).
    """

    reward: np.ndarray  # [n] float64
    terminated: np.ndarray  # [n] bool
    terms: dict[str, np.ndarray]  # info key -> [n] float64


class LocomotionEnv:
    """One gymnasium v5 locomotion task (the subclasses hold its constants).

    The reward is ``forward_reward_weight`` × the x velocity of :meth:`position`, plus
    ``healthy_reward`` while :meth:`healthy` (tasks that can fall), minus
    ``ctrl_cost_weight`` · |a|², minus :meth:`contact_cost` (tasks that observe contact
    forces). Tasks without a notion of health or contact return ``None`` from those methods,
    and their terms leave the matching key out, as gymnasium's ``info`` does.
    """

    name: str
    xml_file: str
    frame_skip: int
    reset_noise_scale: float
    normal_qvel_noise: bool = False  # HalfCheetah, Ant: qvel + scale · N(0, 1); else uniform
    extra_fields: tuple[str, ...] = ()
    post_constraint: bool = False  # contact forces (cfrc_ext) are observed or rewarded
    position_names: tuple[str, ...] = ("x_displacement",)
    forward_reward_weight: float = 1.0
    ctrl_cost_weight: float
    healthy_reward: float  # tasks that can fall: paid while :meth:`healthy`
    terminate_when_unhealthy: bool
    reward_terms: tuple[str, ...] = (REWARD_FORWARD, REWARD_CTRL)  # gymnasium's info order
    #: option -> values, default first
    option_values: ClassVar[dict[str, tuple[str, ...]]] = {
        "control_cost": ("unclipped", "clipped"),
    }
    #: [act_dim, 2] actuator ctrlrange where the control cost is charged on the clipped action
    clip_ctrl_range: np.ndarray | None = None

    @classmethod
    def create(cls, body_mass: np.ndarray, ctrl_range: np.ndarray,
               **options: Any) -> LocomotionEnv:
        """The env with task ``options``; :class:`ValueError` names an option it does not take.

        ``body_mass`` and ``ctrl_range`` are the model's ``body_mass`` (the Humanoid's reward
        needs it) and ``actuator_ctrlrange`` (the clipped control cost needs it).
        """
        unknown = sorted(set(options) - set(cls.option_values))
        if unknown:
            valid = ", ".join(sorted(cls.option_values)) or "none"
            raise ValueError(
                f"mujoco/{cls.name} has no option {', '.join(map(repr, unknown))}; "
                f"valid options: {valid}"
            )
        control = cls.check_option("control_cost", options.pop("control_cost", "unclipped"))
        env = cls._build(body_mass, **options)
        if control == "clipped":
            env.clip_ctrl_range = np.array(ctrl_range, dtype=np.float64)
        return env

    @classmethod
    def xml_file_for(cls, options: dict[str, Any]) -> str:
        """The asset the env with ``options`` simulates (only Walker2d's ``model`` changes it)."""
        return cls.xml_file

    @classmethod
    def _build(cls, body_mass: np.ndarray, **options: Any) -> LocomotionEnv:
        return cls(**options)

    @classmethod
    def check_option(cls, option: str, value: Any) -> str:
        """``value`` if it is valid for ``option``, else a :class:`ValueError` listing the valid."""
        valid = cls.option_values[option]
        if not isinstance(value, str) or value not in valid:
            raise ValueError(
                f"mujoco/{cls.name}: invalid {option}={value!r}; valid values: "
                + ", ".join(map(repr, valid))
            )
        return value

    def initial_state(
        self, init_qpos: np.ndarray, init_qvel: np.ndarray, seed: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """The state gymnasium's ``reset(seed=seed)`` starts from (``reset_model``)."""
        rng = np.random.default_rng(seed)
        scale = self.reset_noise_scale
        qpos = init_qpos + rng.uniform(low=-scale, high=scale, size=init_qpos.size)
        if self.normal_qvel_noise:
            qvel = init_qvel + scale * rng.standard_normal(init_qvel.size)
        else:
            qvel = init_qvel + rng.uniform(low=-scale, high=scale, size=init_qvel.size)
        return qpos, qvel

    def position(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """[n, len(position_names)] position whose velocity the reward pays for."""
        return sim.qpos[rows, : len(self.position_names)]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """[n, obs_dim] observations of ``rows``."""
        raise NotImplementedError

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray | None:
        """[n] bool: the rows still standing (``None``: the task cannot fall)."""
        return None

    def control_cost(self, actions: np.ndarray) -> np.ndarray:
        """[n] ``ctrl_cost_weight`` · |a|² of the actions as given to data.ctrl (gymnasium), or
        of the actions MuJoCo applied, clipped to the ctrlrange (``control_cost: clipped``)."""
        if self.clip_ctrl_range is not None:
            actions = np.clip(actions, self.clip_ctrl_range[:, 0], self.clip_ctrl_range[:, 1])
        return self.ctrl_cost_weight * np.sum(np.square(actions), axis=1)

    def contact_cost(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray | None:
        """[n] cost of the external contact forces (``None``: the task does not charge them)."""
        return None

    def survive_reward(self, healthy: np.ndarray) -> np.ndarray:
        """[n] ``healthy_reward`` where ``healthy`` (tasks that can fall)."""
        return self.healthy_reward * healthy

    def reward(
        self, sim: BatchSim, rows: np.ndarray, actions: np.ndarray, velocity: np.ndarray
    ) -> StepReward:
        """Reward, termination and named terms of the step that just moved ``rows``.

        ``velocity`` is the [n, d] change of :meth:`position` over the step divided by dt.
        """
        forward = self.forward_reward_weight * velocity[:, 0]
        ctrl_cost = self.control_cost(actions)
        healthy = self.healthy(sim, rows)
        contact_cost = self.contact_cost(sim, rows)
        terms = {REWARD_FORWARD: forward, REWARD_CTRL: -ctrl_cost}
        rewards, costs = forward, ctrl_cost
        if healthy is None:
            terminated = np.zeros(len(rows), dtype=bool)
        else:
            survive = self.survive_reward(healthy)
            terms[REWARD_SURVIVE] = survive
            rewards = rewards + survive
            terminated = ~healthy if self.terminate_when_unhealthy else np.zeros_like(healthy)
        if contact_cost is not None:
            terms[REWARD_CONTACT] = -contact_cost
            costs = costs + contact_cost
        return StepReward(
            reward=rewards - costs,
            terminated=terminated,
            terms={key: terms[key] for key in self.reward_terms},
        )


class _FallingEnv(LocomotionEnv):
    """A task that pays ``healthy_reward`` while healthy and (by default) ends when not."""

    healthy_reward: float = 1.0
    terminate_when_unhealthy: bool = True
    healthy_z_range: tuple[float, float]
    reward_terms = (REWARD_FORWARD, REWARD_CTRL, REWARD_SURVIVE)


class Swimmer(LocomotionEnv):
    """``Swimmer-v5``: forward x velocity − 1e-4 · |a|²; never terminates."""

    name = "Swimmer"
    xml_file = "swimmer.xml"
    frame_skip = 4
    reset_noise_scale = 0.1
    position_names = ("x_displacement", "y_displacement")
    ctrl_cost_weight = 1e-4

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return np.concatenate([sim.qpos[rows, 2:], sim.qvel[rows]], axis=1)


class HalfCheetah(LocomotionEnv):
    """``HalfCheetah-v5``: forward velocity − 0.1 · |a|²; never terminates."""

    name = "HalfCheetah"
    xml_file = "half_cheetah.xml"
    frame_skip = 5
    reset_noise_scale = 0.1
    normal_qvel_noise = True
    ctrl_cost_weight = 0.1

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return np.concatenate([sim.qpos[rows, 1:], sim.qvel[rows]], axis=1)


class _PlanarWalker(_FallingEnv):
    """Hopper and Walker2d: velocity + 1 while healthy − 1e-3 · |a|²; stop when unhealthy."""

    reset_noise_scale = 5e-3
    ctrl_cost_weight = 1e-3
    healthy_angle_range: tuple[float, float]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return np.concatenate([sim.qpos[rows, 1:], np.clip(sim.qvel[rows], -10, 10)], axis=1)

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """Torso height and pitch strictly inside their ranges."""
        z, angle = sim.qpos[rows, 1], sim.qpos[rows, 2]
        (z_lo, z_hi), (a_lo, a_hi) = self.healthy_z_range, self.healthy_angle_range
        return (z_lo < z) & (z < z_hi) & (a_lo < angle) & (angle < a_hi)


class Hopper(_PlanarWalker):
    """``Hopper-v5`` (also unhealthy when any of qpos[2:], qvel leaves ±100)."""

    name = "Hopper"
    xml_file = "hopper.xml"
    frame_skip = 4
    healthy_state_range = (-100.0, 100.0)
    healthy_z_range = (0.7, float("inf"))
    healthy_angle_range = (-0.2, 0.2)

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """Also every joint coordinate and velocity strictly inside ``healthy_state_range``."""
        state = sim.qstate[rows, 2:]  # gymnasium's state_vector()[2:]
        lo, hi = self.healthy_state_range
        bounded = np.all((state > lo) & (state < hi), axis=1)
        return bounded & super().healthy(sim, rows)


class Walker2d(_PlanarWalker):
    """``Walker2d-v5`` (its ``walker2d_v5.xml`` asset, with both feet at friction 1.9).

    Task option ``model``: ``"v5"``, or ``"v2"`` for gym's ``walker2d.xml`` (the asset of
    Walker2d-v2/v3/v4, the paper's), whose right foot has friction 0.9; nothing else differs
    between the two files.
    """

    name = "Walker2d"
    xml_file = "walker2d_v5.xml"
    frame_skip = 4
    healthy_z_range = (0.8, 2.0)
    healthy_angle_range = (-1.0, 1.0)
    option_values: ClassVar[dict[str, tuple[str, ...]]] = {
        **LocomotionEnv.option_values,
        "model": ("v5", "v2"),
    }
    XML_FILES: ClassVar[dict[str, str]] = {"v5": "walker2d_v5.xml", "v2": "walker2d.xml"}

    @classmethod
    def xml_file_for(cls, options: dict[str, Any]) -> str:
        return cls.XML_FILES[cls.check_option("model", options.get("model", "v5"))]

    @classmethod
    def _build(cls, body_mass: np.ndarray, **options: Any) -> LocomotionEnv:
        cls.check_option("model", options.get("model", "v5"))  # the asset is xml_file_for's
        return cls()


class Ant(_FallingEnv):
    """``Ant-v5``: torso velocity + 1 − 0.5 · |a|² − 5e-4 · |clip(cfrc_ext, ±1)|²."""

    name = "Ant"
    xml_file = "ant.xml"
    frame_skip = 5
    reset_noise_scale = 0.1
    normal_qvel_noise = True
    extra_fields = ("xpos", "cfrc_ext")
    post_constraint = True
    position_names = ("x_displacement", "y_displacement")
    main_body = 1
    ctrl_cost_weight = 0.5
    contact_cost_weight = 5e-4
    contact_force_range = (-1.0, 1.0)
    healthy_z_range = (0.2, 1.0)
    reward_terms = (REWARD_FORWARD, REWARD_CTRL, REWARD_CONTACT, REWARD_SURVIVE)

    def position(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        return sim.extras["xpos"][rows, self.main_body, :2]

    def contact_forces(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """[n, bodies, 6] external contact forces clipped to ``contact_force_range``.

        Both the observation and the contact cost see the clipped forces, as in gymnasium.
        """
        lo, hi = self.contact_force_range
        return np.clip(sim.extras["cfrc_ext"][rows], lo, hi)

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        forces = self.contact_forces(sim, rows)[:, 1:].reshape(len(rows), -1)  # world left out
        return np.concatenate([sim.qpos[rows, 2:], sim.qvel[rows], forces], axis=1)

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """A finite state with the torso height inside ``healthy_z_range`` (bounds included)."""
        state = sim.qstate[rows]
        z = state[:, 2]
        lo, hi = self.healthy_z_range
        return np.all(np.isfinite(state), axis=1) & (z >= lo) & (z <= hi)

    def contact_cost(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """``contact_cost_weight`` · |clipped contact forces|²."""
        forces = self.contact_forces(sim, rows).reshape(len(rows), -1)
        return self.contact_cost_weight * np.sum(np.square(forces), axis=1)


class Humanoid(_FallingEnv):
    """``Humanoid-v5``: 1.25 · centre-of-mass velocity + 5 − 0.1 · |ctrl|² − contact cost.

    Two task options select parts of ``Humanoid-v4`` (gymnasium's ``humanoid_v4.py``, the
    observation of gym's ``Humanoid-v2``/``-v3`` that the paper used), each defaulting to v5:

    ``observation``
        ``"v5"`` (348 values): qpos[2:] (22), qvel (23), then ``cinert`` (13 × 10), ``cvel``
        (13 × 6), ``qfrc_actuator`` (17) and ``cfrc_ext`` (13 × 6) without the world body and
        the 6 free-joint dofs. ``"v4"`` (376 values, v4's order and contents): the same four
        blocks over all 14 bodies (world body included: 140, 84, 84) and all 23 dofs (23).
        The 28 extra values (the world body's ``cinert``, ``cvel``, ``cfrc_ext``; the
        free joint's ``qfrc_actuator``) are always 0, which is why v5 dropped them; they are
        kept so that the paper's 376-input policies (166,673 parameters with 2 × 256 hidden
        units) fit. Like gymnasium's v4, and unlike gym's v2/v3 on mujoco-py ≥ 2.0 (MuJoCo
        2.0 stopped calling ``mj_rnePostConstraint``, docs/mujoco_versions.md), the contact
        forces ``cfrc_ext`` are computed after every step (gymnasium's ``MujocoEnv`` calls
        ``mj_rnePostConstraint``), so once a foot touches the floor they are non-zero and
        large (of the order of 10³), not the zeros a policy trained on MuJoCo 2.0 saw.
        They are 0 after reset in both, where they are not computed.
    ``reward``
        ``"v5"``: as above, the survival bonus paid only while healthy (0 on the step that
        terminates). ``"v4"``: ``forward + 5 − 0.1 · |ctrl|²`` with no contact cost (v4
        removed it; gym's v2/v3 charged it, but it was 0 whenever ``cfrc_ext`` was) and the
        bonus paid on every step, the terminating one included (v4's ``healthy_reward`` is
        ``float(is_healthy or terminate_when_unhealthy) · 5``). The terms of ``"v4"`` are
        ``reward_survive``, ``reward_forward``, ``reward_ctrl`` (v5's names for v4's
        ``reward_alive``, ``reward_linvel``, ``reward_quadctrl``).

    Termination is v4's and v5's alike: the torso height leaves the open interval (1, 2).
    The reset noise and frame skip are the same in both versions.
    """

    name = "Humanoid"
    xml_file = "humanoid.xml"
    frame_skip = 5
    reset_noise_scale = 1e-2
    extra_fields = ("xipos", "cinert", "cvel", "qfrc_actuator", "cfrc_ext")
    post_constraint = True
    position_names = ("x_displacement", "y_displacement")
    forward_reward_weight = 1.25
    ctrl_cost_weight = 0.1
    contact_cost_weight = 5e-7
    contact_cost_range = (-float("inf"), 10.0)
    healthy_reward = 5.0
    healthy_z_range = (1.0, 2.0)
    reward_terms = (REWARD_SURVIVE, REWARD_FORWARD, REWARD_CTRL, REWARD_CONTACT)
    option_values: ClassVar[dict[str, tuple[str, ...]]] = {
        **LocomotionEnv.option_values,
        "observation": ("v5", "v4"),
        "reward": ("v5", "v4"),
    }

    def __init__(self, body_mass: np.ndarray, observation: str = "v5", reward: str = "v5") -> None:
        self._mass = np.asarray(body_mass, dtype=np.float64)
        self.observation = self.check_option("observation", observation)
        self.reward_version = self.check_option("reward", reward)
        # v5 leaves out the world body (row 0) and the free joint's 6 dofs; v4 keeps them
        self._first_body, self._first_dof = (1, 6) if observation == "v5" else (0, 0)
        if reward == "v4":
            self.reward_terms = (REWARD_SURVIVE, REWARD_FORWARD, REWARD_CTRL)

    @classmethod
    def _build(cls, body_mass: np.ndarray, **options: Any) -> LocomotionEnv:
        return cls(body_mass, **options)

    def position(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        # gymnasium's mass_center(): mass-weighted mean of the bodies' centres of mass
        xipos = sim.extras["xipos"][rows]
        return (np.einsum("b,nbk->nk", self._mass, xipos) / np.sum(self._mass))[:, :2]

    def observe(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        n, extras, b = len(rows), sim.extras, self._first_body
        return np.concatenate(
            [
                sim.qpos[rows, 2:],
                sim.qvel[rows],
                extras["cinert"][rows, b:].reshape(n, -1),
                extras["cvel"][rows, b:].reshape(n, -1),
                extras["qfrc_actuator"][rows, self._first_dof :],
                extras["cfrc_ext"][rows, b:].reshape(n, -1),
            ],
            axis=1,
        )

    def healthy(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray:
        """Torso height strictly inside ``healthy_z_range``."""
        z = sim.qpos[rows, 2]
        lo, hi = self.healthy_z_range
        return (z > lo) & (z < hi)

    def contact_cost(self, sim: BatchSim, rows: np.ndarray) -> np.ndarray | None:
        """``contact_cost_weight`` · |cfrc_ext|² (unclipped forces), clipped to its range.

        ``None`` (no such term) with ``reward="v4"``.
        """
        if self.reward_version == "v4":
            return None
        forces = sim.extras["cfrc_ext"][rows].reshape(len(rows), -1)
        lo, hi = self.contact_cost_range
        return np.clip(self.contact_cost_weight * np.sum(np.square(forces), axis=1), lo, hi)

    def survive_reward(self, healthy: np.ndarray) -> np.ndarray:
        """v5: paid while healthy. v4: also on the terminating step (``reward="v4"``)."""
        if self.reward_version == "v4":  # float(is_healthy or terminate_when_unhealthy) · 5
            healthy = healthy | self.terminate_when_unhealthy
        return super().survive_reward(healthy)


ENVS: dict[str, type[LocomotionEnv]] = {
    cls.name: cls for cls in (Swimmer, Hopper, HalfCheetah, Walker2d, Ant, Humanoid)
}
