"""Minimax for a redundant arm over the base and the arm angles together (7-joint SRS arms, the Panda's q7).

A redundant arm's task time is ``t(x_b) = min over psi of F(psi; x_b)`` (:mod:`..evaluation.redundancy`). The
lazy pieces of :mod:`.pieces` polish psi inside every evaluation of the base (a pattern search per SLSQP call)
and give SLSQP the partials at fixed psi: exact for F by the envelope theorem, but not for its epigraph rows
(each joint's motion moves with the polished psi), so SLSQP's line search backtracks and crawls (the Panda's
shipped task: ~8 polishes per iteration, 50 iterations for the last 0.1 %).

Here the arm angles are variables of the epigraph form beside the free base DOFs: ``v = (z, psi_1..psi_N)``,
every pose on the family f_k of a reference selection, its joints the closed form at (x_b, psi_k). Every row
is then a smooth function of v with its exact Jacobian, from one 7x7 solve per pose: with the task Jacobian
J (6x7) at the solution, the parameter's gradient g = d psi / d u (the Panda: joint 7's row; an SRS arm:
:func:`~robot_placement.ik.srs.arm_angle_rows`) and ``rhs`` the tip's twist per base DOF (eq. 12),

    [J; g] du = [-rhs dx_b; dpsi]   (the tip held on its pose, the parameter moved by dpsi only).

The minimum over psi at a fixed base is a minimum of the same epigraph over more variables, so the joint
problem's stationary points are those of t(x_b) on the piece; a joint limit met by a pose at the edge of its
in-limit window of psi is an active row like any other (SLSQP stops on it, not short of it). An evaluation
costs N closed-form solves and N Jacobians (no inner search). After each piece, the evaluator's full search
over psi and families at the point reached chooses again, as :func:`.minimax.minimax` does.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..evaluation import MIXED, targets_in_base
from ..evaluation.active_set import kernel_solve, sensitivities
from ..evaluation.redundancy import _compiled_arrays, can_continue
from ..poses import base_twist_jacobian
from .constraints import Layout, groups_of, stack
from .minimax import _best_visited, _descent_step, _epigraph_run, _feasible
from .pieces import MAX_ROUNDS, STALL_ITERATIONS, Continuation, Piece, epigraph_of
from .problem import Problem
from .progress import IterationProgress


def applies(prob: Problem) -> bool:
    """Whether :func:`joint_minimax` runs: a redundant arm on a parameter closed form (SRS, Panda) with a time
    model of the compiled kernels, and no cell (the clearance rows read the base DOFs only)."""
    task, solver = prob.task, prob.evaluator.solver
    robot = task.robot
    return (
        robot.nv > robot.task_dim
        and can_continue(task, solver)
        and prob.evaluator.cell is None
        and getattr(solver, "name", None) in ("srs", "panda")
    )


class JointPiece:
    """The task on one piece over v = (z, psi): every pose on its family of a reference selection, at its own
    arm angle psi_k; the wraps those nearest the reference (a :class:`.pieces.Continuation`'s)."""

    def __init__(self, prob: Problem, ref):
        self.prob = prob
        self.cont = Continuation(prob, ref)  # the reference centred in the limits, its families and arm angles
        self.psi0, self.fam = self.cont.psi.copy(), self.cont.fam.copy()
        self.k = prob.free.size
        self.arrays = _compiled_arrays(prob.task, prob.evaluator.solver)  # the compiled closed forms (applies())
        self._cache: dict[bytes, Piece | None] = {}

    def evaluate(self, v: np.ndarray) -> Piece | None:
        """The piece at v (free base DOFs [m, rad], then one arm angle per pose [rad]); None where a pose has no
        solution of its family there. Its ``joint_jacobians`` (N, nv, 6 + N): d q_c / d x_b at fixed arm angles,
        then column 6 + k d q_c / d psi_k of pose k."""
        key = np.asarray(v, float).tobytes()
        if key in self._cache:
            return self._cache[key]
        prob, task = self.prob, self.prob.task
        robot, solver = task.robot, prob.evaluator.solver
        prob.evaluator.evaluations += 1
        prob.evaluator.gradient_evaluations += 1
        z, psi = np.asarray(v[: self.k], float), np.asarray(v[self.k :], float)
        x = prob.full(z)
        R, p = targets_in_base(task, x[None])
        R, p = R[0], p[0]
        u, ok = kernel_solve(self.arrays, R, p, psi, self.fam)
        out = None
        if np.all(ok):
            q = self.cont._nearest(u, self.cont.ref)
            N = len(q)
            S = np.zeros((N, robot.nv, 6 + N))
            M = base_twist_jacobian(x)
            for n in range(N):
                du_dx, du_dpsi = sensitivities(solver, q[n], p[n], M)
                S[n, :, :6] = robot.C @ du_dx
                S[n, :, 6 + n] = robot.C @ du_dpsi
            q_c = robot.to_controller(q)
            time = sum(task.time_model.move_time(q_c[j] - q_c[i])[0] for i, j in task.moves)
            out = Piece(float(time), q, q_c, S, x)
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = out
        return out


# [rad] a round's arm angles stay within this of its start (SLSQP's first steps are unscaled); a round that ends on
# the box starts again there. panda_floor's minimax from the initial base: 0.15 -> 2.1366 s, 0.3 -> 2.1434 s,
# 0.5 and 1.0 -> 2.1597 s (the lazy pieces before: 2.1586 s); auto 1.962848 s with 0.3-1.0, 1.964339 s with 0.15
PSI_BOX = 0.3


def _box(prob: Problem, piece: JointPiece, psi: np.ndarray) -> SimpleNamespace:
    """The round's bounds on v: the base's, and psi +- ``PSI_BOX`` (the Panda's q7 also within its limits)."""
    lo, hi = psi - PSI_BOX, psi + PSI_BOX
    robot = prob.task.robot
    if getattr(prob.evaluator.solver, "name", None) == "panda":  # psi is joint 7: its URDF limits bound it
        lo, hi = np.maximum(lo, robot.urdf_lower[6]), np.minimum(hi, robot.urdf_upper[6])
    return SimpleNamespace(lo=np.concatenate([prob.lo, lo]), hi=np.concatenate([prob.hi, hi]), centre=psi.copy())


def joint_minimax(prob: Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int = STALL_ITERATIONS):
    """Minimax from z0 over the base and the arm angles (module docstring), piece by piece: the output of
    :func:`.minimax.minimax` (z, evaluation with gradient, iterations, history of z, times [s], message).

    The history's times are the pieces' (upper bounds of the evaluator's, which minimizes over every psi and
    family); the ``LAZY_BEST`` least are evaluated fully at the end (:func:`.minimax._best_visited`).
    """
    ep = epigraph_of(prob, z0, branch)
    if ep is None:
        return None
    if ep.idle:
        return ep.idle_result(z0)
    task = prob.task
    robot = task.robot
    N, k, nm = len(task.poses), prob.free.size, len(task.moves)
    layout = Layout(np.concatenate([prob.free, 6 + np.arange(N)]), ep.starts, ep.ends, N)
    groups = groups_of(layout, robot, ep.unit_model, ep.theta_u, prob.guard, None)
    n_time, n_con, kk = groups[0].size, sum(g.size for g in groups), k + N
    t0 = ep.t0
    history, times, on = [z0.copy()], [ep.ev0.time], [branch]
    bar = IterationProgress(max_iterations, f"minimax, {nm} moves")
    z, selection, used, message = z0.copy(), ep.ev0, 0, ""
    piece, rounds = None, 0
    while rounds < MAX_ROUNDS:
        rounds += 1
        if piece is None:
            piece = JointPiece(prob, selection)
            v = np.concatenate([z, piece.psi0])
        if piece.evaluate(v) is None:
            break
        box = _box(prob, piece, v[k:])
        finite = zip(box.lo, box.hi, strict=True)
        bounds = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None) for lo, hi in finite]
        bounds += [(0.0, None)] * nm
        last = {"J": None}

        def constraints(vv, piece=piece, last=last):
            ev = piece.evaluate(vv[:kk])
            if ev is None:  # no solution of a family there: violated, the line search backs off
                J = last["J"] if last["J"] is not None else np.zeros((n_con, kk + nm))
                return -np.ones(n_con), J
            rows = stack(groups, ev, vv[kk:])
            last["J"] = rows.J
            return rows.c, rows.J

        round_times: list[float] = []
        round_points: list[np.ndarray] = []

        def callback(vv, *args, piece=piece, round_times=round_times, round_points=round_points, branch=branch):
            nonlocal used
            used += 1
            bar.step()
            own = piece.evaluate(vv[:kk])
            if own is not None:
                history.append(vv[:k].copy())
                times.append(own.time)
                on.append(branch)
                round_times.append(own.time)
                round_points.append(vv[:kk].copy())
            if len(round_times) > stall and max(round_times[-stall - 1 :]) - min(round_times[-stall - 1 :]) < 1e-7 * t0:
                raise StopIteration

        while used < max_iterations:
            start = piece.evaluate(v)
            if start is None:
                break
            n_before = len(round_points)
            res, message = _epigraph_run(
                np.concatenate([v, ep.scaled_times(start)]), kk, nm, bounds, constraints, callback,
                max_iterations - used, stall, t0,
            )  # fmt: skip
            v_end = np.clip(res.x[:kk], box.lo, box.hi)
            end = piece.evaluate(v_end)
            wandered = False
            if end is not None and _feasible(constraints, v_end, ep.scaled_times(end), n_time):
                wandered = end.time > start.time
                if wandered:  # the run's best feasible point continues (see minimax.minimax)
                    best_v, best_t = v, start.time
                    for vv in round_points[n_before:]:
                        e = piece.evaluate(vv)
                        if e is not None and e.time < best_t and _feasible(constraints, vv, ep.scaled_times(e), n_time):
                            best_v, best_t = vv, e.time
                    v_end = best_v
                v = v_end
            elif not round_times:
                break
            step = None
            for _ in range(50 if wandered else 1):
                step = _descent_step(constraints, piece.evaluate, ep.scaled_times, v, box, n_time, t0)
                if step is None:
                    break
                v = step
                e = piece.evaluate(v)
                history.append(v[:k].copy())
                times.append(e.time)
                on.append(branch)
            if step is None:
                break
        z = v[:k].copy()
        if np.any(np.abs(v[k:] - box.centre) >= PSI_BOX * (1 - 1e-9)) and used < max_iterations:
            continue  # an arm angle on its trust box: the same piece again, the box centred where it is
        ev_true = prob.evaluate(z, ep.reselect, gradient=True)
        own = piece.evaluate(v)
        if ev_true is None or own is None or not ev_true.time < own.time * (1 - 1e-12):
            break  # the evaluator's choice at the point reached is not faster than the piece: stable
        selection, piece = ev_true, None
        if branch != MIXED:
            branch = ev_true.branch
        if used >= max_iterations:
            break
    bar.close()
    # the end, or one of the LAZY_BEST iterates of least piece time where it is faster at its evaluator's time: near
    # a fold of a family (where its window of psi ends) the evaluator's search can miss the piece's solution
    best = _best_visited(prob, z, branch, history, times, on, True)
    if best is None:
        return None
    z, ev = best
    return z, ev, used, history, times, message
