"""Optimize: where to put the base so that the task takes the least time.

Three methods:

* ``paper``: the steepest descent of eq. 7, as the paper describes it: the
  gradient of the slowest joint followed with a step ``alpha`` (1e4 in mm and
  s units at the start, halved whenever the task time goes up), then the next
  joints of the ranking; per-DOF alpha scaling holds the orientation nearly
  fixed. It stops on the kinks of the max in eq. 2 (where two joints
  take equally long), which is why it is kept for reproduction only.
* ``minimax`` (default): the epigraph form of the task time,

      minimize  sum_j tau_j   over (x_b, tau)
      s.t.      |dq_ij(x_b)| <= d_i(tau_j)   for every joint i of move j,

  with ``d_i`` the time model's ``joint_motion`` (the inverse of t_i; for
  eq. 1 ``amax_i tau_j^2 / 4``), i.e. ``t_ij <= tau_j`` written so that the
  constraints stay smooth where a joint does not move (``d sqrt|dq| / d dq``
  is unbounded at dq = 0). It is
  solved by SLSQP with the analytic Jacobians of eq. 12, with the controller
  joint limits at every pose, the base bounds and an optional minimum
  manipulability as further constraints.
* ``global``: a scrambled Sobol sequence of base poses over the bounds
  (deterministic for a seed), every IK branch at each, then ``minimax`` from
  the best seeds of every branch; the distinct local optima are returned.

The optimizer never returns a time worse than the initial base's.
"""

from __future__ import annotations

import sys
import time as _time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog, minimize
from scipy.stats import qmc

from .evaluation import MIXED, Evaluation, Evaluator, targets_in_base
from .exceptions import InfeasibleError, TaskError, UnreachableError
from .parallel import single_blas_thread
from .poses import BASE_DOFS, DEG, MM, pose_from_vector, vector_from_pose
from .sensitivity import joint_sensitivity, manipulability, manipulability_index, reference_manipulability
from .task import Task

METHODS = ("paper", "minimax", "global")
UNIT = np.array([MM] * 3 + [DEG] * 3)  # [m/mm, rad/deg]
SHORT_POLISH_ITERATIONS = 8
FULL_POLISHES = 4
STALL_ITERATIONS = 5
STALL_ITERATIONS_FULL_POLISH = 10  # global's final polishes: patience costs little there
GUARD = 1e-2
PAPER_TIME_UNIT_S = 1.0  # the paper's alpha is per second of task time: eq. 7 runs on t / t0 at this unit
NEIGHBOURS = 6  # global: a seed faster than this many nearest feasible seeds stands for a basin
MAX_POLISHES = 12  # global: basin seeds polished (besides the best of every branch)
# minimax measures its time variables in units of TIME_UNIT x the initial time, which makes it
# scale-free. SLSQP's path depends on the unit (its first steps are relative to it); over random
# starts in the shipped tasks' bounds 0.7 did best (within 1 % of the optimum: S-800 38 of 44
# feasible starts, planar 26 of 33, where the former fixed 1 s unit got 31 and 21).
TIME_UNIT = 0.7
MAX_ROUNDS = 6  # minimax: pieces optimized one after the other (a new selection at the end of each)
DESCENT_TRUST = 1e-2  # minimax's stationarity check: first trust region, a fraction of the bounds' span
MAX_TURNS = 3  # minimax's pieces: whole turns tried per joint when centring a selection in the limits
DESCENT_TOL = 1e-8  # minimax's stationarity check: a decrease of less than this fraction of t0 is none


@dataclass(frozen=True)
class OptimizationResult:
    """Outcome of :func:`optimize`.

    Attributes:
        method: ``paper``, ``minimax`` or ``global``.
        initial: the task evaluated at the initial base; None when it reaches no pose set
            (possible for ``global`` only).
        optimal: the task evaluated at the optimal base (never slower than ``initial``
            when ``initial`` keeps the constraints).
        base: the optimal base pose in the world frame.
        improvement_pct: 100 (t_initial - t_optimal) / t_initial; 0.0 when the task takes
            0 s at the initial base (all poses identical: nothing to gain); None without ``initial``.
        branch: IK branch of the optimum.
        iterations: accepted steps (paper) or SLSQP iterations (summed over polishes for global).
        evaluations: objective evaluations (each one IK of every pose).
        gradient_evaluations: evaluations that also computed the gradient.
        wall_time_s: wall-clock time of the run [s].
        history: base vectors (x, y, z, w, p, r) [m, rad] of the iterates, shape (K, 6).
        history_times: task time at each iterate [s], shape (K,).
        local_optima: distinct optima found (global), best first; ``(optimal,)`` otherwise.
        message: how the run ended.
        task: the task optimized (so that a view or a report needs only the result).
    """

    method: str
    initial: Evaluation | None
    optimal: Evaluation
    base: pin.SE3
    improvement_pct: float | None
    branch: str
    iterations: int
    evaluations: int
    gradient_evaluations: int
    wall_time_s: float
    history: np.ndarray
    history_times: np.ndarray
    local_optima: tuple[Evaluation, ...]
    message: str
    task: Task | None = None


def _improvement_pct(initial: Evaluation | None, optimal: Evaluation) -> float | None:
    """100 (t_initial - t_optimal) / t_initial; 0 for a task of 0 s (identical poses), None without initial."""
    if initial is None:
        return None
    if initial.time <= 0.0:
        return 0.0
    return 100.0 * (initial.time - optimal.time) / initial.time


