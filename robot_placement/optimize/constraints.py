"""Minimax's constraints, one object per group: each gives its rows ``c >= 0`` and their Jacobian.

The variables are ``(z, s)``: the free base DOFs z (k of them, [m, rad]) and one scaled time
``s_j`` per move (``tau_j = u s_j``, see :func:`.minimax.minimax`). A group reads an
:class:`~robot_placement.evaluation.Evaluation` computed with its joint Jacobians (eq. 12), so the
rows of every group come from one evaluation:

* :class:`TimeEpigraph`: ``d_i(tau_j) -+ dq_ij >= 0`` for every joint i of move j (eq. 1-2 as
  the epigraph ``t_ij <= tau_j``, smooth where a joint does not move);
* :class:`ControllerLimits`: the controller joint limits at every pose;
* :class:`UrdfLimits`: the URDF's limits on ``u = C^-1 q_c`` where they bind (every finite one
  when the controller map couples joints, else those tighter than the controller's);
* :class:`ManipulabilityMargin`: Yoshikawa's manipulability at every pose above the guard.

:func:`stack` joins the groups in that order (the order the rows had when they were one
closure, so that SLSQP sees the same numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sensitivity import manipulability_gradient


@dataclass(frozen=True)
class Rows:
    """Constraint values (``>= 0`` where kept) and their Jacobian over (z, s).

    Attributes:
        c: shape (m,).
        J: shape (m, k + n_moves).
    """

    c: np.ndarray
    J: np.ndarray


@dataclass(frozen=True)
class Layout:
    """What every group needs to know of the problem.

    Attributes:
        free: indices of the free base DOFs into (x, y, z, w, p, r), shape (k,).
        starts, ends: pose indices of each move's start and end, shape (n_moves,).
        n_poses: number of poses.
    """

    free: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    n_poses: int

    @property
    def k(self) -> int:
        return int(self.free.size)

    @property
    def n_moves(self) -> int:
        return int(self.starts.size)


class TimeEpigraph:
    """``cap_ij(s_j) - dq_ij >= 0`` and ``cap_ij(s_j) + dq_ij >= 0``: every joint's motion within its move's time.

    ``cap`` is the normalized time model's ``joint_motion`` of ``tau_j = u s_j`` (the paper's
    ``(a_i u^2 / 4) s_j^2``, with the accelerations divided by their largest), ``theta_u`` the time
    unit u times sqrt(max a).
    """

    def __init__(self, layout: Layout, unit_model, theta_u: float, nv: int):
        self.layout, self.unit_model, self.theta_u, self.nv = layout, unit_model, theta_u, nv

    @property
    def size(self) -> int:
        return 2 * self.layout.n_moves * self.nv

    def rows(self, ev, s: np.ndarray) -> Rows:
        L, nv = self.layout, self.nv
        nm, k = L.n_moves, L.k
        S = ev.joint_jacobians[:, :, L.free]  # (n, nv, k)
        dq = ev.q_controller[L.ends] - ev.q_controller[L.starts]  # (nm, nv)
        dS = S[L.ends] - S[L.starts]  # (nm, nv, k)
        cap, dcap = self.unit_model.motion_caps(self.theta_u, s)  # (nm, nv)
        J_cap = np.zeros((nm, nv, nm))
        J_cap[np.arange(nm), :, np.arange(nm)] = dcap
        J_cap = J_cap.reshape(nm * nv, nm)
        c = np.concatenate([(cap - dq).ravel(), (cap + dq).ravel()])
        J = np.concatenate(
            [
                np.concatenate([-dS.reshape(nm * nv, k), J_cap], axis=1),
                np.concatenate([dS.reshape(nm * nv, k), J_cap], axis=1),
            ]
        )
        return Rows(c, J)


class _JointLimits:
    """Lower and upper limits of one kind of joint value at every pose (a mask says which bind).

    A subclass gives ``values(ev)``: the joint values at every pose [rad], shape (n, nv), and their
    Jacobian over z, shape (n * nv, k).
    """

    def __init__(self, layout: Layout, lower: np.ndarray, upper: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        self.layout, self.lower, self.upper = layout, lower, upper
        self.lo, self.hi = np.tile(lo, layout.n_poses), np.tile(hi, layout.n_poses)

    @property
    def size(self) -> int:
        return int(self.lo.sum() + self.hi.sum())

    def rows(self, ev, s: np.ndarray) -> Rows:
        q, Sf = self.values(ev)
        zeros = np.zeros((Sf.shape[0], self.layout.n_moves))
        c = np.concatenate([(q - self.lower).ravel()[self.lo], (self.upper - q).ravel()[self.hi]])
        J = np.concatenate([np.concatenate([Sf, zeros], 1)[self.lo], np.concatenate([-Sf, zeros], 1)[self.hi]])
        return Rows(c, J)


class ControllerLimits(_JointLimits):
    """``q_c - lower >= 0`` and ``upper - q_c >= 0`` for every finite controller limit at every pose."""

    def __init__(self, layout: Layout, robot):
        super().__init__(layout, robot.lower, robot.upper, np.isfinite(robot.lower), np.isfinite(robot.upper))

    def values(self, ev):
        n, nv, _ = ev.joint_jacobians.shape
        return ev.q_controller, ev.joint_jacobians[:, :, self.layout.free].reshape(n * nv, self.layout.k)


class UrdfLimits(_JointLimits):
    """The URDF's limits on ``u = C^-1 q_c`` where they bind: every finite one when the controller map
    couples joints (the J2/J3 interaction), else only those tighter than the controller's."""

    def __init__(self, layout: Layout, robot):
        coupled = not np.allclose(robot.C, np.eye(robot.nv))
        lo = np.isfinite(robot.urdf_lower) & (coupled | (robot.urdf_lower > robot.lower + 1e-12))
        hi = np.isfinite(robot.urdf_upper) & (coupled | (robot.urdf_upper < robot.upper - 1e-12))
        super().__init__(layout, robot.urdf_lower, robot.urdf_upper, lo, hi)
        self.C_inv = robot.C_inv

    def values(self, ev):
        n, nv, _ = ev.joint_jacobians.shape
        S = ev.joint_jacobians[:, :, self.layout.free]
        return ev.q, np.einsum("ij,pjk->pik", self.C_inv, S).reshape(n * nv, self.layout.k)  # du/dx_b


