"""A batch of MuJoCo simulations of one model, stepped in one Python loop.

Gymnasium steps one ``MjData`` per environment object and rebuilds observations with several
NumPy calls per step. Here every batch member owns an ``MjData`` of a shared ``MjModel``; a step
costs the member three binding calls (set controls, ``mj_step`` with the frame skip, copy
``qpos``/``qvel`` out with ``mj_getState``) plus one copy per extra field the task observes, so
the physics dominates. Observations and rewards are then computed for all members at once on
the gathered arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

_QSTATE = int(mujoco.mjtState.mjSTATE_QPOS | mujoco.mjtState.mjSTATE_QVEL)


class BatchSim:
    """``size`` simulations of ``model``; only the rows given to :meth:`step` advance.

    ``extra_fields`` names ``MjData`` arrays (``"cfrc_ext"``, ``"xipos"``, ...) copied into
    :attr:`extras` after every reset and step. ``post_constraint`` calls
    ``mj_rnePostConstraint`` after each step, as gymnasium does, for tasks that observe or
    reward contact forces (``cfrc_ext``); it does not change the dynamics, so other tasks skip
    its cost.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        frame_skip: int,
        extra_fields: Sequence[str] = (),
        post_constraint: bool = False,
    ) -> None:
        self.model = model
        self.frame_skip = int(frame_skip)
        self.extra_fields = tuple(extra_fields)
        self.post_constraint = bool(post_constraint)
        self._datas: list[mujoco.MjData] = []
        self._ctrl: list[np.ndarray] = []
        self._extra_views: dict[str, list[np.ndarray]] = {f: [] for f in self.extra_fields}
        self.size = 0
        self.qstate = np.zeros((0, model.nq + model.nv))
        self.extras: dict[str, np.ndarray] = {}

    @property
    def qpos(self) -> np.ndarray:
        """[size, nq] generalised positions after the latest reset/step of each row (a view)."""
        return self.qstate[:, : self.model.nq]

    @property
    def qvel(self) -> np.ndarray:
        """[size, nv] generalised velocities (a view)."""
        return self.qstate[:, self.model.nq :]

    def _grow(self, size: int) -> None:
        # MjData objects are kept between evaluations: allocating them is the costly part.
        while len(self._datas) < size:
            data = mujoco.MjData(self.model)
            self._datas.append(data)
            self._ctrl.append(data.ctrl)  # views stay valid for the lifetime of ``data``
            for field in self.extra_fields:
                self._extra_views[field].append(getattr(data, field))

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Start ``len(qpos)`` rows from ``qpos``/``qvel`` as gymnasium's ``reset`` does.

        ``mj_resetData`` also clears the solver warm start, so each episode is independent of
        what the row simulated before; ``mj_forward`` makes derived quantities consistent.
        """
        size = len(qpos)
        self._grow(size)
        self.size = size
        self.qstate = np.empty((size, self.model.nq + self.model.nv))
        self.extras = {
            f: np.empty((size, *self._extra_views[f][0].shape)) for f in self.extra_fields
        }
        model = self.model
        for row in range(size):
            data = self._datas[row]
            mujoco.mj_resetData(model, data)
            data.qpos[:] = qpos[row]
            data.qvel[:] = qvel[row]
            mujoco.mj_forward(model, data)
            self._gather(row)

    def _gather(self, row: int) -> None:
        mujoco.mj_getState(self.model, self._datas[row], self.qstate[row], _QSTATE)
        for field in self.extra_fields:
            self.extras[field][row] = self._extra_views[field][row]

    def step(self, rows: np.ndarray, ctrl: np.ndarray) -> None:
        """Apply ``ctrl[i]`` to row ``rows[i]`` and advance it by ``frame_skip`` physics steps."""
        model, frame_skip = self.model, self.frame_skip
        datas, ctrl_views, qstate = self._datas, self._ctrl, self.qstate
        mj_step, get_state, rne = mujoco.mj_step, mujoco.mj_getState, mujoco.mj_rnePostConstraint
        post, extras = self.post_constraint, self.extra_fields
        for row, action in zip(rows.tolist(), ctrl, strict=True):
            data = datas[row]
            ctrl_views[row][:] = action
            mj_step(model, data, frame_skip)
            if post:
                rne(model, data)
            get_state(model, data, qstate[row], _QSTATE)
            for field in extras:
                self.extras[field][row] = self._extra_views[field][row]
