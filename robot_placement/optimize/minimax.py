"""Minimax: the epigraph form of the task time solved by SLSQP, one smooth piece at a time (see :mod:`..optimize`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog, minimize

from ..evaluation import MIXED, Evaluation, targets_in_base
from ..evaluation.redundancy import can_continue, continue_polish, families_of
from ..sensitivity import joint_sensitivity
from .constraints import Layout, groups_of, stack
from .problem import Problem, respects_margin
from .progress import IterationProgress

STALL_ITERATIONS = 5
# minimax measures its time variables in units of TIME_UNIT x the initial time, which makes it
# scale-free. SLSQP's path depends on the unit (its first steps are relative to it); over random
# starts in the shipped tasks' bounds 0.7 did best (within 1 % of the optimum: S-800 38 of 44
# feasible starts, planar 26 of 33, where the former fixed 1 s unit got 31 and 21).
TIME_UNIT = 0.7
MAX_ROUNDS = 6  # minimax: pieces optimized one after the other (a new selection at the end of each)
DESCENT_TRUST = 1e-2  # minimax's stationarity check: first trust region, a fraction of the bounds' span
MAX_TURNS = 3  # minimax's pieces: whole turns tried per joint when centring a selection in the limits
LAZY_BEST = 4  # minimax on a redundant arm: iterates of least piece time evaluated fully at the end
DESCENT_TOL = 1e-8  # minimax's stationarity check: a decrease of less than this fraction of t0 is none
DESCENT_STEPS = 50  # minimax: descent steps in a row before SLSQP starts again


@dataclass(frozen=True)
class _Piece:
    """The task on one smooth piece at one base: each pose's solution continued from a reference.

    Attributes:
        time: task time of these configurations [s] (eq. 1-2 summed over the moves).
        q: URDF joint values at each pose [rad], shape (N, nv).
        q_controller: controller angles at each pose [rad], shape (N, nv).
        joint_jacobians: d q_c / d x_b at each pose (eq. 12), shape (N, nv, 6).
        base_vector: the base (x, y, z, w, p, r) [m, rad], shape (6,) (the clearance rows read it).
    """

    time: float
    q: np.ndarray
    q_controller: np.ndarray
    joint_jacobians: np.ndarray
    base_vector: np.ndarray | None = None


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

    def __init__(self, prob: Problem, ref: Evaluation):
        robot = prob.task.robot
        self.prob, self.robot = prob, robot
        self.labels = np.asarray(robot.branch_index(ref.q)).reshape(-1)
        self.turn = np.where(robot.revolute, 2.0 * np.pi, 0.0)
        self.ref = self._centred(ref.q)
        self._cache: dict[bytes, _Piece | None] = {}
        # a redundant (SRS) arm: each pose keeps its family, its arm angle polished from the reference's
        self.redundant = getattr(prob.evaluator.solver, "redundant", False)
        if self.redundant:
            R, p = targets_in_base(prob.task, ref.base_vector[None])
            self.psi, self.fam = families_of(prob.evaluator.solver, R[0], p[0], ref.q)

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
        if self.redundant:
            return self._store(zb, self._redundant(R[0], p[0], x))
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
            out = _Piece(float(time), q, q_c, S, x)
        return self._store(zb, out)

    def _store(self, zb: bytes, out: _Piece | None) -> _Piece | None:
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[zb] = out
        return out

    def _redundant(self, R: np.ndarray, p: np.ndarray, x: np.ndarray) -> _Piece | None:
        """The piece of a redundant arm at targets R, p (base pose x): every pose on its family, the arm angles
        polished from the reference's (:func:`robot_placement.evaluation.redundancy.continue_polish`), the wraps
        nearest the reference; the Jacobians are eq. 12's pseudo-inverse completion, exact for the time where F is
        stationary in the arm angles (the envelope theorem)."""
        robot, task = self.robot, self.prob.task
        out = continue_polish(self.prob.evaluator, R, p, self.psi, self.fam)
        if out is None:
            return None
        q = self._nearest(out[0], self.ref)
        q_c = robot.to_controller(q)
        S = np.array([joint_sensitivity(robot, q[k], pin.SE3(R[k], p[k]), x) for k in range(len(q))])
        time = sum(task.time_model.move_time(q_c[j] - q_c[i])[0] for i, j in task.moves)
        return _Piece(float(time), q, q_c, S, x)


def minimax(prob: Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int = STALL_ITERATIONS):
    """SLSQP on the epigraph form (see the module docstring), piece by piece; ``stall``: the stall stop.

    Long on purpose: the rounds, SLSQP's closures and the stationarity check share one state (the piece, the
    history, the iteration budget); the constraint rows are :mod:`.constraints`' objects and the end is
    :func:`_best_visited`.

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
    if prob.task.visit_order is not None:  # order: free: rounds of this polish, each for one fixed order
        from .order import minimax_orders

        return minimax_orders(prob, z0, branch, max_iterations, stall)
    from .sequential_lp import SPARSE_MOVES, sequential_lp  # it builds on this module's pieces

    if len(prob.task.moves) >= SPARSE_MOVES:  # SLSQP's subproblem is dense in the moves: the sparse one
        return sequential_lp(prob, z0, branch, max_iterations, stall)
    task, robot = prob.task, prob.task.robot
    reselect = "auto" if task.branch == "auto" else branch  # the choice made again after each piece
    ev0 = prob.evaluate(z0, branch, gradient=True)
    if ev0 is None:
        return None
    t0 = ev0.time
    k = prob.free.size
    moves = task.moves
    nm, n = len(moves), len(task.poses)
    starts = np.array([i for i, _ in moves])
    ends = np.array([j for _, j in moves])
    unit_model = task.time_model.normalized()  # paper: accelerations a / max(a), exactly 1 for equal ones
    dq0 = np.abs(ev0.q_controller[ends] - ev0.q_controller[starts])  # (nm, nv) [rad]
    theta = np.max(unit_model.joint_times(dq0), axis=1)  # move times x sqrt(max a) [sqrt(rad)]
    if not t0 > 0.0 or not np.sum(theta) > 0.0:  # every move takes 0 s (identical poses), at every base
        return z0.copy(), ev0, 0, [z0.copy()], [t0], "the task takes 0 s (its poses are identical): nothing to optimize"
    theta_u = TIME_UNIT * float(np.sum(theta))  # u sqrt(max a), u = TIME_UNIT t0: tau_j = u s_j
    layout = Layout(prob.free, starts, ends, n)
    groups = groups_of(layout, robot, unit_model, theta_u, prob.guard, prob.evaluator.cell)
    n_time = groups[0].size  # the time rows come first (TimeEpigraph)
    n_con = sum(g.size for g in groups)
    # pieces need every solution at a base (a closed form, or one per branch for a non-redundant arm);
    # a redundant arm's IK has a continuum of solutions: on the SRS closed form a piece keeps each pose's
    # family and polishes its arm angle (compiled time models), else the arm is optimized on the evaluator's choice
    lazy = robot.nv > robot.task_dim and can_continue(task, prob.evaluator.solver)
    use_pieces = robot.nv <= robot.task_dim or lazy

    def make_constraints(evaluate):
        last = {"J": None}

        def constraints(zz):
            z, s = zz[:k], zz[k:]
            ev = evaluate(z)
            if ev is None:  # unreachable trial point: violated, the line search backs off
                J = last["J"] if last["J"] is not None else np.zeros((n_con, k + nm))
                return -np.ones(n_con), J
            rows = stack(groups, ev, s)
            last["J"] = rows.J
            return rows.c, rows.J

        return constraints

    def scaled_times(ev) -> np.ndarray:
        """The move times of ev as the variables s (feasible for the time constraints)."""
        dq = np.abs(ev.q_controller[ends] - ev.q_controller[starts])
        return np.max(unit_model.joint_times(dq), axis=1) / theta_u * (1 + 1e-9) + 1e-9

    history = [z0.copy()]
    times = [ev0.time]
    on = [branch]  # the branch of each history entry
    bar = IterationProgress(max_iterations, f"minimax, {nm} moves")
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
        round_points: list[np.ndarray] = []  # the iterates of round_times (the piece's own points)

        def callback(zz, *args, evaluate=evaluate, round_times=round_times, round_points=round_points, branch=branch):
            nonlocal used
            used += 1
            bar.step()
            own = evaluate(zz[:k])
            # a redundant arm's iterates are kept at their piece's time (a full evaluation each would cost
            # the whole arm-angle search; the best few are evaluated fully at the end)
            ev = own if lazy else prob.evaluate(zz[:k], branch)
            if ev is not None:
                history.append(zz[:k].copy())
                times.append(ev.time)
                on.append(branch)
            if own is not None:
                round_times.append(own.time)
                round_points.append(zz[:k].copy())
            # SLSQP may crawl where the guard keeps the arm off a singularity: stop once the
            # last `stall` iterations all stayed within 1e-7 of the initial time (a band: an
            # iterate above an earlier one that is still descending is not a stall)
            if len(round_times) > stall and max(round_times[-stall - 1 :]) - min(round_times[-stall - 1 :]) < 1e-7 * t0:
                raise StopIteration

        while used < max_iterations:
            start = evaluate(z)
            if start is None:
                break
            n_before = len(round_points)  # this run's iterates follow
            wandered = False  # the run ended above its start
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
                # SLSQP restarted after a descent step (its quasi-Newton matrix reset) can wander and end above
                # its start: then the run's best feasible point of the piece continues, so that the piece's time
                # never rises from one run to the next and the descent steps reach a stationary point
                wandered = evaluate(z_end).time > start.time
                if wandered:
                    z_end = _best_of_run(constraints, evaluate, scaled_times, n_time, z, round_points[n_before:])
                z = z_end
            elif len(round_times) == 0:
                break
            # SLSQP stops where its steps no longer lower its merit function (also on a kink or
            # with its line search exhausted): go on only where the piece has a descent direction
            # after a run that wandered, descent steps follow each other while they find one (each lowers the
            # piece's time): SLSQP restarted there (its quasi-Newton matrix reset) wanders again and spends the
            # iteration budget; after a run that descended, one step and SLSQP again (as before: same numbers)
            for _ in range(DESCENT_STEPS if wandered else 1):
                step = _descent_step(constraints, evaluate, scaled_times, z, prob, n_time, t0)
                if step is None:
                    break
                z = step
                ev = evaluate(z) if lazy else prob.evaluate(z, branch)
                if ev is not None:
                    history.append(z.copy())
                    times.append(ev.time)
                    on.append(branch)
            if step is None:
                break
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
    best = _best_visited(prob, z, ev, history, times, on, lazy)
    if best is None:
        return None
    z, ev = best
    return z, ev, used, history, times, message


