"""Robustness of a base over an installation tolerance: the certified worst case, feasibility, distances to events.

An installed base errs by up to ``delta_k`` in each of its six DOFs (the tolerance box
``x_c + [-delta, delta]``, default +-5 mm and +-0.5 deg). The robot runs the program taught at
the optimum: every pose keeps the IK solution chosen there (its branch label, the 2 pi wrap
nearest the taught configuration), :class:`Program`. Three answers, all for that program:

* **Feasibility** (:func:`base_status`, the one function deciding whether a base is usable): every
  pose has a solution on its branch (else the *edge of reach*, or a *singularity* where the
  branch ends while other solutions exist), inside the joint limits, away from a singularity
  (manipulability above ``SINGULAR_RATIO`` of the arm's reference). A later "collides" status
  goes here.
* **The certified worst case** (:func:`certify_box`): an upper bound of the task time over the
  box. On a cell (centre c, half-widths h) sampled at c and its 2k face centres c +- h_l e_l,
  every joint motion ``dq_ij`` of move j and joint i (controller angles, eq. 12 Jacobians G)
  obeys ``|dq_ij(c + d) - dq_ij(c) - G_ij(c) d| <= r_ij = SAFETY sum_k h_k V_ijk``, with
  ``V_ijk = sum_l max_+- |G_ijk(c +- h_l e_l) - G_ijk(c)|`` the gradient's variation over the
  cell measured at the face centres (a Lipschitz bound of the gradient, times SAFETY = 1.5). Joint times
  are concave nondecreasing in ``|dq|`` (eq. 1: ``2 sqrt(|dq|/a)``), so the tangent at
  ``y0 = |dq_ij(c)|`` bounds them from above: ``t_i(y) <= t_i(y0) + t_i'(y0) (y - y0)``; where
  ``dq_ij`` keeps its sign over the cell, each move time is then at most a max of affine
  functions of d, the task time a convex function of d, and its maximum over the cell is at a
  vertex: the bound is the largest of the 2^k vertex values (exact to first order). Where the
  sign may change, or the model is not concave over the interval, the joint's time is bounded by
  ``t_i(|dq_ij(c)| + |G_ij| h + r_ij)`` (monotone). A cell is smooth when every sample is
  feasible and the linear bounds keep the joints inside their limits and the manipulability
  above the singular level; otherwise it is split in two along its widest relative side, up to
  ``MAX_CELLS`` cells (fewer for a program of more than ``BUDGET_POSES`` poses, :func:`cell_budget`). A
  sample that is not feasible makes the whole box infeasible (with that base as the witness); a box not
  certified within the cell budget is reported as not feasible.
  Every cell's 2^k vertices are sampled too (their gradient variation enters V, and the model plus
  the remainder must contain the program's values there): a *validated estimate*, not a proof. With
  ``refine_cells`` (``--robust``'s answer), cells whose bound exceeds the sampled maximum by more than
  ``REFINE_GAP`` are halved further (the remainder shrinks with the square of the width).
* **The proven bound** (:func:`prove_box`): with an OPW or UR closed form, :mod:`robot_placement.affine_ik`
  encloses the program's joints over each cell of a branch and bound directly through the closed form, in
  first-order Taylor models (:mod:`robot_placement.affine`): reach, no singularity, the branch and the wrap,
  the joint ranges and the joint motions' linear part and remainder are proven over the whole cell. Otherwise
  (or where that does not close) :mod:`robot_placement.validated`'s interval kinematics encloses the joint
  Jacobians (the IK continuation proven to stay in a joint box where J is regular). Either replaces the
  estimate wherever it closes within ``PROVEN_CELLS`` (``proven``; docs/robustness.md says exactly what is
  proven and what is assumed). The interval path gives up at once when the whole box's ``beta^k`` (the cells
  a closing subdivision needs, :func:`robot_placement.validated.regularity_excess`) exceeds that budget.
* **Distances to events** (:func:`event_distances`): along each free DOF, both ways, the first
  base (scanned in ``SCAN_STEPS`` steps up to ``SCAN_RANGE`` tolerances, then its bracket refined
  8-fold per round: a bisection in batches) where the program stops being feasible, where the
  task's own selection (``branch: auto`` / ``mixed``) chooses another branch (a *branch switch*),
  or where the base region (``base.bounds``) ends.

SI inside (m, rad, s); mm and degrees in :meth:`Robustness.to_dict` and the notes.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .box_cells import ProvenBound, _halve, _halve_by, _tangent_bound, _vertex_offsets
from .evaluation import Evaluation, targets_in_base
from .evaluation.evaluator import Evaluator
from .exceptions import TaskError
from .held import HeldMemo, ProgramAt, held_at, held_slots, selection_switches
from .ik import manipulability_of_frames, solver_named
from .poses import BASE_DOFS, DEG, MM
from .task import DEFAULT_TOLERANCE_MM_DEG, tolerance_vector  # the task file's base.tolerance

if TYPE_CHECKING:
    from .task import Task

SAFETY = 1.5  # the measured variation of the gradient over a cell is inflated by half in the remainder bound
MAX_CELLS = 64  # cells a box may be split into before it is reported as not certified
# the cell budgets (MAX_CELLS, PROVEN_CELLS) are for tasks of up to BUDGET_POSES poses; a longer program gets
# proportionally fewer cells, counted as evaluated (each evaluates every pose at its 1 + 2k + 2^k samples), so that the
# work stays below the budget's for BUDGET_POSES poses (a 100-pose program near a singularity took 99 cells x 77
# samples x 100 poses, minutes, before)
BUDGET_POSES = 16
SCAN_STEPS = 8  # steps of the outward scan along each DOF (event distances)
SCAN_RANGE = 4.0  # the scan's reach, in tolerances of that DOF
REFINE_ROUNDS, REFINE_POINTS = 4, 7  # the bracket of an event refined 8-fold per round: 1/4 tolerance / 8^4
SINGULAR_RATIO = 1e-6  # manipulability below this fraction of the arm's reference: singular (as the evaluator)

OK, REACH, SINGULAR, LIMIT = 0, 1, 2, 3  # feasibility codes of :func:`base_status` (a "collides" code comes later)
EVENT_TEXT = {
    REACH: "edge of reach",
    SINGULAR: "singularity",
    LIMIT: "joint limit",
}
KIND_KEY = {REACH: "reach", SINGULAR: "singularity", LIMIT: "joint_limit"}


def cell_budget(cells: int, n_poses: int) -> int:
    """A budget of ``cells`` cells for a program of at most ``BUDGET_POSES`` poses, scaled down for a longer one.

    ``max(1, cells BUDGET_POSES // n_poses)``: the cells times the poses stay below ``cells BUDGET_POSES``.
    """
    return cells if n_poses <= BUDGET_POSES else max(1, cells * BUDGET_POSES // n_poses)


def default_tolerance(planar: bool) -> np.ndarray:
    """The default box, +-5 mm and +-0.5 deg on every DOF (x, y, r for a planar arm) [m, rad]."""
    mm, deg = DEFAULT_TOLERANCE_MM_DEG
    return tolerance_vector([mm] * 3, [deg] * 3, planar)


def parse_tolerance_option(text: str, planar: bool) -> np.ndarray:
    """``--tolerance MM,DEG`` (or six numbers x,y,z,w,p,r) of the command line as half-widths [m, rad]."""
    parts = [s for s in str(text).replace(" ", "").split(",") if s != ""]
    if len(parts) not in (2, 6):
        raise TaskError(f"--tolerance {text!r}: give MM,DEG (e.g. 5,0.5) or six numbers x,y,z,w,p,r (mm, deg)")
    try:
        v = [float(s) for s in parts]
    except ValueError:
        raise TaskError(f"--tolerance {text!r} must be numbers, e.g. 5,0.5 (mm, deg)") from None
    xyz, wpr = ([v[0]] * 3, [v[1]] * 3) if len(v) == 2 else (v[:3], v[3:])
    return tolerance_vector(xyz, wpr, planar, where="--tolerance")


def check_tolerance(task: Task, delta: np.ndarray) -> None:
    """A tolerance no wider than the base region along any free DOF (else one line naming the DOF)."""
    for dof, (lo, hi) in task.bounds.items():
        k = BASE_DOFS.index(dof)
        if dof in task.free and 2.0 * delta[k] > hi - lo:
            unit, name = (MM, "mm") if dof in "xyz" else (DEG, "deg")
            raise TaskError(
                f"the tolerance +-{delta[k] / unit:g} {name} along {dof} is wider than base.bounds.{dof} "
                f"[{lo / unit:g}, {hi / unit:g}] {name}; give a smaller base.tolerance (or --tolerance)"
            )


# -- the program kept ---------------------------------------------------------------------------------


class Program:
    """The program taught at a base: each pose's IK solution (branch label, wrap), continued to other bases.

    Cached state: the solver and the reference configurations.

    Args:
        task: the task.
        ref: the task evaluated at the taught base (its ``q`` are the taught configurations).
    """

    def __init__(self, task: Task, ref: Evaluation):
        self._setup(task, np.asarray(ref.q, float), ref.branch, tuple(ref.pose_branches), float(ref.time))
        self.ref = ref

    @classmethod
    def taught(cls, task: Task, q: np.ndarray, branch: str, time: float) -> Program:
        """The program of configurations q (N, nv) [rad] on one branch (a rival of :func:`rival_programs`)."""
        prog = cls.__new__(cls)
        prog._setup(task, np.asarray(q, float), branch, (), float(time))
        prog.ref = None
        return prog

    def _setup(self, task: Task, q: np.ndarray, branch: str, pose_branches: tuple[str, ...], time: float) -> None:
        robot = task.robot
        self.task, self.robot = task, robot
        self.solver = solver_named(robot, None)
        self.labels = np.asarray(robot.branch_index(q)).reshape(-1)
        self.turn = np.where(robot.revolute, 2.0 * np.pi, 0.0)
        self.q_ref = q
        self.branch = branch
        self.time = time
        self.pose_branches = pose_branches or (branch,) * len(task.poses)
        self.batched = bool(self.solver.batched) and not getattr(self.solver, "redundant", False)
        self._piece = None
        self.w_singular = SINGULAR_RATIO * robot.reference_manipulability

    def _fallback_piece(self):
        """minimax's continuation (damped or redundant IK): one base at a time, slower, the same program."""
        if self._piece is None:
            from .optimize.pieces import Continuation
            from .optimize.problem import Problem

            free = ("x", "y", "r") if self.task.planar else BASE_DOFS
            task = replace(self.task, free=free, bounds={})
            self._prob = Problem(task, self.ref.base_vector, None)
            self._piece = Continuation(self._prob, self.ref)
        return self._piece

    def solve(self, X: np.ndarray):
        """Every IK solution of every pose at bases X (M, 6), for :meth:`at`: (positions (M, N, 3), solutions)."""
        R, p = targets_in_base(self.task, X)
        return p, self.solver.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3))

    def at(self, X: np.ndarray, jacobians: bool = True, solved=None, q_ref: np.ndarray | None = None) -> ProgramAt:
        """The program at bases X (M, 6) [m, rad]; Jacobians (eq. 12) when ``jacobians``.

        Args:
            solved: :meth:`solve` of X, when already computed (programs of other branches share it).
            q_ref: taught configurations per base (M, N, nv) [rad] instead of the program's own (one program per
                base, on the program's branch labels: the robust search's candidates).
        """
        X = np.atleast_2d(np.asarray(X, float))
        if not self.batched:
            return self._at_fallback(X)
        if solved is None:
            fast = held_at(self, X, jacobians, q_ref)
            if fast is not None:
                return fast
        robot, task = self.robot, self.task
        M, N, nv = len(X), len(task.poses), robot.nv
        p, sols = self.solve(X) if solved is None else solved
        S_ = sols.valid.shape[1]
        u = sols.u.reshape(M, N, S_, nv)
        valid = sols.valid.reshape(M, N, S_)
        branch = sols.branch.reshape(M, N, S_)
        on = valid & (branch == self.labels[None, :, None])
        base_ref = self.q_ref[None] if q_ref is None else q_ref
        ref = base_ref[:, :, None, :]
        k = np.round(np.divide(ref - u, self.turn, out=np.zeros_like(u), where=self.turn > 0))
        near = u + k * self.turn
        dist = np.where(on, np.max(np.abs(near - ref), axis=-1), np.inf)
        pick = np.argmin(dist, axis=-1)
        q = np.take_along_axis(near, pick[..., None, None], axis=2)[:, :, 0]
        solved = on.any(axis=-1)
        q = np.where(solved[..., None], q, base_ref)  # a placeholder where unsolved (masked)
        frames = robot.chain.frames(q)
        w = np.where(solved, manipulability_of_frames(robot, frames), 0.0)
        S = None
        if jacobians:
            S = self._sensitivities(X, frames, p)
        return ProgramAt(q, robot.to_controller(q), solved, valid.any(axis=-1), w, S)

    def _sensitivities(self, X: np.ndarray, frames, p: np.ndarray) -> np.ndarray:
        """d q_c / d x_b of every pose at every base (``sensitivity.joint_sensitivity``, batched)."""
        from .poses import base_twist_jacobian

        robot = self.robot
        rows = robot.space.rows
        J = robot.chain.jacobians(frames)[..., rows, :]  # (M, N, m, nv)
        M, N = p.shape[:2]
        A = np.broadcast_to(np.eye(6), (M, N, 6, 6)).copy()
        skew = np.zeros((M, N, 3, 3))
        skew[..., 0, 1], skew[..., 0, 2] = -p[..., 2], p[..., 1]
        skew[..., 1, 0], skew[..., 1, 2] = p[..., 2], -p[..., 0]
        skew[..., 2, 0], skew[..., 2, 1] = -p[..., 1], p[..., 0]
        A[..., :3, 3:] = -skew
        B = np.array([base_twist_jacobian(x) for x in X])  # (M, 6, 6)
        rhs = (A @ B[:, None])[..., rows, :]  # (M, N, m, 6)
        if J.shape[-1] == J.shape[-2]:
            try:
                du = -np.linalg.solve(J, rhs)
            except np.linalg.LinAlgError:  # an exactly singular pose (the cell is not certified there)
                du = -np.linalg.pinv(J) @ rhs
        else:
            du = -np.linalg.pinv(J) @ rhs
        return np.einsum("ab,mnbk->mnak", robot.C, du)

    def _at_fallback(self, X: np.ndarray) -> ProgramAt:
        from .sensitivity import manipulability_index

        piece = self._fallback_piece()
        robot, N, nv = self.robot, len(self.task.poses), self.robot.nv
        M = len(X)
        q = np.tile(self.q_ref, (M, 1, 1))
        S = np.zeros((M, N, nv, 6))
        solved = np.zeros((M, N), bool)
        w = np.zeros((M, N))
        free = self._prob.free
        for m, x in enumerate(X):
            out = piece.evaluate(x[free])
            if out is None:
                continue
            q[m], solved[m] = out.q, True
            S[m] = out.joint_jacobians
            w[m] = [manipulability_index(robot, u) for u in out.q]
        # without a closed form, an unsolved pose counts as out of reach
        return ProgramAt(q, robot.to_controller(q), solved, solved.copy(), w, S)