class _Problem:
    """A task restricted to its free DOFs, with memoized evaluations (cached state)."""

    def __init__(self, task: Task, x0: np.ndarray, min_manipulability: float | None):
        self.task = task
        self.free = np.array([BASE_DOFS.index(d) for d in task.free], dtype=int)
        if self.free.size == 0:
            raise TaskError("base.free is empty: name the DOFs the optimizer may move (x y z w p r)")
        self.x0 = np.asarray(x0, dtype=float)
        lo = np.full(6, -np.inf)
        hi = np.full(6, np.inf)
        for dof, (a, b) in task.bounds.items():
            lo[BASE_DOFS.index(dof)], hi[BASE_DOFS.index(dof)] = a, b
        self.lo, self.hi = lo[self.free], hi[self.free]
        z0 = self.x0[self.free]
        outside = [i for i in range(z0.size) if not self.lo[i] - 1e-12 <= z0[i] <= self.hi[i] + 1e-12]
        if outside:
            # x0 is task.base unless optimize() was given a base (the command line's --base)
            given = not np.array_equal(self.x0, vector_from_pose(task.base))
            source = "--base (optimize's base argument)" if given else "base.initial of the task"
            i = outside[0]
            dof = task.free[i]
            unit, name = (MM, "mm") if dof in "xyz" else (DEG, "deg")
            raise TaskError(
                f"the initial base from {source} has {dof} = {z0[i] / unit:g} {name}, outside "
                f"base.bounds.{dof} [{self.lo[i] / unit:g}, {self.hi[i] / unit:g}] {name}; "
                f"{'give a --base' if given else 'move base.initial'} inside the bounds"
            )
        self.min_manipulability = min_manipulability
        # The optimum may lie on the workspace edge, where the arm is singular
        # and dq/dx_b unbounded (eq. 12). SLSQP's manipulability constraint uses
        # at least a guard of 1e-2 of the largest manipulability over the IK
        # seeds, which keeps the constraint Jacobians finite (planar arm:
        # |q2| >= 0.6 deg); a user margin above the guard replaces it.
        self.guard = max(min_manipulability or 0.0, GUARD * reference_manipulability(task.robot))
        self.evaluator = Evaluator(task)
        self._cache: dict[tuple[bytes, str, bool], Evaluation | None] = {}

    def full(self, z: np.ndarray) -> np.ndarray:
        x = self.x0.copy()
        x[self.free] = z
        return x

    def evaluate(self, z: np.ndarray, branch: str, gradient: bool = False) -> Evaluation | None:
        """The task at free coordinates z on ``branch``; None when unreachable within the joint limits."""
        zb = np.asarray(z, float).tobytes()
        if (zb, branch, True) in self._cache:  # an evaluation with gradient serves both
            return self._cache[(zb, branch, True)]
        if (zb, branch, False) in self._cache and (not gradient or self._cache[(zb, branch, False)] is None):
            return self._cache[(zb, branch, False)]
        key = (zb, branch, gradient)
        try:
            ev = self.evaluator.evaluate(self.full(z), gradient=gradient, branch=branch)
        except UnreachableError:
            ev = None
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = ev
        return ev


def _joint_time_gradient(task: Task, ev: Evaluation, joint: int) -> np.ndarray:
    """d/dx_b of joint ``joint``'s time summed over the moves (eq. 9) [s/m, s/rad], shape (6,)."""
    S = ev.joint_jacobians
    g = np.zeros(6)
    for m in ev.moves:
        g += task.time_model.joint_time_slopes(m.dq)[joint] * (S[m.end, joint] - S[m.start, joint])
    return g


def _paper(prob: _Problem, branch: str, alpha0: float, dof_scale: np.ndarray, max_iterations: int):
    """Eq. 7 with the paper's joint ranking and alpha schedule.

    First each step follows the gradient of the joint that takes longest
    (eq. 8: the slowest joint is re-ranked at every step). Alpha starts at
    ``alpha0`` (mm^2/s, the paper's mm and s, applied to the relative time t / t0 times
    1 s, which makes the method scale-free) and is halved whenever the time
    goes up; after 30 halvings the local minimum along that joint is reached.
    Then, as the paper does, the next joints in the ranking are followed in
    turn, each from ``alpha0``, a step being kept only if the task time drops.
    On a kink of eq. 2 every step raises the time of the other joint, which is
    where this method stalls.
    """
    task = prob.task
    z = prob.x0[prob.free].copy()
    ev = prob.evaluate(z, branch, gradient=True)
    history, times = [z.copy()], [ev.time]
    unit = UNIT[prob.free]
    scale = dof_scale[prob.free]
    iterations = 0
    t0 = ev.time
    if t0 <= 0.0:
        return z, ev, 0, history, times, "the task takes 0 s (its poses are identical): nothing to optimize"
    # the descent is on the time relative to the initial one, t / t0, with alpha in mm^2 per unit of
    # relative time per second: at t0 = 1 s these are the paper's mm and s; scaling every acceleration
    # by k scales t and its gradient by 1/sqrt(k) alike, so the steps do not change (scale-free)
    relative = PAPER_TIME_UNIT_S / t0

    def descend(direction) -> None:
        nonlocal z, ev, iterations
        alpha = alpha0
        while alpha >= alpha0 * 2.0**-30 and iterations < max_iterations:
            g = direction(ev)[prob.free] * unit  # [s/mm, s/deg]
            if not np.any(g):
                return
            z_new = np.clip(z - alpha * relative * scale * g * unit, prob.lo, prob.hi)  # alpha g is in mm, deg
            ev_new = prob.evaluate(z_new, branch, gradient=True)
            if ev_new is not None and ev_new.time < ev.time - 1e-12 * t0 and _respects_margin(prob, ev_new):
                z, ev = z_new, ev_new
                iterations += 1
                history.append(z.copy())
                times.append(ev.time)
            else:
                alpha *= 0.5

    descend(lambda e: e.gradient)
    ranking = np.argsort(-sum(m.joint_times for m in ev.moves), kind="stable")
    for joint in ranking[1:]:
        descend(lambda e, j=int(joint): _joint_time_gradient(task, e, j))
    message = "alpha exhausted on every joint of the ranking (a kink or a minimum)"
    if iterations >= max_iterations:
        message = "iteration limit reached"
    return z, ev, iterations, history, times, message