def _best_visited(prob: Problem, z: np.ndarray, ev, history: list, times: list, on: list, lazy: bool):
    """The end point, or the best feasible point visited when it is faster or the end is infeasible.

    SLSQP's iterates are not monotone in the task time (its merit function also weighs the
    constraints), and it may end on an infeasible point. Feasible is the problem solved here (the
    guard, which includes the margin); only when no point keeps the guard (a start next to a
    singularity) the margin alone, if one is set. With ``lazy`` (a redundant arm, whose iterates were
    kept at their piece's time) only the ``LAZY_BEST`` of least time are evaluated, at their true time.

    Returns:
        (z, evaluation with its gradient), or None when no visited point is feasible.
    """
    level = prob.guard
    if lazy:  # a redundant arm: the LAZY_BEST iterates of least piece time, at their true time
        best = sorted(range(len(times)), key=lambda i: times[i])[:LAZY_BEST]
        for i in best:
            e = prob.evaluate(history[i], on[i])
            if e is not None:
                times[i] = e.time
    else:
        best = range(len(times))
    feasible = [(times[i], i) for i in best if respects_margin(prob, prob.evaluate(history[i], on[i]), level)]
    if not feasible:
        level = None
        feasible = [(times[i], i) for i in best if respects_margin(prob, prob.evaluate(history[i], on[i]))]
    if ev is None or not respects_margin(prob, ev, level) or (feasible and min(feasible)[0] < ev.time):
        if not feasible:
            return None
        i = min(feasible)[1]
        return history[i], prob.evaluate(history[i], on[i], gradient=True)
    return z, ev


def _best_of_run(constraints, evaluate, scaled_times, n_time: int, z: np.ndarray, points: list) -> np.ndarray:
    """The point of least piece time among an SLSQP run's start z and its iterates that keep the constraints."""
    best, best_time = z, evaluate(z).time
    for zz in points:
        ev = evaluate(zz)
        if ev is not None and ev.time < best_time and _feasible(constraints, zz, scaled_times(ev), n_time):
            best, best_time = zz, ev.time
    return best


def _feasible(constraints, z: np.ndarray, s: np.ndarray, n_time: int, tol: float = 1e-9) -> bool:
    """True when z keeps every constraint except the time rows (joint limits, the guard) to ``tol``."""
    c, _ = constraints(np.concatenate([z, s]))
    return bool(np.all(c[n_time:] >= -tol))


def _descent_step(constraints, evaluate, scaled_times, z: np.ndarray, prob: Problem, n_time: int, t0: float):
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
