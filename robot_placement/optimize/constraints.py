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
class SparseRows:
    """Rows ``c >= 0`` of which each touches the free base DOFs z and at most one move's scaled time s_j.

    The epigraph's structure (each move's rows read the base and its own s_j only) kept as it is, so
    that a solver sees O(moves) non-zeros instead of a dense (rows, k + moves) block
    (:mod:`.sequential_lp`).

    Attributes:
        c: values, shape (m,).
        Jz: d c / d z, shape (m, k).
        move: the move whose s_j the row reads, -1 for none, shape (m,).
        Js: d c / d s_move (0 where ``move`` is -1), shape (m,).
    """

    c: np.ndarray
    Jz: np.ndarray
    move: np.ndarray
    Js: np.ndarray

    def dense(self, n_moves: int) -> Rows:
        """The same rows as :class:`Rows` (Jacobian over (z, s), shape (m, k + n_moves))."""
        m, k = self.Jz.shape
        J = np.zeros((m, k + n_moves))
        J[:, :k] = self.Jz
        on = self.move >= 0
        J[np.nonzero(on)[0], k + self.move[on]] = self.Js[on]
        return Rows(self.c, J)


def sparse_of(rows: Rows, k: int) -> SparseRows:
    """:class:`Rows` of a group that has no ``sparse_rows`` as :class:`SparseRows` (at most one s_j per row)."""
    Js = rows.J[:, k:]
    if np.any(np.count_nonzero(Js, axis=1) > 1):
        raise ValueError("a constraint row reads more than one move time; it cannot be written as SparseRows")
    move = np.where(np.any(Js != 0, axis=1), np.argmax(Js != 0, axis=1), -1)
    return SparseRows(rows.c, rows.J[:, :k], move, np.where(move >= 0, Js[np.arange(len(move)), move], 0.0))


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

    def sparse_rows(self, ev, s: np.ndarray) -> SparseRows:
        """:meth:`rows` as :class:`SparseRows`: row (i, j) reads z and s_j only."""
        L = self.layout
        S = ev.joint_jacobians[:, :, L.free]
        dq = ev.q_controller[L.ends] - ev.q_controller[L.starts]  # (nm, nv)
        dS = (S[L.ends] - S[L.starts]).reshape(-1, L.k)  # (nm nv, k)
        cap, dcap = self.unit_model.motion_caps(self.theta_u, s)
        move = np.repeat(np.arange(L.n_moves), self.nv)
        return SparseRows(
            np.concatenate([(cap - dq).ravel(), (cap + dq).ravel()]),
            np.concatenate([-dS, dS]),
            np.concatenate([move, move]),
            np.concatenate([dcap.ravel(), dcap.ravel()]),
        )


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

    def sparse_rows(self, ev, s: np.ndarray) -> SparseRows:
        """:meth:`rows` as :class:`SparseRows` (no row reads a move time)."""
        q, Sf = self.values(ev)
        c = np.concatenate([(q - self.lower).ravel()[self.lo], (self.upper - q).ravel()[self.hi]])
        return SparseRows(c, np.concatenate([Sf[self.lo], -Sf[self.hi]]), np.full(c.size, -1), np.zeros(c.size))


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

    def sparse_rows(self, ev, s: np.ndarray, poses=None) -> SparseRows:
        """:meth:`rows` as :class:`SparseRows`, of the poses ``poses`` only (None: every pose).

        A caller that knows every pose's manipulability (the batched Jacobians give it) asks for the
        poses near the margin only: each row costs ``nv`` Pinocchio calls (:func:`manipulability_gradient`).
        """
        robot = self.robot
        poses = range(self.layout.n_poses) if poses is None else poses
        S = ev.joint_jacobians[:, :, self.layout.free]
        c, Jz = [], []
        for p in poses:
            w, dw_du = manipulability_gradient(robot, ev.q[p])
            c.append(w - self.margin)
            Jz.append(dw_du @ (robot.C_inv @ S[p]))
        m = len(c)
        Jz = np.array(Jz).reshape(m, self.layout.k)
        return SparseRows(np.array(c, dtype=float), Jz, np.full(m, -1), np.zeros(m))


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
        groups.append(Clearance(layout, cell))
    return [g for g in groups if g.size]


def stack(groups: list, ev, s: np.ndarray) -> Rows:
    """Every group's rows at one evaluation, one below the other."""
    parts = [g.rows(ev, s) for g in groups]
    return Rows(np.concatenate([p.c for p in parts]), np.concatenate([p.J for p in parts], axis=0))


def stack_sparse(groups: list, ev, s: np.ndarray, k: int) -> SparseRows:
    """Every group's rows at one evaluation as :class:`SparseRows` (a group without ``sparse_rows`` through
    :func:`sparse_of`; k free base DOFs), one below the other, in :func:`stack`'s order."""
    parts = [g.sparse_rows(ev, s) if hasattr(g, "sparse_rows") else sparse_of(g.rows(ev, s), k) for g in groups]
    return SparseRows(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("c", "Jz", "move", "Js")))


MARGIN_OF_REACH = 1e-4  # the clearance rows' margin [fraction of the reach]: an optimum on the boundary is free


class Clearance:
    """``d_p - clearance - margin >= 0`` at every pose p (the least distance of its configuration to the cell).

    ``d_p(x_b) - clearance - margin >= 0`` for each pose p, d_p the least distance over the checked pairs of the
    configuration the piece continues (:func:`robot_placement.collision.pose_clearance`: coal's nearest points and the
    frame Jacobians, the joints following the base through eq. 12). A row per pose (its closest pair may change from
    one iterate to the next: the row is a min over smooth pieces, as the time is). ``margin`` is 1e-4 of the arm's
    reach, so that an optimum on the boundary is free for the evaluation too. Paths are not rows: a move found to
    collide makes the evaluation infeasible, which minimax treats as it treats an unreachable base.
    """

    def __init__(self, layout, cell):
        self.layout, self.cell = layout, cell
        self.level = cell.options.clearance + MARGIN_OF_REACH * cell.robot.chain.reach

    @property
    def size(self) -> int:
        return self.layout.n_poses if self.cell.pairs else 0

    def rows(self, ev, s: np.ndarray) -> Rows:
        from ..collision import pose_clearance  # coal's distances, imported with a cell

        L, robot = self.layout, self.cell.robot
        x_b = ev.base_vector
        c, J = [], []
        for p in range(L.n_poses):
            du_dx = robot.C_inv @ ev.joint_jacobians[p]
            pc = pose_clearance(self.cell, x_b, ev.q[p], du_dx)
            c.append(pc.distance - self.level)
            J.append(np.concatenate([pc.gradient[L.free], np.zeros(L.n_moves)]))
        return Rows(np.array(c), np.array(J))