def base_status(prog: Program, P: ProgramAt) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Whether each base of P is usable with the program kept: the one feasibility test of the package's robustness.

    Returns:
        code (M,): OK, REACH, SINGULAR or LIMIT (the first failing pose's); pose (M,) and joint (M,) of it
        (-1 where OK or not a joint limit).
    """
    robot = prog.robot
    M, N = P.solved.shape
    tol = 1e-9
    u, qc = P.q, P.q_controller
    over = (
        (u < robot.urdf_lower - tol)
        | (u > robot.urdf_upper + tol)
        | (qc < robot.lower - tol)
        | (qc > robot.upper + tol)
    )  # (M, N, nv)
    code_pose = np.full((M, N), OK)
    code_pose[P.solved & (P.manipulability < prog.w_singular)] = SINGULAR
    code_pose[P.solved & over.any(axis=-1)] = LIMIT
    code_pose[~P.solved] = np.where(P.any_solution[~P.solved], SINGULAR, REACH)
    bad = code_pose != OK
    pose = np.where(bad.any(axis=1), np.argmax(bad, axis=1), -1)
    code = np.where(pose >= 0, code_pose[np.arange(M), np.maximum(pose, 0)], OK)
    joint = np.full(M, -1)
    lim = code == LIMIT
    joint[lim] = np.argmax(over[np.nonzero(lim)[0], pose[lim]], axis=-1)
    return code, pose, joint


# -- the certificate ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CellBounds:
    """:func:`cell_bounds` of C cells.

    Attributes:
        worst: certified upper bound of the task time over each cell [s] (inf unless ``status`` is 0).
        status: 0 certified, 1 infeasible (a sample is not usable), 2 not certified (split it).
        margin: how far the cell is from being certified (> 0: certified), for the robust search [1].
        witness: the first sample that is not usable, shape (C, 6), NaN where none.
        event: its :func:`base_status` code, (C,); pose: its pose, (C,); joint: its joint, (C,).
        sampled: the largest task time of the program at the samples [s], (C,) (inf if one is not usable).
        spread: each DOF's share of the time bound's remainder, (C, 6) [s] (0 off the box's DOFs): per move the
            largest over the joints of ``t_i'(|dq_ij(c)|) SAFETY V_ijk h_k / 2``, summed over the moves (where the
            refinement splits a cell, :func:`_refine`).
    """

    worst: np.ndarray
    status: np.ndarray
    margin: np.ndarray
    witness: np.ndarray
    event: np.ndarray
    pose: np.ndarray
    joint: np.ndarray
    sampled: np.ndarray
    spread: np.ndarray | None = None


def _samples(centers: np.ndarray, h: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """Each cell's centre and its face centres c +- h_l e_l (l in ``dofs``), shape (C, 1 + 2k, 6)."""
    k = len(dofs)
    out = np.repeat(centers[:, None, :], 1 + 2 * k, axis=1)
    for a, d in enumerate(dofs):
        out[:, 1 + 2 * a, d] -= h[:, d]
        out[:, 2 + 2 * a, d] += h[:, d]
    return out


def cell_samples(centers: np.ndarray, h: np.ndarray, dofs: np.ndarray) -> np.ndarray:
    """The bases :func:`cell_bounds` samples, shape (C (1 + 2k), 6) (for a shared :meth:`Program.solve`)."""
    return _samples(centers, h, dofs).reshape(-1, 6)


def _pair_variation(F: np.ndarray) -> np.ndarray:
    """sum_l max_+- |F(c +- h_l e_l) - F(c)| over the sample axis 1 (centre first, then pairs), shape F[:, 0]."""
    C, s = F.shape[:2]
    k = (s - 1) // 2
    if k == 0:
        return np.zeros_like(F[:, 0])
    D = np.abs(F[:, 1:] - F[:, :1]).reshape(C, k, 2, *F.shape[2:])
    return D.max(axis=2).sum(axis=1)


def cell_bounds(
    prog: Program,
    centers: np.ndarray,
    h: np.ndarray,
    dofs: np.ndarray,
    solved=None,
    q_ref=None,
    vertices: bool = False,
    memo: HeldMemo | None = None,
    shared: bool = False,
) -> CellBounds:
    """The certificate of each cell (centres (C, 6), half-widths (C, 6) [m, rad]) over the DOFs ``dofs`` (module doc).

    Args:
        solved: :meth:`Program.solve` of the cells' samples (:func:`cell_samples`), when already computed.
        q_ref: taught configurations per cell (C, N, nv) [rad] (:meth:`Program.at`), or None.
        vertices: also sample the 2^k vertices (the validated certificate of :func:`certify_box`): the gradient's
            variation is measured there too, and the remainder bound is checked against the program's joint motion,
            limits and manipulability at every vertex (a cell where it fails is split, not certified).
        memo: the bases evaluated before in this certificate (:class:`robot_placement.held.HeldMemo`), or None;
            it serves only the program's own configurations (``q_ref`` None).
        shared: evaluate the program once per distinct sample (the refinement's children share faces and vertices:
            about half of their samples); samples within ``SHARED_ULP`` of each other (the same point, reached
            by other float sums of the centres and half-widths) are evaluated at the first of them; it takes
            precedence over ``memo`` (``--robust``'s refinement by the remainder's shares keeps its own numbers).
    """
    task, robot, tm = prog.task, prog.robot, prog.task.time_model
    C, k = len(centers), len(dofs)
    X = _samples(centers, h, dofs)
    n_face = X.shape[1]
    signs = _vertex_offsets(k)
    if vertices and k:
        Xv = np.repeat(centers[:, None, :], len(signs), axis=1)
        Xv[:, :, dofs] += signs[None] * h[:, None, dofs]
        X = np.concatenate([X, Xv], axis=1)
        solved = None  # the shared solve covers the face samples only
    s = X.shape[1]
    if shared and solved is None and q_ref is None:
        P = _at_distinct(prog, X.reshape(-1, 6))
    elif memo is not None and solved is None and q_ref is None:
        P = memo.at(X.reshape(-1, 6))
    else:
        P = prog.at(X.reshape(-1, 6), solved=solved, q_ref=None if q_ref is None else np.repeat(q_ref, s, axis=0))
    code, pose, joint = base_status(prog, P)
    code, pose, joint = code.reshape(C, s), pose.reshape(C, s), joint.reshape(C, s)
    N, nv = len(task.poses), robot.nv
    qc = P.q_controller.reshape(C, s, N, nv)
    u = P.q.reshape(C, s, N, nv)
    S = P.S.reshape(C, s, N, nv, 6)[..., dofs]  # (C, s, N, nv, k)
    w = P.manipulability.reshape(C, s, N)
    hk = h[:, dofs]  # (C, k)
    starts = np.array([i for i, _ in task.moves])
    ends = np.array([j for _, j in task.moves])
    usable = np.all(code == OK, axis=1)
    has_vertices = s > n_face
    D_vert = signs[None] * hk[:, None, :]  # (C, 2^k, k): the vertices' offsets from the centre
    checked = np.ones(C, bool)  # the remainder bounds hold at every vertex sampled
    variation = []  # each call's V (C, ..., k): the last is the joint motions'

    def linear(F, G):
        """(value at c, |G(c)| h, remainder r) of a quantity F (C, s, ...) with gradient G (C, s, ..., k)."""
        nonlocal checked
        V = _pair_variation(G[:, :n_face])  # (C, ..., k)
        if has_vertices:
            # the variation towards the corners sees the mixed second derivatives: sum_l |H_kl| h_l at the
            # vertex where the signs of d match those of H_k (the face centres see each l alone)
            V = np.maximum(V, np.abs(G[:, n_face:] - G[:, :1]).max(axis=1))
        hb = hk.reshape(C, *([1] * (G.ndim - 3)), k)
        variation.append(V * hb)
        lin = np.sum(np.abs(G[:, 0]) * hb, axis=-1)
        r = 0.5 * SAFETY * np.sum(V * hb, axis=-1)  # the remainder's integral of t (G(c + t d) - G(c)) d
        if has_vertices:
            # validation: the first-order model plus r must contain the program's value at every vertex
            Dv = D_vert.reshape(C, len(signs), *([1] * (G.ndim - 3)), k)
            pred = F[:, :1] + np.sum(G[:, :1] * Dv, axis=-1)
            err = np.abs(F[:, n_face:] - pred)
            scale = np.maximum(np.abs(F[:, :1]).max(), 1.0)
            ok = err <= r[:, None] * (1 + 1e-9) + 1e-12 * scale
            checked &= ok.reshape(C, -1).all(axis=1)
        return F[:, 0], lin, r

    # feasibility over the cell: the joints inside their limits, the manipulability above the singular level
    q0, qlin, qr = linear(qc, S)
    Su = np.einsum("ab,csnbk->csnak", robot.C_inv, S)
    u0, ulin, ur = linear(u, Su)
    ext_q, ext_u = qlin + qr, ulin + ur
    span_q = np.where(np.isfinite(robot.upper - robot.lower), robot.upper - robot.lower, 2 * np.pi)
    span_u = np.where(np.isfinite(robot.urdf_upper - robot.urdf_lower), robot.urdf_upper - robot.urdf_lower, 2 * np.pi)
    room = np.minimum(
        np.min((np.minimum(q0 - robot.lower, robot.upper - q0) - ext_q) / span_q, axis=(1, 2)),
        np.min((np.minimum(u0 - robot.urdf_lower, robot.urdf_upper - u0) - ext_u) / span_u, axis=(1, 2)),
    )
    w_var = _pair_variation(w[:, :n_face])
    if has_vertices:
        w_var = np.maximum(w_var, np.abs(w[:, n_face:] - w[:, :1]).max(axis=1))
    w_low = w[:, 0] - SAFETY * w_var
    w_room = np.min((w_low - prog.w_singular) / robot.reference_manipulability, axis=1)
    margin = np.minimum(room, w_room)

    # the time: tangents of the concave joint times at |dq(c)|, their maximum at a vertex of the cell
    dq = qc[:, :, ends] - qc[:, :, starts]  # (C, s, nm, nv)
    G = S[:, :, ends] - S[:, :, starts]  # (C, s, nm, nv, k)
    a, lin, r = linear(dq, G)
    smooth = usable & (margin > 0) & checked
    worst = np.where(smooth, _tangent_bound(tm, a, G[:, 0], r, hk, lin), np.inf)
    # a certificate is never below a sample it was built from
    sample_t = np.sum(tm.joint_times(np.abs(dq)).max(axis=-1) + tm.move_overhead_s, axis=-1)  # (C, s)
    sampled = np.where(usable, sample_t.max(axis=1), np.inf)
    worst = np.where(smooth, np.maximum(worst, sampled), np.inf)
    status = np.where(smooth, 0, np.where(usable, 2, 1))
    margin = np.where(checked, margin, np.minimum(margin, 0.0))
    first = np.argmax(code != OK, axis=1)
    idx = np.arange(C)
    witness = np.where((~usable)[:, None], X[idx, first], np.nan)
    ev = np.where(usable, OK, code[idx, first])
    slope = tm.joint_time_slopes(np.abs(a))  # (C, nm, nv)
    spread = np.zeros((C, 6))
    spread[:, dofs] = (0.5 * SAFETY * slope[..., None] * variation[-1]).max(axis=2).sum(axis=1)
    return CellBounds(
        worst, status, margin, witness, ev, np.where(usable, -1, pose[idx, first]), joint[idx, first], sampled, spread
    )


SHARED_ULP = 1e-12  # samples closer than this [m, rad] are one base for cell_bounds(shared=True)


def _at_distinct(prog: Program, X: np.ndarray) -> ProgramAt:
    """``prog.at(X)`` evaluated once per distinct base of X (M, 6), rounded to ``SHARED_ULP``."""
    key = np.round(X / SHARED_ULP).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if len(first) == len(X):
        return prog.at(X)
    P = prog.at(X[first])
    return ProgramAt(
        P.q[inverse],
        P.q_controller[inverse],
        P.solved[inverse],
        P.any_solution[inverse],
        P.manipulability[inverse],
        None if P.S is None else P.S[inverse],
    )


PROVEN_CELLS = 4096  # cells the proven bound may use (branch and bound) before it stops refining
PROVEN_GAP = 5e-3  # refine cells whose bound exceeds the best time sampled by more than this fraction
# more than GIVE_UP_VOLUME of the box still open after PROVEN_CELLS / 2^k cells: one more halving of every DOF would
# already use the budget, so the enclosure is too wide for this box; give up early (the validated estimate is reported)
GIVE_UP_VOLUME = 0.75
REFINE_CELLS = 16  # cells --robust's validated estimate may add to tighten its bound (branch and bound, certify_box)
REFINE_WAYS = 3  # a refined cell is split along its 3 widest sides at once (8 children)
REFINE_GAP = 5e-4  # refine cells whose validated bound exceeds the largest time sampled by more than this fraction


def prove_box(
    prog: Program,
    center: np.ndarray,
    delta: np.ndarray,
    max_cells: int | None = None,
    gap: float = PROVEN_GAP,
    memo: HeldMemo | None = None,
    affine_gap: float = REFINE_GAP,
    floor: float = -np.inf,
    target: float = np.inf,
    affine: bool = True,
) -> ProvenBound:
    """A proven upper bound of the program's task time over the box ``center +- delta`` [m, rad] (branch and bound).

    Each cell's remainder comes from :func:`robot_placement.validated.jacobian_enclosure` (the joint Jacobians
    enclosed over the whole cell, by interval kinematics): ``|dq(c + d) - dq(c) - G(c) d| <= sum_k W_k h_k``
    with ``W = |G_mid - G(c)| + G_rad`` (the mean value theorem), the joints' ranges over the cell from the
    same enclosure (inside the limits), the manipulability above ``|det J(c)| (1 - beta)^m`` (above the
    singular level), then the tangent bound of step 2. A cell that does not close, or whose bound exceeds the
    best time sampled by more than ``gap``, is split in two along its widest relative side; past ``max_cells``
    the refinement stops (the bound still holds if every cell closed); None: ``PROVEN_CELLS`` scaled by
    :func:`cell_budget` to the program's poses. ``memo``: the certificate's bases evaluated before (the box's
    centre is its first cell's), or None.

    An OPW or UR closed form (:func:`robot_placement.affine_ik.applies`) is proven first by the Taylor models of
    its closed form (:func:`robot_placement.affine_ik.prove_box_affine`, refined to ``affine_gap`` of the largest
    time known, ``floor``, or to ``target``); the interval kinematics below is the fallback where that does not
    close (``affine=False``: the fallback alone, for comparison).
    """
    from .affine_ik import applies, prove_box_affine
    from .validated import jacobian_enclosure, regularity_excess

    robot, task = prog.robot, prog.task
    if max_cells is None:
        max_cells = cell_budget(PROVEN_CELLS, len(task.poses))
    if affine and prog.batched and applies(prog):
        pa = prove_box_affine(prog, center, delta, max_cells, affine_gap, floor, target)
        if pa.proven:
            return pa
    tm = task.time_model
    if not prog.batched:
        return ProvenBound(np.inf, False, -np.inf, 0)
    dofs = np.nonzero(delta > 0)[0]
    starts = np.array([i for i, _ in task.moves])
    ends = np.array([j for _, j in task.moves])
    pend_c, pend_h = np.asarray(center, float)[None], np.asarray(delta, float)[None]
    done_worst, lower, cells = -np.inf, -np.inf, 0
    give_up = max(max_cells >> len(dofs), 16)
    first = True
    while len(pend_c):
        cells += len(pend_c)
        P = prog.at(pend_c) if memo is None else memo.at(pend_c)
        code, _, _ = base_status(prog, P)
        if np.any(code != OK):
            return ProvenBound(np.inf, False, lower, cells)
        du = np.einsum("ab,mnbk->mnak", robot.C_inv, P.S)
        if first:
            # the cost estimate: a cell closes only where beta < 1, and beta shrinks about linearly with the
            # cell's width, so about beta^k cells are needed; beyond the budget, give up at once (cheaply)
            first = False
            beta = float(regularity_excess(robot, P.q, du, pend_c, pend_h).max())
            if beta > 1.0 and len(dofs) * np.log(beta) > np.log(max_cells):
                return ProvenBound(np.inf, False, float(program_time(prog, P).max()), cells)
        E = jacobian_enclosure(robot, P.q, du, pend_c, pend_h)
        hk = pend_h[:, dofs]
        hb = hk[:, None, None, :]
        S0 = P.S[..., dofs]  # (C, N, nv, k)
        Gm, Gr = E.G_mid[..., dofs], E.G_rad[..., dofs]
        # the joints over the cell: controller angles by the mean value theorem, URDF values from the joint box
        q_ext = np.sum((np.abs(Gm) + Gr) * hb, axis=-1)
        q0, u0 = P.q_controller, P.q
        room = np.minimum(
            np.min(np.minimum(q0 - robot.lower, robot.upper - q0) - q_ext, axis=(1, 2)),
            np.min(np.minimum(u0 - robot.urdf_lower, robot.urdf_upper - u0) - E.u_rad, axis=(1, 2)),
        )
        closed = E.proven & (room > 0) & np.all(E.w_low > prog.w_singular, axis=1)
        a = q0[:, ends] - q0[:, starts]  # (C, nm, nv)
        G0 = S0[:, ends] - S0[:, starts]
        W = np.abs((Gm[:, ends] - Gm[:, starts]) - G0) + Gr[:, ends] + Gr[:, starts]
        r = np.sum(W * hb, axis=-1)
        lin = np.sum(np.abs(G0) * hb, axis=-1)
        bound = np.where(closed, _tangent_bound(tm, a, G0, r, hk, lin), np.inf)
        lower = max(lower, float(program_time(prog, P).max()))
        loose = ~closed | (bound > lower * (1.0 + gap))
        if np.any(~loose):
            done_worst = max(done_worst, float(bound[~loose].max()))
        split = np.nonzero(loose)[0]
        if not split.size:
            break
        open_volume = float(np.sum(np.prod(pend_h[~closed][:, dofs] / delta[dofs], axis=1)))
        if cells >= give_up and open_volume > GIVE_UP_VOLUME:
            return ProvenBound(np.inf, False, lower, cells)
        if cells + 2 * split.size > max_cells:
            if np.all(closed[split]):  # stop refining: the cells' bounds hold as they are
                done_worst = max(done_worst, float(bound[split].max()))
                break
            return ProvenBound(np.inf, False, lower, cells)
        rel = np.where(delta > 0, pend_h[split] / np.where(delta > 0, delta, 1.0), 0.0)
        d = np.argmax(rel, axis=1)
        h = pend_h[split].copy()
        h[np.arange(split.size), d] /= 2.0
        c_lo, c_hi = pend_c[split].copy(), pend_c[split].copy()
        c_lo[np.arange(split.size), d] -= h[np.arange(split.size), d]
        c_hi[np.arange(split.size), d] += h[np.arange(split.size), d]
        pend_c, pend_h = np.vstack([c_lo, c_hi]), np.vstack([h, h])
    return ProvenBound(max(done_worst, lower), True, lower, cells)


@dataclass(frozen=True)
class BoxCertificate:
    """:func:`certify_box`'s answer.

    Attributes:
        worst_time: certified upper bound of the task time over the box [s]; inf when not feasible.
        feasible: every base of the box keeps every pose usable with the program (certified).
        certified: the box was decided (feasible and bounded, or a witness found) within ``MAX_CELLS``; False
            for a redundant arm, whose bound is an estimate (:func:`robustness`).
        sampled_worst: the largest time of the program at the bases sampled [s] (a lower bound of the worst case).
        cells: cells the box was split into.
        proven: ``worst_time`` is :func:`prove_box`'s proven bound (Taylor models of the closed-form IK, or
            interval kinematics); False: the validated estimate of :func:`cell_bounds` (the remainder measured,
            checked at every vertex, not proven).
        proven_cells: cells :func:`prove_box` used (0 when not tried).
        witness: a base of the box that is not usable (x, y, z, w, p, r) [m, rad], or None.
        witness_event: its event code (REACH, SINGULAR, LIMIT), or OK; witness_pose, witness_joint: 0-based or -1.
    """

    worst_time: float
    feasible: bool
    certified: bool
    sampled_worst: float
    cells: int
    witness: np.ndarray | None
    witness_event: int
    witness_pose: int
    witness_joint: int
    proven: bool = False
    proven_cells: int = 0


def _refine(prog, C, H, W, sampled, delta, dofs, validate, budget, gap, spread=None, memo=None):
    """Branch and bound of the certified cells (C, H, bounds W): halve those above ``sampled (1 + gap)``.

    ``spread``: the cells' :attr:`CellBounds.spread`; a cell is then halved along the DOFs of its largest shares of
    the remainder (:func:`_halve_by`) instead of its widest sides relative to ``delta`` (:func:`_halve`).
    Returns (cells, half-widths, bounds, sampled, cells added); cells added is -1 when a sample of a refined cell is
    not usable (cannot happen for a certified cell, but then the box is decided again rather than trusted).
    """
    extra = 0
    while True:
        loose = W > sampled * (1.0 + gap)
        n = int(loose.sum())
        # split along up to REFINE_WAYS sides at once (fewer batched rounds), fewer when the budget is short
        ways = next((m for m in range(min(REFINE_WAYS, len(dofs)), 0, -1) if extra + (n << m) <= budget), 0)
        if not n or not ways:
            break
        if spread is None:
            nc, nh = _halve(C[loose], H[loose], delta, ways)
        else:
            nc, nh = _halve_by(C[loose], H[loose], spread[loose], ways)
        cb = cell_bounds(prog, nc, nh, dofs, vertices=validate, shared=spread is not None, memo=memo)
        extra += len(nc)
        if np.any(cb.status == 1):
            return C, H, W, sampled, -1
        sampled = max(sampled, float(cb.sampled.max()))
        ok = cb.status == 0
        # a child that is not certified (its own samples more demanding) keeps its parent's bound
        parent_w = np.tile(W[loose], 1 << ways)
        w_new = np.where(ok, np.minimum(cb.worst, parent_w), parent_w)
        C, H, W = np.vstack([C[~loose], nc]), np.vstack([H[~loose], nh]), np.concatenate([W[~loose], w_new])
        if spread is not None:
            spread = np.vstack([spread[~loose], cb.spread])
    return C, H, W, sampled, extra


def certify_box(
    prog: Program,
    center: np.ndarray,
    delta: np.ndarray,
    max_cells: int | None = None,
    validate: bool = True,
    prove: bool = True,
    refine_cells: int = 0,
    refine_gap: float = REFINE_GAP,
    prove_cells: int | None = None,
    refine_spread: bool = False,
    screen: bool = False,
) -> BoxCertificate:
    """The certified worst case and feasibility of the box ``center +- delta`` [m, rad] (see the module).

    Args:
        max_cells: cells the box may be split into; None: ``MAX_CELLS``, and for a program of more than
            ``BUDGET_POSES`` poses :func:`cell_budget`'s count of cells evaluated (split or not).
        validate: sample every cell's 2^k vertices too (:func:`cell_bounds` ``vertices``); False: the face
            centres only (the robust search's cheaper score, not the reported certificate).
        prove: once the box is decided feasible, replace the bound by :func:`prove_box`'s proven one where that
            closes within its budget (``proven``).
        refine_cells, refine_gap: once decided, the cells whose bound exceeds the largest time sampled by more
            than ``refine_gap`` (relative) are halved (branch and bound) while at most ``refine_cells`` more cells
            are evaluated: the remainder of a cell shrinks with the square of its width, so the bound approaches
            the sampled maximum (0, the default: no refinement; ``--robust`` refines its answer with
            ``REFINE_CELLS``).
        prove_cells: the cell budget of :func:`prove_box` (scaled to the poses as its own); None: its default.
        refine_spread: the refinement halves a cell along the DOFs of its largest shares of the remainder
            (:attr:`CellBounds.spread`; ``--robust``'s final answer) instead of its widest sides relative to delta.
        screen: first evaluate the box's centre and face centres without the Jacobians and return the first that
            is not usable as the witness (the answer of the first cell, whose samples begin with these), else go
            on as without it; :func:`robustness` asks for it where an event lies within the tolerance (a base on
            a joint limit: the witness is then found without the 2^k vertices and the Jacobians of all 77).
    """
    # a long program's budget counts the cells evaluated (the work), a short one's the cells the box is split into
    long = max_cells is None and len(prog.task.poses) > BUDGET_POSES
    asked = max_cells
    if max_cells is None:
        max_cells = cell_budget(MAX_CELLS, len(prog.task.poses))
    dofs = np.nonzero(delta > 0)[0]
    pending_c, pending_h = np.asarray(center, float)[None], np.asarray(delta, float)[None]
    sampled, cells, evaluated = -np.inf, 1, 0
    done_c, done_h, done_w, done_s = [], [], [], []  # the certified cells, their bounds and remainders' shares
    # the children of a halved cell repeat some of its samples: those are evaluated once (exactly the same rows)
    memo = HeldMemo(prog) if prog.batched else None
    if screen and validate and dofs.size and memo is not None:
        X = _samples(pending_c, pending_h, dofs)[0]
        code, pose, joint = base_status(prog, prog.at(X, jacobians=False))
        bad = np.nonzero(code != OK)[0]
        if bad.size:  # the first cell's witness: its first sample not usable, in the order cell_bounds samples
            i = bad[0]
            return BoxCertificate(np.inf, False, True, np.inf, cells, X[i], int(code[i]), int(pose[i]), int(joint[i]))
    while len(pending_c):
        cb = cell_bounds(prog, pending_c, pending_h, dofs, vertices=validate, memo=memo)
        evaluated += len(pending_c)
        bad = np.nonzero(cb.status == 1)[0]
        if bad.size:
            i = bad[0]
            return BoxCertificate(
                np.inf, False, True, np.inf, cells, cb.witness[i], int(cb.event[i]), int(cb.pose[i]), int(cb.joint[i])
            )
        done = cb.status == 0
        done_c.append(pending_c[done])
        done_h.append(pending_h[done])
        done_w.append(cb.worst[done])
        if refine_spread:
            done_s.append(cb.spread[done])
        sampled = max(sampled, float(cb.sampled.max()))
        split = np.nonzero(~done)[0]
        if not split.size:
            break
        if (evaluated + 2 * split.size if long else cells + split.size) > max_cells:
            return BoxCertificate(np.inf, False, False, sampled, cells, None, OK, -1, -1)
        cells += split.size
        pending_c, pending_h = _halve(pending_c[split], pending_h[split], delta)
    C, H, W = np.vstack(done_c), np.vstack(done_h), np.concatenate(done_w)
    if refine_cells > 0:
        budget = cell_budget(refine_cells, len(prog.task.poses))
        spread = np.vstack(done_s) if refine_spread else None
        C, H, W, sampled, extra = _refine(
            prog, C, H, W, sampled, delta, dofs, validate, budget, refine_gap, spread, memo
        )
        if extra < 0:  # a refined sample is not usable: the box is decided again from scratch, without refinement
            return certify_box(prog, center, delta, asked, validate, prove, 0, refine_gap, prove_cells)
        cells += extra
    worst = float(W.max())
    cert = BoxCertificate(worst, True, True, sampled, cells, None, OK, -1, -1)
    if prove:
        budget = None if prove_cells is None else cell_budget(prove_cells, len(prog.task.poses))
        pb = prove_box(
            prog, center, delta, max_cells=budget, memo=memo, affine_gap=refine_gap, floor=sampled, target=worst
        )
        if pb.proven:
            worst = max(pb.worst_time, sampled)
            cert = replace(cert, worst_time=worst, proven=True, proven_cells=pb.cells)
        else:
            cert = replace(cert, proven_cells=pb.cells)
    return cert


# -- distances to events ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Event:
    """The nearest event along one free DOF in one direction.

    Attributes:
        dof: ``x`` .. ``r``; direction: +1 or -1.
        distance: from the base to the event [m or rad]; None when none lies within the scan (``reach``).
        kind: ``reach``, ``singularity``, ``joint_limit``, ``branch_switch`` or ``bound``; ``""`` when none.
        pose: the pose concerned (0-based), or -1; joint: the joint (0-based) of a joint limit, or -1.
        reach: how far the scan looked [m or rad].
        to_branch: the branch the task's own choice switches to (a branch switch), else ``""``.
    """

    dof: str
    direction: int
    distance: float | None
    kind: str
    pose: int
    joint: int
    reach: float
    to_branch: str = ""


def program_time(prog: Program, P: ProgramAt) -> np.ndarray:
    """The program's task time at each base of P [s], shape (M,) (inf where a pose is not solved)."""
    tm = prog.task.time_model
    starts = np.array([i for i, _ in prog.task.moves])
    ends = np.array([j for _, j in prog.task.moves])
    dq = P.q_controller[:, ends] - P.q_controller[:, starts]
    t = np.sum(tm.move_times(dq), axis=-1)
    return np.where(P.solved.all(axis=1), t, np.inf)


SWITCH_WINDOW = 0.1  # a branch slower than the program by more than this fraction cannot overtake it nearby


def rival_programs(prog: Program, x: np.ndarray) -> tuple[Program, ...]:
    """The other branches that may become faster than the program near x (``branch: auto``), as programs.

    Each other branch's program at x takes, at every pose, that branch's solution with the wrap nearest the
    previous pose's (the first pose's nearest the kept program's): no move turns a joint by a needless 2 pi.
    A branch slower than the program by more than ``SWITCH_WINDOW`` at x is left out: over the scan (a few
    tolerances) the times change by a few per cent at most.
    """
    task, robot = prog.task, prog.robot
    if task.branch != "auto" or not prog.batched:
        return ()
    _, sols = prog.solve(np.asarray(x, float)[None])
    u, valid, branch = sols.u, sols.valid, sols.branch  # (N, S, nv), (N, S), (N, S)
    rivals = []
    for b, name in enumerate(robot.branch_names):
        if name == prog.branch:
            continue
        on = valid & (branch == b)
        if not on.any(axis=1).all():
            continue
        # the wraps chained along the poses (the first nearest the kept program's), so that no move turns by 2 pi
        q = np.empty_like(prog.q_ref)
        prev = prog.q_ref[0]
        for n in range(len(q)):
            k = np.round(np.divide(prev - u[n], prog.turn, out=np.zeros_like(u[n]), where=prog.turn > 0))
            near = u[n] + k * prog.turn
            dist = np.where(on[n], np.max(np.abs(near - prev), axis=-1), np.inf)
            q[n] = prev = near[int(np.argmin(dist))]
        qc = robot.to_controller(q)
        t = sum(task.time_model.move_time(qc[j] - qc[i])[0] for i, j in task.moves)
        if t <= prog.time * (1 + SWITCH_WINDOW):
            rivals.append(Program.taught(task, q, name, t))
    return tuple(rivals)


def _events_at(prog: Program, rivals, evaluator: Evaluator, X: np.ndarray):
    """Event code at each base (OK, REACH, SINGULAR, LIMIT, or 'switch'), with pose and joint."""

    # the held slots solve each program apart (the closed form is cheap, the FK of every slot is not)
    solved = prog.solve(X) if prog.batched and held_slots(prog) is None else None
    P = prog.at(X, jacobians=False, solved=solved)
    code, pose, joint = base_status(prog, P)
    kinds = code.astype(object)
    if prog.task.branch == "auto" and rivals:
        own = program_time(prog, P)
        for rv in rivals:
            faster = (program_time(rv, rv.at(X, jacobians=False, solved=solved)) < own * (1 - 1e-9)) & (code == OK)
            for m in np.nonzero(faster)[0]:
                if _is_ok(kinds[m]):
                    kinds[m], pose[m] = f"switch:{rv.branch}", -1
    elif prog.task.branch == "mixed":
        ok = np.nonzero(code == OK)[0]
        if ok.size and len(prog.task.poses) > BUDGET_POSES and held_slots(prog) is not None:
            sw, sp, to = selection_switches(prog, X[ok], P.q[ok])
            for m, s, b in zip(ok[sw], sp[sw], to[sw], strict=True):
                kinds[m], pose[m] = f"switch:{prog.robot.branch_names[b]}", int(s)
        elif ok.size:
            res = evaluator.evaluate_many(X[ok], branch="mixed")
            want = np.array(prog.pose_branches)
            for m, row in zip(ok, res.pose_branches, strict=True):
                diff = np.nonzero(np.asarray(row) != want)[0]
                if diff.size:
                    kinds[m], pose[m] = f"switch:{res.pose_branches[list(ok).index(m)][diff[0]]}", int(diff[0])
    return kinds, pose, joint


def _is_ok(code) -> bool:
    return not isinstance(code, str) and code == OK


def _first_events(prog: Program, rivals, evaluator: Evaluator, center: np.ndarray, dirs: list, rows, T: np.ndarray):
    """The first point that is not usable along each of the directions ``rows`` (indices into ``dirs``).

    Args:
        T: each direction's distances from ``center`` in increasing order [m or rad], shape (A, P).

    Returns:
        (first (A,): the index into T's row of the first point whose event code is not OK, -1 where every point is;
        the :func:`_events_at` answer (kind, pose, joint) at that point, or None).

    The answer is that of one batch of every point (each base's code depends on that base alone). A closed form's
    program evaluates the first point of every direction first and the others only where the first is usable: an
    event within the first step (a base on a joint limit or the guard, the rule for minimax's optima of long
    programs) then costs one base per direction, not P.
    """
    A, n_pts = T.shape
    first = np.full(A, -1)
    info: list = [None] * A
    stages = [np.arange(1), np.arange(1, n_pts)] if prog.batched and n_pts > 1 else [np.arange(n_pts)]
    todo = np.arange(A)
    for cols in stages:
        if not todo.size:
            break
        X = np.repeat(np.asarray(center, float)[None], todo.size * cols.size, axis=0)
        for b, a in enumerate(todo):
            X[b * cols.size : (b + 1) * cols.size, dirs[rows[a]][1]] += dirs[rows[a]][2] * T[a, cols]
        kinds, pose, joint = _events_at(prog, rivals, evaluator, X)
        for b, a in enumerate(todo):
            i = next((i for i in range(cols.size) if not _is_ok(kinds[b * cols.size + i])), None)
            if i is not None:
                m = b * cols.size + i
                first[a], info[a] = int(cols[i]), (kinds[m], int(pose[m]), int(joint[m]))
        todo = todo[first[todo] < 0]
    return first, info


def event_distances(prog: Program, evaluator: Evaluator, center: np.ndarray, delta: np.ndarray) -> tuple[Event, ...]:
    """Along each free DOF, both ways: the distance to the nearest event, by a scan then bisection (see the module)."""
    task = prog.task
    dirs = []
    for dof in task.free:
        d = BASE_DOFS.index(dof)
        tol = delta[d] if delta[d] > 0 else (5 * MM if dof in "xyz" else 0.5 * DEG)
        for sgn in (-1, 1):
            dirs.append((dof, d, sgn, SCAN_RANGE * tol))
    if not dirs:
        return ()
    rivals = rival_programs(prog, center)
    steps = np.arange(1, SCAN_STEPS + 1) / SCAN_STEPS
    every = np.arange(len(dirs))
    first, info = _first_events(
        prog, rivals, evaluator, center, dirs, every, np.array([reach * steps for _, _, _, reach in dirs])
    )
    lo = np.zeros(len(dirs))
    hi = np.full(len(dirs), np.nan)
    final = {}  # the event code, pose and joint at hi (the last point found not usable), per direction
    for a, (_, _, _, reach) in enumerate(dirs):
        if first[a] >= 0:
            hi[a] = reach * steps[first[a]]
            lo[a] = reach * steps[first[a] - 1] if first[a] else 0.0
            final[a] = info[a]
    active = np.nonzero(np.isfinite(hi))[0]
    # the bracket [lo, hi] refined REFINE_POINTS-fold per round, all directions in one batched call
    for _ in range(REFINE_ROUNDS):
        if not active.size:
            break
        f = np.arange(1, REFINE_POINTS + 1) / (REFINE_POINTS + 1)
        t = lo[active, None] + f[None] * (hi[active] - lo[active])[:, None]  # (A, P)
        fm, im = _first_events(prog, rivals, evaluator, center, dirs, active, t)
        for b, a in enumerate(active):
            if fm[b] >= 0:
                hi[a], lo[a] = t[b, fm[b]], (t[b, fm[b] - 1] if fm[b] else lo[a])
                final[int(a)] = im[b]
            else:
                lo[a] = t[b, -1]
    out = []
    for a, (dof, d, sgn, reach) in enumerate(dirs):
        dist, kind, pose, joint, to = None, "", -1, -1, ""
        if a in final:
            # the event lies between lo (usable) and hi (not), a bracket of 1/8^REFINE_ROUNDS of a scan step
            c, pose, joint = final[a]
            switch = isinstance(c, str) and c.startswith("switch:")
            dist, kind = float(hi[a]), "branch_switch" if switch else KIND_KEY.get(c, "reach")
            to = c.split(":", 1)[1] if switch else ""
            if kind != "joint_limit":
                joint = -1
        bound = task.bounds.get(dof)
        if bound is not None:
            to_bound = (bound[1] - center[d]) if sgn > 0 else (center[d] - bound[0])
            to_bound = max(float(to_bound), 0.0)
            if dist is None or to_bound < dist:
                dist, kind, pose, joint = to_bound, "bound", -1, -1
        if dist is not None and dist > reach:  # beyond the scan: an event farther than the bound may be missed
            dist, kind, pose, joint = None, "", -1, -1
        out.append(Event(dof, sgn, dist, kind, pose, joint, reach, to if kind == "branch_switch" else ""))
    return tuple(out)


# -- the answer -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Robustness:
    """The robustness of a base over its tolerance box (:func:`robustness`).

    Attributes:
        tolerance: half-widths of the box (x, y, z, w, p, r) [m, rad], shape (6,).
        base: the box's centre (x, y, z, w, p, r) [m, rad], shape (6,).
        nominal_time: the program's time at the centre [s].
        certificate: the box's :class:`BoxCertificate` (worst case, feasibility).
        events: the nearest event along each free DOF, both ways.
        pose_branches: the program's branch of each pose.
        wall_time_s: the time this took [s].
    """

    tolerance: np.ndarray
    base: np.ndarray
    nominal_time: float
    certificate: BoxCertificate
    events: tuple[Event, ...]
    pose_branches: tuple[str, ...]
    wall_time_s: float

    @property
    def worst_time(self) -> float:
        return self.certificate.worst_time

    @property
    def feasible(self) -> bool:
        return self.certificate.feasible

    @property
    def notes(self) -> tuple[str, ...]:
        """A line per event within the tolerance (``0.04 mm from the edge of reach of pose 1 along +x``)."""
        notes = []
        for e in self.events:
            d = BASE_DOFS.index(e.dof)
            if e.distance is None or not e.distance <= self.tolerance[d] or self.tolerance[d] <= 0:
                continue
            notes.append(
                f"{_length(e.dof, e.distance)} from the {event_words(e)} along {'+' if e.direction > 0 else '-'}{e.dof}"
            )
        c = self.certificate
        if not c.feasible:
            box = tolerance_text(self.tolerance)
            if c.witness is not None:
                notes.append(f"not every base of the box {box} is usable: {_witness_text(self)}")
            else:
                cells = cell_budget(MAX_CELLS, len(self.pose_branches))
                notes.append(f"the box {box} could not be certified within {cells} cells (an event lies inside)")
        return tuple(notes)

    def to_dict(self) -> dict:
        """The JSON object ``"robustness"`` of ``optimize --json`` (mm, deg, s)."""
        c = self.certificate
        unit = np.array([MM] * 3 + [DEG] * 3)
        return {
            "tolerance": {
                "xyz_mm": [round(float(v), 6) for v in self.tolerance[:3] / MM],
                "wpr_deg": [round(float(v), 6) for v in self.tolerance[3:] / DEG],
            },
            "nominal_time_s": round(self.nominal_time, 6),
            "worst_time_s": None if not np.isfinite(c.worst_time) else round(c.worst_time, 6),
            "sampled_worst_time_s": None if not np.isfinite(c.sampled_worst) else round(c.sampled_worst, 6),
            "feasible": bool(c.feasible),
            "certified": bool(c.certified),
            "proven": bool(c.proven),
            "cells": int(c.cells),
            "witness": None
            if c.witness is None
            else {
                "base": [round(float(v), 6) for v in c.witness / unit],
                "event": KIND_KEY.get(c.witness_event, ""),
                "pose": c.witness_pose + 1 if c.witness_pose >= 0 else None,
                "joint": c.witness_joint + 1 if c.witness_joint >= 0 else None,
            },
            "pose_branches": list(self.pose_branches),
            "events": [
                {
                    "dof": e.dof,
                    "direction": e.direction,
                    "distance": None if e.distance is None else round(e.distance / (MM if e.dof in "xyz" else DEG), 6),
                    "unit": "mm" if e.dof in "xyz" else "deg",
                    "kind": e.kind or None,
                    "pose": e.pose + 1 if e.pose >= 0 else None,
                    "joint": e.joint + 1 if e.joint >= 0 else None,
                    "searched_to": round(e.reach / (MM if e.dof in "xyz" else DEG), 6),
                    "to_branch": e.to_branch or None,
                }
                for e in self.events
            ],
            "notes": list(self.notes),
            "wall_time_s": round(self.wall_time_s, 6),
        }

    def text(self) -> str:
        """The robustness in a few lines (the text output of optimize)."""
        c = self.certificate
        box = tolerance_text(self.tolerance)
        if c.feasible:
            head = (
                f"robustness over {box}: worst case {c.worst_time:.4f} s "
                f"({_bound_kind(c)}; nominal {self.nominal_time:.4f} s, "
                f"+{100 * (c.worst_time / self.nominal_time - 1) if self.nominal_time > 0 else 0:.2f} %), "
                "every base reaches every pose"
            )
        else:
            head = f"robustness over {box}: not every base of the box reaches every pose (worst case infinite)"
        lines = [head]
        near = []
        for dof in dict.fromkeys(e.dof for e in self.events):
            es = [e for e in self.events if e.dof == dof and e.distance is not None]
            if es:
                e = min(es, key=lambda e: e.distance)
                near.append(f"{dof} {_length(dof, e.distance)} ({event_words(e)})")
            else:
                reach = max(e.reach for e in self.events if e.dof == dof)
                near.append(f"{dof} > {_length(dof, reach)}")
        if near:
            lines.append("  nearest event along " + "; ".join(near))
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _bound_kind(c: BoxCertificate) -> str:
    """How the worst case was obtained, in words (the text output)."""
    if not c.certified:
        return "estimated: a redundant arm"
    return "proven" if c.proven else "certified: a validated estimate"


def _length(dof: str, v: float) -> str:
    return f"{v / MM:.3g} mm" if dof in "xyz" else f"{v / DEG:.3g} deg"


def event_words(e: Event) -> str:
    """The event in words: ``edge of reach of pose 1``, ``joint limit of J3 of pose 2``; ``""`` when none."""
    if not e.kind:
        return ""
    words = {
        "reach": "edge of reach",
        "singularity": "singularity",
        "joint_limit": "joint limit",
        "branch_switch": "branch switch",
        "bound": "bound of the base region",
    }[e.kind]
    if e.kind == "joint_limit" and e.joint >= 0:
        words += f" of J{e.joint + 1}"
    if e.to_branch:
        words += f" to {e.to_branch}"
    if e.pose >= 0:
        words += f" of pose {e.pose + 1}"
    return words


def _witness_text(r: Robustness) -> str:
    c = r.certificate
    unit = np.array([MM] * 3 + [DEG] * 3)
    what = EVENT_TEXT.get(c.witness_event, "an event")
    if c.witness_event == LIMIT and c.witness_joint >= 0:
        what += f" of J{c.witness_joint + 1}"
    off = (c.witness - r.base) / unit
    parts = [f"{BASE_DOFS[k]} {off[k]:+.3g} {'mm' if k < 3 else 'deg'}" for k in range(6) if abs(off[k]) > 0]
    return f"pose {c.witness_pose + 1} meets the {what} at the base moved by {', '.join(parts)}"


def tolerance_text(delta: np.ndarray) -> str:
    """The box in words: ``+-5 mm / +-0.5 deg`` when uniform, else per DOF."""
    lin, ang = delta[:3] / MM, delta[3:] / DEG
    lin_s = sorted({round(float(v), 6) for v in lin if v > 0})
    ang_s = sorted({round(float(v), 6) for v in ang if v > 0})
    if len(lin_s) <= 1 and len(ang_s) <= 1:
        parts = ([f"+-{lin_s[0]:g} mm"] if lin_s else []) + ([f"+-{ang_s[0]:g} deg"] if ang_s else [])
        return " / ".join(parts) or "a zero box"
    return ", ".join(f"{d} +-{v:g}" for d, v in zip(BASE_DOFS, np.concatenate([lin, ang]), strict=True) if v > 0)


def robustness(
    task: Task,
    ev: Evaluation,
    delta: np.ndarray | None = None,
    prove_cells: int | None = None,
    refine_cells: int = 0,
    refine_gap: float = REFINE_GAP,
    refine_spread: bool = False,
) -> Robustness:
    """The robustness of the base of ``ev`` over the box ``+-delta`` [m, rad] (None: the task's tolerance).

    The program is ``ev``'s selection (each pose's branch and wrap); see the module for the method.
    ``prove_cells``: the cell budget of the proof (:func:`prove_box`; ``--robust`` gives its answer a larger one);
    ``refine_cells``: the validated estimate's refinement budget (:func:`certify_box`; 0 for the report of every
    optimize, within its 0.2 s; ``--robust`` refines its answer); ``refine_gap``, ``refine_spread``: as
    :func:`certify_box`'s.
    """
    t_start = _time.perf_counter()
    delta = task_tolerance(task) if delta is None else np.asarray(delta, float)
    prog = Program(task, ev)
    x = np.asarray(ev.base_vector, float)
    # the events first (the same answers in either order): one within the tolerance says the box is likely not
    # usable, and the certificate then looks for its witness among the face centres first (screen)
    evaluator = Evaluator(task)
    events = event_distances(prog, evaluator, x, delta)
    near = any(
        e.distance is not None and e.distance <= delta[BASE_DOFS.index(e.dof)] and e.kind in KIND_KEY.values()
        for e in events
    )
    cert = certify_box(
        prog,
        x,
        delta,
        prove_cells=prove_cells,
        refine_cells=refine_cells,
        refine_gap=refine_gap,
        refine_spread=refine_spread,
        screen=near,
    )
    if getattr(prog.solver, "redundant", False):
        # a redundant arm's IK polishes its arm angle: eq. 12's minimum-norm Jacobian is not the motion it follows,
        # so the linear bounds are an estimate there, not a certificate
        cert = replace(cert, certified=False, proven=False)
    return Robustness(delta, x, float(ev.time), cert, events, prog.pose_branches, _time.perf_counter() - t_start)


def task_tolerance(task: Task) -> np.ndarray:
    """The task's ``base.tolerance`` [m, rad], or the default box."""
    delta = getattr(task, "tolerance", None)
    return default_tolerance(task.planar) if delta is None else np.asarray(delta, float)