@dataclass(frozen=True)
class _Piece:
    """The task on one smooth piece at one base: each pose's solution continued from a reference.

    Attributes:
        time: task time of these configurations [s] (eq. 1-2 summed over the moves).
        q: URDF joint values at each pose [rad], shape (N, nv).
        q_controller: controller angles at each pose [rad], shape (N, nv).
        joint_jacobians: d q_c / d x_b at each pose (eq. 12), shape (N, nv, 6).
    """

    time: float
    q: np.ndarray
    q_controller: np.ndarray
    joint_jacobians: np.ndarray


class _Continuation:
    """One smooth piece of the task time: every pose keeps the IK solution of a reference selection.

    The task time is piecewise smooth in the base: the selection (each pose's branch, eq. 3, and the
    2 pi wraps of its joints) changes where a joint limit is met or another selection becomes faster.
    On one piece each pose keeps its reference's branch label and takes the wrap nearest the
    reference configuration (the continuation of that IK solution), so the time is a max-of-smooth
    function of the base, the epigraph form is smooth, and joint limits are constraints instead of
    switches. The IK is the exact closed form; the Jacobians are eq. 12 at the continued solution.
    A piece ignores the joint limits (the optimizer's constraints carry them).
    """

    def __init__(self, prob: _Problem, ref: Evaluation):
        robot = prob.task.robot
        self.prob, self.robot = prob, robot
        self.labels = np.asarray(robot.branch_index(ref.q)).reshape(-1)
        self.turn = np.where(robot.revolute, 2.0 * np.pi, 0.0)
        self.ref = self._centred(ref.q)
        self._cache: dict[bytes, _Piece | None] = {}

    def _centred(self, q: np.ndarray) -> np.ndarray:
        """q with each revolute joint turned by the whole turns (the same at every pose) that keep it farthest inside.

        Turning one joint by 2 pi k at every pose changes no joint motion (q_c = C u is linear), so
        it is the same task time; of these equal selections the piece starts on the one whose
        nearest limit (URDF, and controller over q_c) is farthest away. Otherwise a selection the
        evaluator returned with a joint at its limit (J6 at -400 deg where -40 deg times the same)
        would end the optimization at a limit that an equal selection does not have.
        """
        robot = self.robot
        q = q.copy()

        def room(u: np.ndarray) -> float:
            qc = robot.to_controller(u)
            return float(
                min(
                    np.min(u - robot.urdf_lower),
                    np.min(robot.urdf_upper - u),
                    np.min(qc - robot.lower),
                    np.min(robot.upper - qc),
                )
            )

        for j in np.nonzero(self.turn > 0)[0]:
            best, best_room = q, room(q)
            for turns in range(-MAX_TURNS, MAX_TURNS + 1):
                if turns == 0:
                    continue
                u = q.copy()
                u[:, j] += turns * self.turn[j]
                r = room(u)
                if r > best_room + 1e-12:
                    best, best_room = u, r
            q = best
        return q

    def _nearest(self, u: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """u with every revolute joint shifted by the whole turns that bring it nearest ``ref``."""
        k = np.round(np.divide(ref - u, self.turn, out=np.zeros_like(u), where=self.turn > 0))
        return u + k * self.turn

    def evaluate(self, z: np.ndarray) -> _Piece | None:
        """The piece at free coordinates z; None where a pose has no solution on its branch."""
        zb = np.asarray(z, float).tobytes()
        if zb in self._cache:
            return self._cache[zb]
        prob, robot, task = self.prob, self.robot, self.prob.task
        prob.evaluator.evaluations += 1  # an IK of every pose, with the Jacobians
        prob.evaluator.gradient_evaluations += 1
        x = prob.full(z)
        R, p = targets_in_base(task, x[None])
        solver = prob.evaluator.solver
        if solver.name == "damped":  # the search of each pose's branch, started at the reference
            names = robot.branch_names
            warm = [{names[b]: u} for b, u in zip(self.labels, self.ref, strict=True)]
            sols = solver.solve_many(R[0], p[0], warm=warm, wanted=tuple(sorted({names[b] for b in self.labels})))
        else:
            sols = solver.solve_many(R[0], p[0])
        q = np.empty_like(self.ref)
        out = None
        for k in range(len(task.poses)):
            slots = np.nonzero(sols.valid[k] & (sols.branch[k] == self.labels[k]))[0]
            if not slots.size:
                break
            near = [self._nearest(sols.u[k, s], self.ref[k]) for s in slots]
            q[k] = min(near, key=lambda v: float(np.max(np.abs(v - self.ref[k]))))
        else:
            q_c = robot.to_controller(q)
            targets = [pin.SE3(R[0, k], p[0, k]) for k in range(len(task.poses))]
            S = np.array([joint_sensitivity(robot, q[k], targets[k], x) for k in range(len(targets))])
            time = sum(task.time_model.move_time(q_c[j] - q_c[i])[0] for i, j in task.moves)
            out = _Piece(float(time), q, q_c, S)
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[zb] = out
        return out


def _minimax(prob: _Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int = STALL_ITERATIONS):
    """SLSQP on the epigraph form (see the module docstring), piece by piece; ``stall``: the stall stop.

    Times are normalized by the initial task time t0: the variables are
    ``s_j = tau_j / u`` with ``u = TIME_UNIT t0``, the objective ``sum_j s_j``
    and the time constraints ``d_i(u s_j) -+ dq_ij >= 0`` (rad), with ``d_i``
    the time model's ``joint_motion`` (the inverse of t_i: ``t_ij <= tau_j``
    written so that it stays smooth where a joint does not move), for the
    paper model ``(a_i u^2 / 4) s_j^2``. Multiplying every acceleration by k
    (and every velocity by sqrt(k), jerk by k^1.5, time constant by 1/sqrt(k)),
    which divides every time by sqrt(k), gives the same iterates and base;
    ``ftol`` and the stall test are relative to t0. The caps are computed
    from the joint motions and the model's ``normalized()`` form only (times
    x sqrt(max a), for the paper model accelerations ``a_i / max(a)``:
    ``t0 sqrt(max a)`` is geometry), so that SLSQP sees the same numbers, not
    numbers that differ in their last bits: the S-800 optimum lies in a valley
    so flat that a 1e-16 difference moves the base found by 0.03 mm. A constant
    per move (``move_overhead_s``, the fanuc filter) is left out of ``tau_j``:
    it does not depend on the base (t0 and the stall test include it).

    Pieces. The task time is smooth only while every pose keeps its IK solution (branch and
    wraps, :class:`_Continuation`). Each round optimizes one piece, the selection of the true
    evaluation at the round's start, with SLSQP; where SLSQP stops, :func:`_descent_step` looks
    for a descent direction of that piece (the linearized epigraph rows within a trust region)
    and, when one gives a real decrease, SLSQP starts again from there. Then the selection is
    made again at the point reached (the evaluator's choice of wraps, and with ``branch: auto``
    of the branch: the fastest there); when it is faster than the piece, the next round
    optimizes the new piece (on its branch), at most ``MAX_ROUNDS`` rounds and
    ``max_iterations`` SLSQP iterations in all.
    """
    task, robot = prob.task, prob.task.robot
    reselect = "auto" if task.branch == "auto" else branch  # the choice made again after each piece
    ev0 = prob.evaluate(z0, branch, gradient=True)
    if ev0 is None:
        return None
    t0 = ev0.time
    k = prob.free.size
    moves = task.moves
    nm, nv, n = len(moves), robot.nv, len(task.poses)
    starts = np.array([i for i, _ in moves])
    ends = np.array([j for _, j in moves])
    unit_model = task.time_model.normalized()  # paper: accelerations a / max(a), exactly 1 for equal ones
    dq0 = np.abs(ev0.q_controller[ends] - ev0.q_controller[starts])  # (nm, nv) [rad]
    theta = np.max(unit_model.joint_times(dq0), axis=1)  # move times x sqrt(max a) [sqrt(rad)]
    if not t0 > 0.0 or not np.sum(theta) > 0.0:  # every move takes 0 s (identical poses), at every base
        return z0.copy(), ev0, 0, [z0.copy()], [t0], "the task takes 0 s (its poses are identical): nothing to optimize"
    theta_u = TIME_UNIT * float(np.sum(theta))  # u sqrt(max a), u = TIME_UNIT t0: tau_j = u s_j
    finite_lo = np.isfinite(robot.lower)
    finite_hi = np.isfinite(robot.upper)
    # the URDF's own limits bind too (on u = C^-1 q_c): every finite one where the controller map
    # couples joints (the J2/J3 interaction), else only those tighter than the controller's
    coupled = not np.allclose(robot.C, np.eye(nv))
    urdf_lo = np.isfinite(robot.urdf_lower) & (coupled | (robot.urdf_lower > robot.lower + 1e-12))
    urdf_hi = np.isfinite(robot.urdf_upper) & (coupled | (robot.urdf_upper < robot.upper - 1e-12))
    margin = prob.guard
    n_time = 2 * nm * nv
    n_con = n_time + n * int(finite_lo.sum() + finite_hi.sum() + urdf_lo.sum() + urdf_hi.sum()) + n
    # pieces need every solution at a base (a closed form, or one per branch for a non-redundant arm);
    # a redundant arm's IK has a continuum of solutions, and it is optimized on the evaluator's choice
    use_pieces = robot.nv <= robot.task_dim

    def make_constraints(evaluate):
        last = {"J": None}

        def constraints(zz):
            z, s = zz[:k], zz[k:]
            ev = evaluate(z)
            if ev is None:  # unreachable trial point: violated, the line search backs off
                J = last["J"] if last["J"] is not None else np.zeros((n_con, k + nm))
                return -np.ones(n_con), J
            S = ev.joint_jacobians[:, :, prob.free]  # (n, nv, k)
            dq = ev.q_controller[ends] - ev.q_controller[starts]  # (nm, nv)
            dS = S[ends] - S[starts]  # (nm, nv, k)
            cap, dcap = unit_model.motion_caps(theta_u, s)  # (nm, nv): joint_motion(tau_j), paper a tau^2 / 4
            c_parts = [(cap - dq).ravel(), (cap + dq).ravel()]
            J_cap = np.zeros((nm, nv, nm))
            J_cap[np.arange(nm), :, np.arange(nm)] = dcap
            J_parts = [
                np.concatenate([-dS.reshape(nm * nv, k), J_cap.reshape(nm * nv, nm)], axis=1),
                np.concatenate([dS.reshape(nm * nv, k), J_cap.reshape(nm * nv, nm)], axis=1),
            ]
            qc = ev.q_controller
            zeros = np.zeros((n * nv, nm))
            Sf = S.reshape(n * nv, k)
            lo_mask = np.tile(finite_lo, n)
            hi_mask = np.tile(finite_hi, n)
            c_parts += [(qc - robot.lower).ravel()[lo_mask], (robot.upper - qc).ravel()[hi_mask]]
            J_parts += [np.concatenate([Sf, zeros], 1)[lo_mask], np.concatenate([-Sf, zeros], 1)[hi_mask]]
            if urdf_lo.any() or urdf_hi.any():
                Su = np.einsum("ij,pjk->pik", robot.C_inv, S).reshape(n * nv, k)  # du/dx_b
                ulo, uhi = np.tile(urdf_lo, n), np.tile(urdf_hi, n)
                c_parts += [(ev.q - robot.urdf_lower).ravel()[ulo], (robot.urdf_upper - ev.q).ravel()[uhi]]
                J_parts += [np.concatenate([Su, zeros], 1)[ulo], np.concatenate([-Su, zeros], 1)[uhi]]
            w_rows, J_rows = [], []
            for p in range(n):
                w, dw_du = manipulability(robot, ev.q[p])
                w_rows.append(w - margin)
                J_rows.append(np.concatenate([dw_du @ (robot.C_inv @ S[p]), np.zeros(nm)]))
            c_parts.append(np.array(w_rows))
            J_parts.append(np.array(J_rows))
            c, J = np.concatenate(c_parts), np.concatenate(J_parts, axis=0)
            last["J"] = J
            return c, J

        return constraints

    def scaled_times(ev) -> np.ndarray:
        """The move times of ev as the variables s (feasible for the time constraints)."""
        dq = np.abs(ev.q_controller[ends] - ev.q_controller[starts])
        return np.max(unit_model.joint_times(dq), axis=1) / theta_u * (1 + 1e-9) + 1e-9

    history = [z0.copy()]
    times = [ev0.time]
    on = [branch]  # the branch of each history entry
    bar = _IterationProgress(max_iterations, f"minimax, {nm} moves")
    bounds = list(zip(prob.lo, prob.hi, strict=True)) + [(0.0, None)] * nm
    z, selection, used, message = z0.copy(), ev0, 0, ""
    for _ in range(MAX_ROUNDS if use_pieces else 1):
        if use_pieces:
            piece = _Continuation(prob, selection)
            evaluate = piece.evaluate
        else:
            piece = None

            def evaluate(zz, b=branch):
                return prob.evaluate(zz, b, gradient=True)

        constraints = make_constraints(evaluate)
        round_times: list[float] = []

        def callback(zz, *args, evaluate=evaluate, round_times=round_times, branch=branch):
            nonlocal used
            used += 1
            bar.step()
            ev = prob.evaluate(zz[:k], branch)
            if ev is not None:
                history.append(zz[:k].copy())
                times.append(ev.time)
                on.append(branch)
            own = evaluate(zz[:k])
            if own is not None:
                round_times.append(own.time)
            # SLSQP may crawl where the guard keeps the arm off a singularity: stop once the
            # last `stall` iterations all stayed within 1e-7 of the initial time (a band: an
            # iterate above an earlier one that is still descending is not a stall)
            if len(round_times) > stall and max(round_times[-stall - 1 :]) - min(round_times[-stall - 1 :]) < 1e-7 * t0:
                raise StopIteration

        while used < max_iterations:
            start = evaluate(z)
            if start is None:
                break
            res = minimize(
                lambda zz: float(np.sum(zz[k:])),
                np.concatenate([z, scaled_times(start)]),
                jac=lambda zz: np.concatenate([np.zeros(k), np.ones(nm)]),
                method="SLSQP",
                bounds=bounds,
                constraints=[
                    {
                        "type": "ineq",
                        "fun": lambda zz, f=constraints: f(zz)[0],
                        "jac": lambda zz, f=constraints: f(zz)[1],
                    }
                ],
                callback=callback,
                options={"maxiter": max_iterations - used, "ftol": 1e-10},
            )
            message = str(res.message)
            if "StopIteration" in message:
                message = f"converged: {stall} iterations changed the time by less than 1e-7 of the initial {t0:.6g} s"
            z_end = np.clip(res.x[:k], prob.lo, prob.hi)
            if evaluate(z_end) is not None and _feasible(constraints, z_end, scaled_times(evaluate(z_end)), n_time):
                z = z_end
            elif len(round_times) == 0:
                break
            # SLSQP stops where its steps no longer lower its merit function (also on a kink or
            # with its line search exhausted): go on only where the piece has a descent direction
            step = _descent_step(constraints, evaluate, scaled_times, z, prob, n_time, t0)
            if step is None:
                break
            z = step
            ev = prob.evaluate(z, branch)
            if ev is not None:
                history.append(z.copy())
                times.append(ev.time)
                on.append(branch)
        ev_true = prob.evaluate(z, reselect, gradient=True)
        own = evaluate(z)
        if piece is None or ev_true is None or own is None or not ev_true.time < own.time * (1 - 1e-12):
            break  # the selection at the point reached is the piece's own: stable
        selection = ev_true  # a faster selection there: optimize its piece next, on its branch
        if branch != MIXED:
            branch = ev_true.branch
        if used >= max_iterations:
            break
    bar.close()
    ev = prob.evaluate(z, branch, gradient=True)
    # SLSQP's iterates are not monotone in the task time (its merit function also weighs the
    # constraints), and it may end on an infeasible point: keep the best feasible point it visited.
    # Feasible is the problem solved here (the guard, which includes the margin); only when no
    # point keeps the guard (a start next to a singularity) the margin alone, if one is set
    level = prob.guard
    feasible = [(t, i) for i, t in enumerate(times) if _respects_margin(prob, prob.evaluate(history[i], on[i]), level)]
    if not feasible:
        level = None
        feasible = [(t, i) for i, t in enumerate(times) if _respects_margin(prob, prob.evaluate(history[i], on[i]))]
    if ev is None or not _respects_margin(prob, ev, level) or (feasible and min(feasible)[0] < ev.time):
        if not feasible:
            return None
        i = min(feasible)[1]
        z = history[i]
        ev = prob.evaluate(z, on[i], gradient=True)
    return z, ev, used, history, times, message


def _feasible(constraints, z: np.ndarray, s: np.ndarray, n_time: int, tol: float = 1e-9) -> bool:
    """True when z keeps every constraint except the time rows (joint limits, the guard) to ``tol``."""
    c, _ = constraints(np.concatenate([z, s]))
    return bool(np.all(c[n_time:] >= -tol))


def _descent_step(constraints, evaluate, scaled_times, z: np.ndarray, prob: _Problem, n_time: int, t0: float):
    """A point of the piece below z, from a descent direction of its epigraph form, or None.

    The linear programme over the step (dz, ds) within a trust region of half-width ``delta`` of
    the bounds' span (1 m or 1 rad where unbounded),

        minimize sum_j ds_j   s.t.  c + J (dz, ds) >= min(c, 0),  lo <= z + dz <= hi,  |dz| <= delta,

    linearizes every row at (z, s(z)), s the move times: its value is the first-order change of
    the task time along the best direction of the piece. Where it predicts a decrease of more than
    ``DESCENT_TOL`` of t0, the step is tried on the piece itself (its time lower by that much, the
    joint limits and the guard kept), the trust region shrinking by 4 down to 1e-7 of the span
    until one is. A stationary point of the piece (a KKT point of the epigraph form) has none.
    """
    k = z.size
    start = evaluate(z)
    s = scaled_times(start)
    nm = s.size
    c, J = constraints(np.concatenate([z, s]))
    span = np.where(np.isfinite(prob.hi - prob.lo), prob.hi - prob.lo, 1.0)
    unit = TIME_UNIT * t0  # s is in units of u = TIME_UNIT t0
    delta = DESCENT_TRUST
    while delta >= 1e-7:
        lo = np.concatenate([np.maximum(prob.lo - z, -delta * span), -s])
        hi = np.concatenate([np.minimum(prob.hi - z, delta * span), np.full(nm, np.inf)])
        lp = linprog(
            np.concatenate([np.zeros(k), np.ones(nm)]),
            A_ub=-J,
            b_ub=np.maximum(c, 0.0),  # a row violated by rounding (SLSQP ends within its tolerance) not worse
            bounds=list(zip(lo, hi, strict=True)),
            method="highs",
        )
        if lp.status != 0 or -lp.fun * unit <= DESCENT_TOL * t0:
            return None  # no first-order decrease worth a step
        z_new = np.clip(z + lp.x[:k], prob.lo, prob.hi)
        ev = evaluate(z_new)
        if (
            ev is not None
            and ev.time < start.time - DESCENT_TOL * t0
            and _feasible(constraints, z_new, scaled_times(ev), n_time)
        ):
            return z_new
        delta /= 4.0
    return None


class _IterationProgress:
    """A tqdm bar over a solver's iterations, on a terminal, once the run is estimated above 2 s.

    SLSQP's cost per iteration grows with the number of moves (its subproblem is dense in the
    move times): 100 moves take about 0.1 s per iteration on 2 cores, 200 about 0.5 s. The bar
    shows the estimate of the worst case (every iteration used) as it goes.
    """

    def __init__(self, total: int, what: str):
        self.total, self.what = total, what
        self.n = 0
        self.bar = None
        self.start = _time.perf_counter()

    def step(self) -> None:
        self.n += 1
        if self.bar is not None:
            self.bar.update(1)
            return
        per = (_time.perf_counter() - self.start) / self.n
        if self.n >= 2 and per * self.total > 2.0 and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, initial=self.n, desc=self.what, unit="it", leave=False)
            self.bar.set_postfix_str(f"at most {per * self.total:.0f} s")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _respects_margin(prob: _Problem, ev: Evaluation | None, level: float | None = None) -> bool:
    """True when ev exists and keeps the singularity margin at every pose (if one is set).

    Args:
        level: the least manipulability to keep instead of ``min_manipulability`` (minimax's guard), or None.
    """
    m = prob.min_manipulability if level is None else level
    if ev is None:
        return False
    return m is None or min(manipulability_index(prob.task.robot, u) for u in ev.q) >= m * (1 - 1e-6)


