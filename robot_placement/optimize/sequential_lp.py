"""Minimax for many moves: a sequential linear programme with a trust region, sparse in the moves.

The problem is :func:`.minimax.minimax`'s (the epigraph form of the task time on one smooth piece
at a time, the same constraint groups, pieces and rounds); only the solver differs. SLSQP's
subproblem is dense in the ``k + n_moves`` variables (its cost per iteration grows with the cube of
the moves: 100 moves take seconds, 1000 do not finish in a minute). Here every iteration solves the
linearized epigraph within a trust region (the programme of :func:`.minimax._descent_step`)

    minimize  sum_j ds_j   over (dz, ds)
    s.t.      c + J (dz, ds) >= min(c, 0),   lo <= z + dz <= hi,   |dz_i| <= delta span_i,

at ``(z, s(z))`` (a limit or guard row violated within ``FEASIBLE_TOL`` is asked back to half of it),
s the scaled move times (the epigraph is tight there), and takes the step when
the piece's time drops by at least ``ACCEPT`` of the programme's prediction, keeping the joint
limits and the guard (a second-order correction first when a limit row was met by curvature);
the trust region grows on good steps and shrinks by 4 on bad ones. Each move's rows read the
base and its own ``s_j`` only (:class:`.constraints.SparseRows`), so the programme has
``O(n_moves)`` non-zeros and HiGHS solves it in time linear in the moves; before that, rows that
cannot bind anywhere in the trust region are dropped (exactly: a row whose largest requirement
on ``ds_j`` over the box is below another row's least), and a move left with one row is
substituted into the objective (``ds_j`` is then an affine function of dz). Near the optimum
nearly every move has one limiting joint, so the programme shrinks to the few moves whose
limiting joint is about to change. The iteration stops where the programme predicts a decrease
of less than ``DESCENT_TOL`` of t0 (a stationary point of the piece: the KKT conditions of the
epigraph form hold to that tolerance), where the trust region is below ``TRUST_MIN`` of the
span, or at the iteration budget.

The piece is :class:`.pieces.Continuation` evaluated for every pose at once
(:class:`BatchedContinuation`: one vectorized choice of the continued solutions and
:func:`joint_sensitivities`, eq. 12 of every pose from the batched Jacobians of
:meth:`robot_placement.kinematics.Chain.jacobians`); a redundant or damped-IK arm keeps the
per-pose continuation.

:func:`.local.local_minimax` hands a task of ``SPARSE_MOVES`` moves or more to :func:`sequential_lp`
(measured in benchmarks/bench_scale.py); shipped tasks have at most 4 moves and keep SLSQP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_array

from ..evaluation import MIXED, targets_in_base
from ..ik import manipulability_of_frames
from ..poses import base_twist_jacobian
from ..sensitivity import SINGULAR_RATIO
from .constraints import ManipulabilityMargin, SparseRows, TimeEpigraph, stack_sparse
from .pieces import DESCENT_TOL, MAX_ROUNDS, STALL_ITERATIONS, TIME_UNIT, Continuation, epigraph_of
from .problem import Problem, respects_margin
from .progress import IterationProgress

TRUST_START = 0.1  # first trust region, a fraction of each free DOF's span (its bounds; 1 m or 1 rad unbounded)
TRUST_MAX = 0.5
TRUST_MIN = 1e-9
ACCEPT = 0.1  # a step is taken when the piece's time drops by this fraction of the predicted decrease
GOOD = 0.75  # above this fraction (and on the trust region's edge) the trust region doubles
NEAR_GUARD = 2.0  # manipulability rows for the poses below this factor of the guard (each row costs nv calls)
FEASIBLE_TOL = 1e-9  # a limit or guard row may be violated by this much (minimax's _feasible)
SECOND_ORDER_PASSES = 3  # corrections of a step that met a limit or the guard by curvature, at most
LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def joint_sensitivities(robot, u: np.ndarray, p_in_base: np.ndarray, x_b: np.ndarray):
    """:func:`robot_placement.sensitivity.joint_sensitivity` of N poses at once, and their manipulability.

    ``dq_c/dx_b = -C pinv(S J) S [[I, -[p]x], [0, I]] B(x_b)`` (eq. 10-14, see :mod:`..sensitivity`)
    with J the base-aligned tip Jacobians of all poses from one batched forward kinematics; a
    square J solved where the pose is not singular (manipulability at least ``SINGULAR_RATIO`` of
    the arm's reference), the pseudo-inverse elsewhere.

    Args:
        u: URDF joint values [rad], shape (N, nv).
        p_in_base: tip positions in the base frame [m], shape (N, 3).
        x_b: base pose (x, y, z, w, p, r) [m, rad], shape (6,).

    Returns:
        (d q_c / d x_b, shape (N, nv, 6) [rad/m, rad/rad]; Yoshikawa's manipulability, shape (N,)).
    """
    chain = robot.chain
    J = chain.jacobians(chain.frames(u))[:, robot.space.rows]  # (N, m, nv)
    n = len(u)
    A = np.zeros((n, 6, 6))
    A[:, np.arange(6), np.arange(6)] = 1.0
    px, py, pz = p_in_base[:, 0], p_in_base[:, 1], p_in_base[:, 2]
    A[:, 0, 4], A[:, 0, 5] = pz, -py  # -[p]x
    A[:, 1, 3], A[:, 1, 5] = -pz, px
    A[:, 2, 3], A[:, 2, 4] = py, -px
    rhs = (A @ base_twist_jacobian(x_b))[:, robot.space.rows]  # (N, m, 6)
    square = J.shape[1] == J.shape[2]
    w = np.abs(np.linalg.det(J)) if square else np.sqrt(np.maximum(np.linalg.det(J @ np.swapaxes(J, 1, 2)), 0.0))
    regular = (w >= SINGULAR_RATIO * robot.reference_manipulability) if square else np.zeros(n, dtype=bool)
    du = np.empty((n, robot.nv, 6))
    if regular.any():
        du[regular] = -np.linalg.solve(J[regular], rhs[regular])
    if not regular.all():
        du[~regular] = -np.linalg.pinv(J[~regular]) @ rhs[~regular]
    return np.einsum("ij,njk->nik", robot.C, du), w


@dataclass(frozen=True)
class BatchedPiece:
    """:class:`.pieces.Piece` with every pose's manipulability.

    Attributes:
        time: task time of these configurations [s].
        q: URDF joint values at each pose [rad], shape (N, nv).
        q_controller: controller angles at each pose [rad], shape (N, nv).
        joint_jacobians: d q_c / d x_b at each pose (eq. 12), shape (N, nv, 6).
        manipulability: Yoshikawa's manipulability at each pose, shape (N,).
        base_vector: the base (x, y, z, w, p, r) [m, rad], shape (6,) (the clearance rows read it).
    """

    time: float
    q: np.ndarray
    q_controller: np.ndarray
    joint_jacobians: np.ndarray
    manipulability: np.ndarray
    base_vector: np.ndarray | None = None


class BatchedContinuation(Continuation):
    """:class:`.pieces.Continuation` with every pose continued at once (a closed-form IK of a non-redundant arm).

    The same piece: each pose keeps its reference's branch label and takes, of that label's
    solutions, the 2-pi wraps nearest the reference configuration, the first of equal distances
    (max over the joints) in slot order; the Jacobians are :func:`joint_sensitivities`. A
    redundant or damped-IK arm is evaluated by the per-pose continuation.
    """

    def __init__(self, prob: Problem, ref):
        super().__init__(prob, ref)
        self.batched = not self.redundant and prob.evaluator.solver.name != "damped"
        task = prob.task
        self.starts = np.array([i for i, _ in task.moves])
        self.ends = np.array([j for _, j in task.moves])

    def evaluate(self, z: np.ndarray) -> BatchedPiece | None:
        """The piece at free coordinates z; None where a pose has no solution on its branch."""
        zb = np.asarray(z, float).tobytes()
        if zb in self._cache:
            return self._cache[zb]
        if not self.batched:
            piece = super().evaluate(z)
            out = None if piece is None else _batched(self.robot, piece)
            return self._store(zb, out)
        prob, robot, task = self.prob, self.robot, self.prob.task
        prob.evaluator.evaluations += 1  # an IK of every pose, with the Jacobians
        prob.evaluator.gradient_evaluations += 1
        x = prob.full(z)
        R, p = targets_in_base(task, x[None])
        sols = prob.evaluator.solver.solve_many(R[0], p[0])
        match = sols.valid & (sols.branch == self.labels[:, None])  # (N, slots)
        if not match.any(axis=1).all():
            return self._store(zb, None)
        ref = self.ref[:, None, :]
        k = np.round(np.divide(ref - sols.u, self.turn, out=np.zeros_like(sols.u), where=self.turn > 0))
        near = sols.u + k * self.turn
        dist = np.where(match, np.max(np.abs(near - ref), axis=2), np.inf)
        q = near[np.arange(len(near)), np.argmin(dist, axis=1)]
        q_c = robot.to_controller(q)
        S, w = joint_sensitivities(robot, q, p[0], x)
        time = float(np.sum(task.time_model.move_times(q_c[self.ends] - q_c[self.starts])))
        return self._store(zb, BatchedPiece(time, q, q_c, S, w, x))


def _batched(robot, ev) -> BatchedPiece:
    """A piece or an evaluation (with its Jacobians) as a :class:`BatchedPiece`."""
    w = manipulability_of(robot, ev.q)
    return BatchedPiece(ev.time, ev.q, ev.q_controller, ev.joint_jacobians, w, getattr(ev, "base_vector", None))


def manipulability_of(robot, q: np.ndarray) -> np.ndarray:
    """Yoshikawa's manipulability of configurations q [rad], shape (N, nv) -> (N,), from batched frames."""
    return manipulability_of_frames(robot, robot.chain.frames(q))


@dataclass(frozen=True)
class _Step:
    """One trust-region programme's answer.

    Attributes:
        dz: the step of the free base DOFs [m, rad], shape (k,).
        decrease: the programme's predicted decrease of sum_j s_j (scaled times) from dz = 0, >= 0.
        rows: rows kept in the programme (after dropping those that cannot bind), for the record.
    """

    dz: np.ndarray
    decrease: float
    rows: int


def trust_region_step(
    time_rows: SparseRows, plain: SparseRows, s: np.ndarray, dlo: np.ndarray, dhi: np.ndarray, extra=None
):
    """The linearized epigraph within the box ``dlo <= dz <= dhi`` (see the module docstring), or None.

    Args:
        time_rows: the epigraph rows (each reads one move's s_j, with a positive coefficient).
        plain: rows that read z only (joint limits, the guard).
        s: the scaled move times at the current point, shape (n_moves,).
        dlo, dhi: the box of the step [m, rad], shape (k,), dlo <= 0 <= dhi.
        extra: a margin each plain row must keep beyond ``min(c, 0)`` (the second-order correction), or None.

    Returns:
        a :class:`_Step`, or None when HiGHS finds no solution (the box keeps no row: infeasible).
    """
    k = dlo.size
    nm = s.size
    # each time row as a requirement on its move's step: ds_j >= a + g . dz
    Js = time_rows.Js
    if np.any(Js <= 0):
        raise ValueError("an epigraph row has a non-positive slope in its move time")
    a = -np.maximum(time_rows.c, 0.0) / Js
    g = -time_rows.Jz / Js[:, None]
    req_lo = a + np.sum(np.minimum(g * dlo, g * dhi), axis=1)
    req_hi = a + np.sum(np.maximum(g * dlo, g * dhi), axis=1)
    move = time_rows.move
    at_zero = np.full(nm, -np.inf)  # the model at dz = 0 (below sum_j s_j by the slack s(z) keeps)
    np.maximum.at(at_zero, move, a)
    model_zero = float(np.sum(np.maximum(at_zero, -s)))
    floor = np.full(nm, -np.inf)  # the least requirement each move has anywhere in the box
    np.maximum.at(floor, move, req_lo)
    floor = np.maximum(floor, -s)  # s + ds >= 0
    alive = req_hi >= floor[move] - 1e-15 * np.abs(floor[move])
    a, g, move = a[alive], g[alive], move[alive]
    count = np.bincount(move, minlength=nm)
    least = np.full(nm, np.inf)
    np.minimum.at(least, move, req_lo[alive])
    # a move with one row that never asks for ds_j below -s_j: ds_j = a + g . dz, substituted
    single = (count == 1) & (least >= -s)
    sub = single[move]
    c_z = np.sum(g[sub], axis=0) if sub.any() else np.zeros(k)
    constant = float(np.sum(a[sub]))
    free_moves = np.nonzero(~single & (count > 0))[0]
    col = np.full(nm, -1)
    col[free_moves] = k + np.arange(free_moves.size)
    keep = ~sub
    a_t, g_t, m_t = a[keep], g[keep], move[keep]
    # plain rows: c + Jz dz >= target + extra, kept where the box can violate them; the target is 0 for a kept
    # row, half the tolerance for a row violated within it (so that the steps along an active limit do not
    # end a rounding beyond the tolerance, one after the other), and min(c, 0) for a row violated beyond it
    # (a start off the guard: not made worse)
    c = plain.c
    target = np.where(c < -10 * FEASIBLE_TOL, c, np.maximum(np.minimum(c, 0.0), -0.5 * FEASIBLE_TOL))
    c_p = c - target - (0.0 if extra is None else extra)
    reach = c_p + np.sum(np.minimum(plain.Jz * dlo, plain.Jz * dhi), axis=1)
    live = reach < 0.0
    Jp, cp = plain.Jz[live], c_p[live]
    n_var = k + free_moves.size
    n_t, n_p = a_t.size, cp.size
    # A_ub x <= b_ub: g . dz - ds_j <= -a (time), -Jz dz <= max(c, 0) (plain)
    rows_t = np.repeat(np.arange(n_t), k + 1)
    cols_t = np.column_stack([np.tile(np.arange(k), (n_t, 1)), col[m_t][:, None]]).ravel()
    vals_t = np.column_stack([g_t, -np.ones(n_t)]).ravel()
    rows_p = n_t + np.repeat(np.arange(n_p), k)
    cols_p = np.tile(np.arange(k), n_p)
    A = csr_array(
        (np.concatenate([vals_t, -Jp.ravel()]), (np.concatenate([rows_t, rows_p]), np.concatenate([cols_t, cols_p]))),
        shape=(n_t + n_p, n_var),
    )
    objective = np.concatenate([c_z, np.ones(free_moves.size)])
    ds_bounds = np.column_stack([-s[free_moves], np.full(free_moves.size, np.inf)])
    bounds = np.concatenate([np.column_stack([dlo, dhi]), ds_bounds])
    lp = linprog(
        objective,
        A_ub=A if n_t + n_p else None,
        b_ub=np.concatenate([-a_t, cp]) if n_t + n_p else None,
        bounds=bounds,
        method="highs",
        options=LP_OPTIONS,
    )
    if lp.status != 0:
        return None
    return _Step(lp.x[:k].copy(), max(0.0, model_zero - (lp.fun + constant)), n_t + n_p)


class _Rows:
    """The constraint groups of one run, split into the epigraph and the rest (cached state of one run)."""

    def __init__(self, groups: list, k: int, margin: float):
        self.time = next(g for g in groups if isinstance(g, TimeEpigraph))
        self.manip = next((g for g in groups if isinstance(g, ManipulabilityMargin)), None)
        self.limits = [g for g in groups if g is not self.time and g is not self.manip]
        self.k, self.margin = k, margin

    def near_guard(self, piece) -> np.ndarray:
        """The poses whose manipulability is below ``NEAR_GUARD`` times the guard."""
        if self.manip is None:
            return np.zeros(0, dtype=int)
        return np.nonzero(piece.manipulability < NEAR_GUARD * self.margin)[0]

    def plain(self, piece, s: np.ndarray, poses: np.ndarray) -> SparseRows:
        """The limit rows, and the guard rows of ``poses``."""
        parts = [stack_sparse(self.limits, piece, s, self.k)] if self.limits else []
        if self.manip is not None and poses.size:
            parts.append(self.manip.sparse_rows(piece, s, poses))
        if not parts:
            return SparseRows(np.zeros(0), np.zeros((0, self.k)), np.zeros(0, dtype=int), np.zeros(0))
        return SparseRows(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("c", "Jz", "move", "Js")))

    def values(self, piece, s: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """The values of :meth:`plain`'s rows (the guard's from the piece's manipulability, no derivative)."""
        parts = [stack_sparse(self.limits, piece, s, self.k).c] if self.limits else []
        if self.manip is not None and poses.size:
            parts.append(piece.manipulability[poses] - self.margin)
        return np.concatenate(parts) if parts else np.zeros(0)

    def below_guard(self, piece) -> np.ndarray:
        """The poses whose manipulability is below the guard (by more than ``FEASIBLE_TOL``)."""
        if self.manip is None:
            return np.zeros(0, dtype=int)
        return np.nonzero(piece.manipulability - self.margin < -FEASIBLE_TOL)[0]

    def feasible(self, piece, s: np.ndarray) -> bool:
        """Every limit row and every pose's guard kept to ``FEASIBLE_TOL``."""
        c = self.values(piece, s, np.zeros(0, dtype=int))
        ok = bool(np.all(c >= -FEASIBLE_TOL))
        return ok and (self.manip is None or bool(np.all(piece.manipulability - self.margin >= -FEASIBLE_TOL)))


def sequential_lp(prob: Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int = STALL_ITERATIONS):
    """Minimax by the trust-region sequential LP (see the module docstring), returning as :func:`.minimax.minimax`.

    Long on purpose: the rounds and the trust-region loop share one state (the piece, the history,
    the iteration budget), as in :func:`.minimax.minimax`.

    Args:
        prob: the problem.
        z0: the start, free coordinates [m, rad], shape (k,).
        branch: the start's branch (``mixed`` for a mixed task).
        max_iterations: programmes solved, at most (each one IK of every pose), over all rounds.
        stall: stop once this many accepted steps changed the piece's time by less than 1e-7 of t0.

    Returns:
        (z, evaluation with gradient, iterations, history of z, history of times [s], message), or
        None when no point visited keeps the guard or the margin. The history's times are the
        pieces' (the true time is at most that: the evaluator's selection is the fastest).
    """
    ep = epigraph_of(prob, z0, branch)
    if ep is None:
        return None
    if ep.idle:
        return ep.idle_result(z0)
    task, robot, t0 = prob.task, prob.task.robot, ep.t0
    k, nm = prob.free.size, len(task.moves)
    per_s = TIME_UNIT * (t0 - nm * task.time_model.move_overhead_s)  # seconds of task time per unit of sum(s)
    rows = _Rows(ep.groups, k, prob.guard)
    use_pieces = ep.use_pieces
    span = np.where(np.isfinite(prob.hi - prob.lo), prob.hi - prob.lo, 1.0)
    scaled_times = ep.scaled_times

    history, times, on = [z0.copy()], [t0], [branch]
    bar = IterationProgress(max_iterations, f"minimax (sequential LP), {nm} moves")
    z, selection, used, message = z0.copy(), ep.ev0, 0, "iteration limit reached"
    for _ in range(MAX_ROUNDS if use_pieces else 1):
        if use_pieces:
            evaluate = BatchedContinuation(prob, selection).evaluate
        else:

            def evaluate(zz, b=branch):
                ev = prob.evaluate(zz, b, gradient=True)
                return None if ev is None else _batched(robot, ev)

        piece = evaluate(z)
        if piece is None:
            break
        s = scaled_times(piece)
        delta, forced = TRUST_START, np.zeros(0, dtype=int)
        round_times = [piece.time]
        while used < max_iterations:
            poses = np.union1d(rows.near_guard(piece), forced)
            time_rows = rows.time.sparse_rows(piece, s)
            plain = rows.plain(piece, s, poses)
            dlo = np.maximum(prob.lo - z, -delta * span)
            dhi = np.minimum(prob.hi - z, delta * span)
            step = trust_region_step(time_rows, plain, s, dlo, dhi)
            used += 1
            bar.step()
            if step is None or step.decrease * per_s <= DESCENT_TOL * t0:
                message = f"converged: no descent of the piece by more than {DESCENT_TOL:g} of the initial time"
                break
            z_new = np.clip(z + step.dz, prob.lo, prob.hi)
            new = evaluate(z_new)
            for _ in range(SECOND_ORDER_PASSES):
                if new is None or rows.feasible(new, scaled_times(new)):
                    break
                # a limit or the guard met by the rows' curvature: the step again, each row asked for what its
                # linearization overestimated at the last trial (a second-order correction); a pose that broke
                # the guard without a row of its own gets one from now on
                forced = np.union1d(forced, rows.below_guard(new))
                miss = plain.c + plain.Jz @ (z_new - z) - rows.values(new, scaled_times(new), poses)
                corrected = trust_region_step(time_rows, plain, s, dlo, dhi, np.maximum(miss, 0.0))
                if corrected is None:
                    new = None
                    break
                z_new = np.clip(z + corrected.dz, prob.lo, prob.hi)
                new = evaluate(z_new)
            if new is not None and not rows.feasible(new, scaled_times(new)):
                new = None
            ratio = (piece.time - new.time) / (step.decrease * per_s) if new is not None else -np.inf
            if ratio < ACCEPT:
                delta /= 4.0
                if delta < TRUST_MIN:
                    message = f"converged: the trust region fell below {TRUST_MIN:g} of the bounds' span"
                    break
                continue
            edge = np.any(np.abs(z_new - z) >= 0.999 * delta * span)
            z, piece, s = z_new, new, scaled_times(new)
            history.append(z.copy())
            times.append(piece.time)
            on.append(branch)
            round_times.append(piece.time)
            if ratio >= GOOD and edge:
                delta = min(2.0 * delta, TRUST_MAX)
            if len(round_times) > stall and max(round_times[-stall - 1 :]) - min(round_times[-stall - 1 :]) < 1e-7 * t0:
                message = f"converged: {stall} steps changed the time by less than 1e-7 of the initial {t0:.6g} s"
                break
        ev_true = prob.evaluate(z, ep.reselect, gradient=True)
        if not use_pieces or ev_true is None or not ev_true.time < piece.time * (1 - 1e-12):
            break
        selection = ev_true  # a faster selection there: its piece next, on its branch
        if branch != MIXED:
            branch = ev_true.branch
        history.append(z.copy())  # the same base on its new selection (so the last entry is the current state)
        times.append(ev_true.time)
        on.append(branch)
        if used >= max_iterations:
            break
    bar.close()
    best = _last_feasible(prob, history, on)
    if best is None:
        return None
    z, ev = best
    return z, ev, used, history, times, message


def _last_feasible(prob: Problem, history: list, on: list):
    """The last point visited whose true evaluation keeps the guard (else the margin alone), with its gradient.

    The accepted steps lower the piece's time and a new round starts from a faster selection, so
    the last point is the best; an earlier one is taken only when the evaluator's selection there
    breaks the guard (it may choose another, faster selection than the piece's).
    """
    for level in (prob.guard, None):
        for z, b in zip(reversed(history), reversed(on), strict=True):
            ev = prob.evaluate(z, b, gradient=True)
            if respects_margin(prob, ev, level):
                return z, ev
    return None
