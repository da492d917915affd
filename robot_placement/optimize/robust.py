"""Robust: the base whose certified worst-case time over the tolerance box is least, every base of the box usable.

The objective at a centre z (free coordinates) is the certificate of one cell, the whole box
(:func:`robot_placement.robustness.cell_bounds`): the vertex maximum of the tangent bounds of the
joint times (exact to first order, with the remainder bound of the gradient's variation), for
the program taught at the start (each pose's branch and wrap kept). A centre whose box is not
certified usable scores ``PENALTY`` times the start's time plus its shortfall (the negative margin),
so that the search climbs out of an unusable region first. Nelder-Mead (with the base bounds) in
units of the tolerance is run from each start (the nominal optimum; for ``global`` every local
optimum); the best certified centre is the answer, certified again with subdivision.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from ..evaluation import Evaluation
from ..exceptions import InfeasibleError
from ..poses import BASE_DOFS, DEG, MM
from ..robustness import OK, Program, cell_bounds, robustness, tolerance_text
from .problem import Problem

PENALTY = 10.0  # an unusable box scores this many times the start's time, plus its shortfall
MAX_EVALUATIONS = 150  # Nelder-Mead's objective evaluations per start
RESTARTS = 0  # Nelder-Mead restarted at its end point while that lowers the worst case (each restart ~2x the cost)
X_TOL = 5e-3  # Nelder-Mead's step tolerance, in tolerances (25 um of a 5 mm box)
F_TOL = 1e-8  # its value tolerance, relative to the start's time


def robust_search(prob: Problem, starts: list[Evaluation], delta: np.ndarray):
    """Minimize the certified worst case over the box +-delta [m, rad] from each start.

    Returns:
        (z, evaluation at z on the start's branch, robustness, objective evaluations, message).

    Raises:
        InfeasibleError: no centre reached keeps every base of its box usable ("the tightest is ...").
    """
    task = prob.task
    dofs = np.nonzero(delta > 0)[0]
    scale = np.array([delta[BASE_DOFS.index(d)] or (5 * MM if d in "xyz" else 0.5 * DEG) for d in task.free])
    best = None  # (worst, z, start)
    tightest = None  # (margin, z, start) of the least unusable centre seen
    evaluations = 0
    for ev0 in starts:
        prog = Program(task, ev0)
        z0 = np.asarray(ev0.base_vector, float)[prob.free]
        t_ref = max(float(ev0.time), 1e-9)
        seen: dict[bytes, float] = {}

        def objective(y, prog=prog, z0=z0, t_ref=t_ref, seen=seen, ev0=ev0):
            nonlocal evaluations, tightest
            z = z0 + y * scale
            key = z.tobytes()
            if key in seen:
                return seen[key]
            evaluations += 1
            x = prob.full(z)
            cb = cell_bounds(prog, x[None], delta[None], dofs)
            if cb.status[0] == 0:
                value = float(cb.worst[0])
            else:
                margin = float(cb.margin[0]) if np.isfinite(cb.margin[0]) else -1e3
                value = t_ref * (PENALTY + min(-margin, 1e3))
                if tightest is None or margin > tightest[0]:
                    tightest = (margin, z.copy(), ev0)
            seen[key] = value
            return value

        lo, hi = (prob.lo - z0) / scale, (prob.hi - z0) / scale  # the base bounds in y = (z - z0) / scale
        y = np.zeros(len(z0))
        for _ in range(RESTARTS + 1):
            # a fresh simplex of one tolerance at the point reached: Nelder-Mead stalls on the kinks of the max
            simplex = np.clip(y + np.vstack([np.zeros(len(z0)), np.eye(len(z0))]), lo, hi)
            res = minimize(
                objective,
                y,
                method="Nelder-Mead",
                bounds=list(zip(lo, hi, strict=True)),
                options={
                    "initial_simplex": simplex,
                    "xatol": X_TOL,
                    "fatol": F_TOL * t_ref,
                    "maxfev": MAX_EVALUATIONS,
                },
            )
            gain = objective(y) - objective(res.x)
            y = res.x
            if not gain > F_TOL * 10 * t_ref:
                break
        value = objective(res.x)
        if value < t_ref * PENALTY and (best is None or value < best[0]):
            best = (value, z0 + res.x * scale, ev0)
    if best is None:
        _infeasible(prob, delta, tightest)
    _, z, ev0 = best
    branch = "mixed" if task.branch == "mixed" else ev0.branch
    ev = prob.evaluate(z, branch, gradient=True)
    rb = robustness(task, ev, delta) if ev is not None else None
    if rb is None or not rb.feasible:
        # the evaluator's own selection at z is another program than the one searched: certify that one
        rb = _robustness_of_program(task, ev0, prob.full(z), delta)
    return z, ev, rb, evaluations, f"robust over {tolerance_text(delta)}: {evaluations} certificates"


def _robustness_of_program(task, ev0: Evaluation, x: np.ndarray, delta: np.ndarray):
    """The robustness at x of the program taught at ev0 (when the evaluator's selection at x differs)."""
    from ..evaluation.evaluator import Evaluator
    from ..robustness import Robustness, certify_box, event_distances, program_time

    prog = Program(task, ev0)
    t = float(program_time(prog, prog.at(x[None], jacobians=False))[0])
    events = event_distances(prog, Evaluator(task), x, delta)
    return Robustness(delta, x, t, certify_box(prog, x, delta), events, prog.pose_branches, 0.0)


def _infeasible(prob: Problem, delta: np.ndarray, tightest) -> None:
    """The one-line error of a box no base satisfies, naming the tightest centre found and what fails there."""
    task = prob.task
    box = tolerance_text(delta)
    if tightest is None:
        raise InfeasibleError(f"no base keeps every pose reachable over {box}; give a smaller base.tolerance")
    _, z, ev0 = tightest
    x = prob.full(z)
    prog = Program(task, ev0)
    cb = cell_bounds(prog, x[None], delta[None], np.nonzero(delta > 0)[0])
    where = ", ".join(f"{d} {x[BASE_DOFS.index(d)] / (MM if d in 'xyz' else DEG):.2f}" for d in task.free)
    why = ""
    if cb.event[0] != OK:
        from ..robustness import EVENT_TEXT

        why = f": pose {int(cb.pose[0]) + 1} meets the {EVENT_TEXT[int(cb.event[0])]} inside its box"
    raise InfeasibleError(
        f"no base keeps every pose reachable over {box}; the tightest is ({where}) mm/deg{why}; "
        "give a smaller base.tolerance (or --tolerance) or move the poses"
    )