def _polish_starts(prob: _Problem, seeds: np.ndarray, branches, polish_per_branch: int):
    """The seeds worth polishing, as (time [s], seed index, branch), from one batched evaluation.

    Every seed is scored on every branch (:func:`evaluate_many`). A seed starts a polish on a
    branch when it is the fastest of its ``NEIGHBOURS`` nearest feasible seeds there (it stands
    for a basin; a seed's time alone is a poor predictor of its basin's optimum), at most
    ``MAX_POLISHES`` of them, fastest first, plus the best ``polish_per_branch`` seeds of every
    branch. A branch whose time at a seed equals another's (the wrist flip of a spherical wrist
    does not change |dq|) is the same problem there and is polished once.
    """
    ev = prob.evaluator
    X = np.tile(prob.x0, (len(seeds), 1))
    X[:, prob.free] = seeds
    before = ev.evaluations
    if branches == (MIXED,):
        res = ev.evaluate_many(X, branch=MIXED)
        T, names = res.time[:, None], (MIXED,)
    else:
        res = ev.evaluate_many(X, branch="auto" if len(branches) > 1 else branches[0])
        T, names = res.branch_times, res.branch_names
    ev.evaluations = before + len(seeds)  # one evaluation per seed, all its branches at once
    scale = np.where(prob.hi > prob.lo, prob.hi - prob.lo, 1.0)
    Z = (seeds - prob.lo) / scale
    D = np.sum((Z[:, None, :] - Z[None, :, :]) ** 2, axis=2)
    candidates: list[tuple[float, int, str]] = []
    for col, b in enumerate(names):
        t = T[:, col]
        feasible = np.nonzero(np.isfinite(t))[0]
        if not feasible.size:
            continue
        Df = D[np.ix_(feasible, feasible)]
        near = np.argsort(Df, axis=1)[:, 1 : NEIGHBOURS + 1]
        basin = np.all(t[feasible][:, None] <= t[feasible][near], axis=1)
        order = feasible[np.argsort(t[feasible], kind="stable")]
        best = set(order[:polish_per_branch].tolist())
        for i in order:
            if i in best or basin[np.searchsorted(feasible, i)]:
                candidates.append((float(t[i]), int(i), b))
    candidates.sort(key=lambda c: c[0])
    starts: list[tuple[float, int, str]] = []
    per_branch = dict.fromkeys(names, 0)
    for t, i, b in candidates:
        if any(j == i and abs(t - u) <= 1e-9 * t for u, j, _ in starts):
            continue
        if len(starts) < MAX_POLISHES or per_branch[b] < polish_per_branch:
            starts.append((t, i, b))
            per_branch[b] += 1
    return starts