class ManipulabilityMargin:
    """``w(u_p) - margin >= 0`` at every pose p: Yoshikawa's manipulability above the guard."""

    def __init__(self, layout: Layout, robot, margin: float):
        self.layout, self.robot, self.margin = layout, robot, margin

    @property
    def size(self) -> int:
        return self.layout.n_poses

    def rows(self, ev, s: np.ndarray) -> Rows:
        robot, nm = self.robot, self.layout.n_moves
        S = ev.joint_jacobians[:, :, self.layout.free]
        c, J = [], []
        for p in range(self.layout.n_poses):
            w, dw_du = manipulability_gradient(robot, ev.q[p])
            c.append(w - self.margin)
            J.append(np.concatenate([dw_du @ (robot.C_inv @ S[p]), np.zeros(nm)]))
        return Rows(np.array(c), np.array(J))


def groups_of(layout: Layout, robot, unit_model, theta_u: float, margin: float, cell=None) -> list:
    """The constraint groups of minimax, in row order (a group with no rows is left out).

    Args:
        cell: the task's :class:`~robot_placement.collision.Cell` (adds the clearance rows last), or None.
    """
    groups = [
        TimeEpigraph(layout, unit_model, theta_u, robot.nv),
        ControllerLimits(layout, robot),
        UrdfLimits(layout, robot),
        ManipulabilityMargin(layout, robot, margin),
    ]
    if cell is not None:
        from .clearance import Clearance

        groups.append(Clearance(layout, cell))
    return [g for g in groups if g.size]


def stack(groups: list, ev, s: np.ndarray) -> Rows:
    """Every group's rows at one evaluation, one below the other."""
    parts = [g.rows(ev, s) for g in groups]
    return Rows(np.concatenate([p.c for p in parts]), np.concatenate([p.J for p in parts], axis=0))
