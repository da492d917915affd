"""Minimax: the epigraph form of the task time solved by SLSQP, one smooth piece at a time (see :mod:`..optimize`)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog, minimize

from ..evaluation import MIXED
from .constraints import stack
from .pieces import DESCENT_TOL, MAX_ROUNDS, STALL_ITERATIONS, TIME_UNIT, Continuation, epigraph_of
from .problem import Problem, respects_margin
from .progress import IterationProgress

DESCENT_TRUST = 1e-2  # minimax's stationarity check: first trust region, a fraction of the bounds' span
LAZY_BEST = 4  # minimax on a redundant arm: iterates of least piece time evaluated fully at the end
DESCENT_STEPS = 50  # minimax: descent steps in a row before SLSQP starts again


def minimax(prob: Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int = STALL_ITERATIONS):
    """SLSQP on the epigraph form (see the module docstring), piece by piece; ``stall``: the stall stop.

    One fixed visiting order and any number of moves (:func:`.local.local_minimax` chooses between this
    and :func:`.sequential_lp.sequential_lp`, and runs the rounds of a free order).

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
    wraps, :class:`.pieces.Continuation`). Each round optimizes one piece, the selection of the true
    evaluation at the round's start, with SLSQP; where SLSQP stops, :func:`_descent_step` looks
    for a descent direction of that piece (the linearized epigraph rows within a trust region)
    and, when one gives a real decrease, SLSQP starts again from there. Then the selection is
    made again at the point reached (the evaluator's choice of wraps, and with ``branch: auto``
    of the branch: the fastest there); when it is faster than the piece, the next round
    optimizes the new piece (on its branch), at most ``MAX_ROUNDS`` rounds and
    ``max_iterations`` SLSQP iterations in all.
    """
    ep = epigraph_of(prob, z0, branch)
    if ep is None:
        return None
    if ep.idle:
        return ep.idle_result(z0)
    task, ev0, t0, groups, lazy = prob.task, ep.ev0, ep.t0, ep.groups, ep.lazy
    k, nm = prob.free.size, len(task.moves)
    n_time = groups[0].size  # the time rows come first (TimeEpigraph)
    n_con = sum(g.size for g in groups)
    scaled_times = ep.scaled_times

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

    history = [z0.copy()]
    times = [ev0.time]
    on = [branch]  # the branch of each history entry
    bar = IterationProgress(max_iterations, f"minimax, {nm} moves")
    bounds = list(zip(prob.lo, prob.hi, strict=True)) + [(0.0, None)] * nm
    z, selection, used, message = z0.copy(), ev0, 0, ""
    for _ in range(MAX_ROUNDS if ep.use_pieces else 1):
        if ep.use_pieces:
            piece = Continuation(prob, selection)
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
            res, message = _epigraph_run(
                np.concatenate([z, scaled_times(start)]), k, nm, bounds, constraints, callback,
                max_iterations - used, stall, t0,
            )  # fmt: skip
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
        ev_true = prob.evaluate(z, ep.reselect, gradient=True)
        own = evaluate(z)
        if piece is None or ev_true is None or own is None or not ev_true.time < own.time * (1 - 1e-12):
            break  # the selection at the point reached is the piece's own: stable
        selection = ev_true  # a faster selection there: optimize its piece next, on its branch
        if branch != MIXED:
            branch = ev_true.branch
        if used >= max_iterations:
            break
    bar.close()
    best = _best_visited(prob, z, branch, history, times, on, lazy)
    if best is None:
        return None
    z, ev = best
    return z, ev, used, history, times, message


def _epigraph_run(x0, k: int, nm: int, bounds, constraints, callback, maxiter: int, stall: int, t0: float):
    """One SLSQP run of the epigraph form from x0 = (the k free variables, the nm scaled move times).

    minimize sum_m tau_m  s.t.  the rows ``constraints(x) -> (values, Jacobian) >= 0`` (each move's joints under
    its tau_m, eq. 2) and ``bounds``; ``callback`` may stop the run (StopIteration) when ``stall`` iterations
    changed the time by less than 1e-7 of the start's t0 [s]. Returns (scipy's result, its message in words).
    """
    res = minimize(
        lambda xx: float(np.sum(xx[k:])),
        x0,
        jac=lambda xx: np.concatenate([np.zeros(k), np.ones(nm)]),
        method="SLSQP",
        bounds=bounds,
        constraints=[
            {
                "type": "ineq",
                "fun": lambda xx, f=constraints: f(xx)[0],
                "jac": lambda xx, f=constraints: f(xx)[1],
            }
        ],
        callback=callback,
        options={"maxiter": maxiter, "ftol": 1e-10},
    )
    message = str(res.message)
    if "StopIteration" in message:
        message = f"converged: {stall} iterations changed the time by less than 1e-7 of the initial {t0:.6g} s"
    return res, message


def _best_visited(prob: Problem, z: np.ndarray, branch: str, history: list, times: list, on: list, lazy: bool):
    """The end point z (evaluated on ``branch``), or the best feasible point visited when it is faster or the end is
    infeasible.

    SLSQP's iterates are not monotone in the task time (its merit function also weighs the
    constraints), and it may end on an infeasible point. Feasible is the problem solved here (the
    guard, which includes the margin); only when no point keeps the guard (a start next to a
    singularity) the margin alone, if one is set. With ``lazy`` (a redundant arm, whose iterates were
    kept at their piece's time) only the ``LAZY_BEST`` of least time are evaluated, at their true time.

    Returns:
        (z, evaluation with its gradient), or None when no visited point is feasible.
    """
    ev = prob.evaluate(z, branch, gradient=True)
    level = prob.guard
    if lazy:  # a redundant arm: the LAZY_BEST iterates of least piece time, at their true time
        best = sorted(range(len(times)), key=lambda i: times[i])[:LAZY_BEST]
        for i in best:
            # with the gradient (the same time and configurations): the one returned is not evaluated again
            e = prob.evaluate(history[i], on[i], gradient=True)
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