def _global(prob: _Problem, seed: int, n_seeds: int, polish_per_branch: int, max_iterations: int):
    """Sobol seeds over the bounds on every branch, then minimax from the best of each branch."""
    if not (np.all(np.isfinite(prob.lo)) and np.all(np.isfinite(prob.hi))):
        missing = [
            d
            for d, lo, hi in zip(prob.task.free, prob.lo, prob.hi, strict=True)
            if not (np.isfinite(lo) and np.isfinite(hi))
        ]
        raise TaskError(f"method global needs base.bounds for every free DOF; add bounds for {', '.join(missing)}")
    branches = prob.task.robot.branch_names if prob.task.branch == "auto" else (prob.task.branch,)
    k = prob.free.size
    pts = qmc.Sobol(d=k, scramble=True, seed=seed).random(n_seeds)
    seeds = np.vstack([prob.x0[prob.free], prob.lo + pts * (prob.hi - prob.lo)])
    starts = _polish_starts(prob, seeds, branches, polish_per_branch)
    if not starts:
        raise InfeasibleError(
            f"no base pose among {len(seeds)} seeds inside base.bounds reaches every pose within the joint "
            "limits; widen the bounds or move the poses"
        )
    optima: list[tuple[np.ndarray, Evaluation]] = []
    iterations = 0
    history, times = [], []
    # two rounds: a short polish of every start, then a full one of the best few
    short = []
    for _, i, b in sorted(starts, key=lambda s: s[0]):
        out = _minimax(prob, seeds[i], b, SHORT_POLISH_ITERATIONS)
        if out is not None:
            iterations += out[2]
            short.append((out[1].time, out[0], b))
    short.sort(key=lambda s: s[0])
    for _, z_short, b in short[:FULL_POLISHES]:
        out = _minimax(prob, z_short, b, max_iterations, STALL_ITERATIONS_FULL_POLISH)
        if out is None:
            continue
        z, ev, it, h, t, _ = out
        iterations += it
        if not any(e.branch == ev.branch and np.linalg.norm(zz - z) < 1e-3 for zz, e in optima):
            optima.append((z, ev))
        if not history or ev.time < times[-1]:
            history, times = h, t
    if not optima:
        raise InfeasibleError("no polished seed satisfies the constraints; relax the singularity margin or bounds")
    optima.sort(key=lambda o: o[1].time)
    z, ev = optima[0]
    return z, ev, iterations, history, times, f"{len(optima)} local optima from {len(starts)} polished seeds", optima


def optimize(
    task: Task,
    method: str = "minimax",
    *,
    base: pin.SE3 | None = None,
    seed: int = 0,
    min_manipulability: float | None = None,
    alpha: float = 1e4,
    dof_alpha_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3),
    n_seeds: int = 256,
    polish_per_branch: int = 2,
    max_iterations: int | None = None,
) -> OptimizationResult:
    """Find the base pose that minimizes the task time.

    Args:
        task: the task; ``task.free`` and ``task.bounds`` say which base DOFs move and how far.
        method: ``"minimax"`` (local, default), ``"paper"`` (eq. 7) or ``"global"``.
        base: initial base pose; None for ``task.base``.
        seed: seed of the global method's Sobol sequence.
        min_manipulability: singularity margin, the least Yoshikawa manipulability
            ``sqrt(det(J J^T))`` of the task Jacobian allowed at any pose
            (planar arm: ``l1 l2 |sin q2|`` [m^2]); None for no margin.
        alpha: the paper's initial step (eq. 7) in mm^2/s (a gradient in s/mm times alpha is mm).
        dof_alpha_scale: per-DOF factors on alpha for x y z w p r (small for
            orientation, so that it stays nearly fixed, as in the paper).
        n_seeds: global: number of Sobol seeds.
        polish_per_branch: global: seeds polished per IK branch.
        max_iterations: iteration cap of the local methods; None for 1000 accepted
            steps (paper) or 200 SLSQP iterations (minimax and each global polish).

    Raises:
        InfeasibleError: no base inside the bounds reaches every pose (global),
            or the initial base cannot (paper, minimax).
        TaskError: unknown method, empty ``free``, missing bounds for global.
    """
    # SLSQP's LAPACK calls round differently with 1 and 2 BLAS threads (its iterates, and so the
    # base found, then differ in their last bits, and a degenerate optimum moves): every optimizer
    # runs on one BLAS thread, so that a laptop, a CI runner and a Dask worker give the same bits
    with single_blas_thread():
        return _optimize(
            task,
            method,
            base,
            seed,
            min_manipulability,
            alpha,
            dof_alpha_scale,
            n_seeds,
            polish_per_branch,
            max_iterations,
        )


def _optimize(
    task, method, base, seed, min_manipulability, alpha, dof_alpha_scale, n_seeds, polish_per_branch, max_iterations
) -> OptimizationResult:
    """:func:`optimize` (the same arguments, in order) on one BLAS thread."""
    if method not in METHODS:
        raise TaskError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise TaskError(f"seed must be a non-negative integer, got {seed!r}")
    if min_manipulability is not None and not (np.isfinite(min_manipulability) and min_manipulability > 0):
        raise TaskError(f"min_manipulability must be a positive number, got {min_manipulability}")
    t_start = _time.perf_counter()
    x0 = vector_from_pose(task.base if base is None else base)
    prob = _Problem(task, x0, min_manipulability)
    z0 = x0[prob.free]
    initial = prob.evaluate(z0, task.branch, gradient=True) if task.branch != "auto" else None
    if task.branch == "auto":
        initial = prob.evaluate(z0, "auto", gradient=True)
    if initial is None and method != "global":
        raise InfeasibleError(
            "the initial base does not reach every pose within the joint limits; "
            "move base.initial or use --method global"
        )
    initial_ok = _respects_margin(prob, initial)
    if method == "paper" and not initial_ok:
        raise InfeasibleError(
            "the initial base violates the singularity margin, and the paper's descent only takes feasible "
            "steps; use --method minimax or global"
        )
    optima = None
    if max_iterations is None:
        max_iterations = 1000 if method == "paper" else 200
    if method == "paper":
        out = _paper(prob, initial.branch, alpha, np.asarray(dof_alpha_scale, float), max_iterations)
    elif method == "minimax":
        out = _minimax(prob, z0, initial.branch, max_iterations)
        if out is None:
            raise InfeasibleError("no iterate from the initial base keeps the singularity margin; try --method global")
    else:
        *out, optima = _global(prob, seed, n_seeds, polish_per_branch, max_iterations)
    z, ev, iterations, history, times, message = out
    if initial_ok and ev.time > initial.time:
        z, ev, message = z0, initial, message + "; no improvement on the initial base"
    local = tuple(e for _, e in optima) if optima else (ev,)
    return OptimizationResult(
        method=method,
        initial=initial,
        optimal=ev,
        base=pose_from_vector(prob.full(z)),
        improvement_pct=_improvement_pct(initial, ev),
        branch=ev.branch,
        iterations=iterations,
        evaluations=prob.evaluator.evaluations,
        gradient_evaluations=prob.evaluator.gradient_evaluations,
        wall_time_s=_time.perf_counter() - t_start,
        history=np.array([prob.full(h) for h in history]),
        history_times=np.array(times),
        local_optima=local,
        message=message,
        task=task,
    )
