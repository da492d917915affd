"""Robust: the base whose certified worst-case time over the tolerance box is least, every base of the box usable.

The objective at a centre z (free coordinates) is the certificate of one cell, the whole box
(:func:`robot_placement.robustness.cell_bounds`): the vertex maximum of the tangent bounds of the
joint times (exact to first order, with the remainder bound of the gradient's variation), for
the program taught at the start (each pose's branch and wrap kept). A centre whose box is not
certified usable scores ``PENALTY`` times the start's time plus its shortfall (the negative margin),
so that the search climbs out of an unusable region first: Nelder-Mead (with the base bounds) in
units of the tolerance, from each start (the nominal optimum; for ``global`` and ``auto`` every local
optimum) whose own box is not certified usable; a start whose box is goes straight to the polish.

The one-cell certificate is looser than the worst case by its remainder bound (0.2 % on the UR5 cycle), so its
minimizer is not the worst case's. Two more stages follow: the **minimax polish**
(:func:`_minimax_polish`: the largest time over the box's centre and 2^k corners minimized by the trust-region
sequential LP of :mod:`.box_minimax`, the program held) from the best ``POLISH_STARTS`` starts and Nelder-Mead end
points and the best ``SOBOL_STARTS`` Sobol centres of other basins (:func:`_sobol_starts`: screened by a short
polish); then every end point is certified (validated estimate), the best ``REFINED_FINALISTS`` refined
(:func:`robot_placement.robustness.certify_box` ``refine_cells``), and the lowest refined bound is the answer (its
robustness refined further by :func:`final_refinement`, with a proof budget of ``PROVE_CELLS``).
"""

from __future__ import annotations

from itertools import product

import numpy as np
from scipy.optimize import minimize

from ..evaluation import Evaluation
from ..exceptions import InfeasibleError
from ..poses import BASE_DOFS, DEG, MM
from ..robustness import (
    OK,
    REFINE_CELLS,
    Program,
    base_status,
    cell_bounds,
    certify_box,
    program_time,
    robustness,
    tolerance_text,
)
from .box_minimax import box_minimax
from .problem import Problem

PENALTY = 10.0  # an unusable box scores this many times the start's time, plus its shortfall
MAX_EVALUATIONS = 80  # Nelder-Mead's objective evaluations per start
RESTARTS = 0  # Nelder-Mead restarted at its end point while that lowers the worst case (each restart ~2x the cost)
X_TOL = 5e-3  # Nelder-Mead's step tolerance, in tolerances (25 um of a 5 mm box)
F_TOL = 1e-8  # its value tolerance, relative to the start's time
PROVE_CELLS = 16384  # the proof's cell budget for the robust answer (4x the report's: --robust may take longer)
POLISH_STARTS = 2  # the best starts (Nelder-Mead end points where it ran) polished by the minimax over the box points
POLISH_ITERATIONS = 60  # LP iterations of each polish (box_minimax)
SOBOL_CANDIDATES = 512  # Sobol centres in the bounds screened for other basins (seed 0)
SOBOL_SCREENED = 6  # the nominally fastest of the Sobol centres kept, polished for SCREEN_ITERATIONS LPs each
SCREEN_ITERATIONS = 4
SOBOL_STARTS = 2  # the lowest of their ends polished to the end
SOBOL_APART = 8.0  # a Sobol centre closer than this many tolerances to a start is in its basin (left out)
REFINED_FINALISTS = 2  # candidates whose validated estimate is refined before the lowest is chosen
NOMINAL_WINDOW = 0.06  # a Sobol centre nominally slower than the fastest start by more than this is left out
FINAL_REFINE_CELLS = 384  # the answer's refinement (six DOFs; final_refinement): the bound within 2e-5 of the max
FINAL_REFINE_GAP = 2e-5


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
    finals = []  # (z, start) of every start (or Nelder-Mead end point where it ran) that is certified usable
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
        if objective(y) < t_ref * PENALTY and prog.batched:
            # the start's box is certified usable: the minimax polish starts there (Nelder-Mead's descent of the
            # one-cell bound ends in the same basin, at 80 certificates' cost)
            best = (objective(y), z0, ev0) if best is None or objective(y) < best[0] else best
            finals.append((z0, ev0))
            continue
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
        if value < t_ref * PENALTY:
            finals.append((z0 + res.x * scale, ev0))
    if best is None:
        _infeasible(prob, delta, tightest)
    # the minimax polish: from the best starts (Nelder-Mead end points) and the best Sobol candidates, the largest
    # time over the box's centre and corners minimized (box_minimax's sequential LP, the program held); every end
    # point is then certified (refined) and the lowest certified worst case wins
    finals.sort(key=lambda f: _score(prob, f[1], f[0], delta))
    polished = []
    for z_s, ev_s in finals[:POLISH_STARTS]:
        z_p, n = _minimax_polish(prob, ev_s, z_s, delta, scale)
        evaluations += n
        if z_p is not None:
            polished.append((z_p, ev_s))
    sobol, n = _sobol_starts(prob, starts, delta, scale)
    evaluations += n
    for z_s, ev_s in sobol:
        z_p, n = _minimax_polish(prob, ev_s, z_s, delta, scale)
        evaluations += n
        if z_p is not None:
            polished.append((z_p, ev_s))
    # ranked by the unrefined validated estimate; the best REFINED_FINALISTS refined, the lowest refined bound wins
    ranked = []
    for z, ev0 in [(best[1], best[2])] + polished:
        c = certify_box(Program(task, ev0), prob.full(z), delta, prove=False)
        if c.feasible:
            ranked.append((c.worst_time, z, ev0))
    ranked.sort(key=lambda r: r[0])
    chosen = None
    for _, z, ev0 in ranked[:REFINED_FINALISTS]:
        c = certify_box(Program(task, ev0), prob.full(z), delta, prove=False, refine_cells=refine_budget(delta))
        if c.feasible and (chosen is None or c.worst_time < chosen[0]):
            chosen = (c.worst_time, z, ev0)
    if chosen is None:
        _infeasible(prob, delta, tightest)
    _, z, ev0 = chosen
    rb, ev = _certified(prob, ev0, z, delta)
    if rb is None or not rb.feasible:
        _, z, ev0 = best
        rb, ev = _certified(prob, ev0, z, delta)
    return z, ev, rb, evaluations, f"robust over {tolerance_text(delta)}: {evaluations} certificates"


def _certified(prob: Problem, ev0: Evaluation, z: np.ndarray, delta: np.ndarray):
    """(robustness, evaluation) at z of the evaluator's selection there, else of the program taught at ev0."""
    task = prob.task
    branch = "mixed" if task.branch == "mixed" else ev0.branch
    ev = prob.evaluate(z, branch, gradient=True)
    rb = robustness(task, ev, delta, prove_cells=PROVE_CELLS, **final_refinement(delta)) if ev is not None else None
    if rb is None or not rb.feasible:
        # the evaluator's own selection at z is another program than the one searched: certify that one
        rb = _robustness_of_program(task, ev0, prob.full(z), delta)
        if ev is None:
            return None, None
    return rb, ev


def refine_budget(delta: np.ndarray) -> int:
    """The refinement's cells: ``REFINE_CELLS`` for six DOFs, more where a cell samples fewer bases (1 + 2k + 2^k)."""
    k = int(np.count_nonzero(delta > 0))
    return REFINE_CELLS * (1 + 2 * 6 + 2**6) // (1 + 2 * k + 2**k)


def final_refinement(delta: np.ndarray) -> dict:
    """The refinement of the answer's certificate (keywords of ``certify_box``): ``FINAL_REFINE_CELLS`` for six
    DOFs (scaled as :func:`refine_budget`), to ``FINAL_REFINE_GAP``, the cells halved along their largest shares
    of the remainder."""
    cells = FINAL_REFINE_CELLS * refine_budget(delta) // REFINE_CELLS
    return {"refine_cells": cells, "refine_gap": FINAL_REFINE_GAP, "refine_spread": True}


def box_points(delta: np.ndarray) -> np.ndarray:
    """The centre and the 2^k corners of the box +-delta over the DOFs it spans, as offsets (1 + 2^k, 6) [m, rad]."""
    dofs = np.nonzero(delta > 0)[0]
    V = np.zeros((1 + (1 << dofs.size), 6))
    V[1:, dofs] = np.array(list(product((-1.0, 1.0), repeat=dofs.size))) * delta[dofs]
    return V


def _score(prob: Problem, ev0: Evaluation, z: np.ndarray, delta: np.ndarray) -> float:
    """The largest time of the program taught at ev0 over the box points around z (inf if one is not usable)."""
    prog = Program(prob.task, ev0)
    P = prog.at(prob.full(z) + box_points(delta), jacobians=False)
    t = program_time(prog, P)
    code, _, _ = base_status(prog, P)
    return float(t.max()) if np.all(code == OK) else np.inf


def _sobol_starts(prob: Problem, starts: list[Evaluation], delta: np.ndarray, scale: np.ndarray):
    """Up to SOBOL_STARTS of SOBOL_CANDIDATES Sobol centres in the bounds, as (z, program) seeds of the polish.

    Kept: nominally within NOMINAL_WINDOW of the fastest start and farther than SOBOL_APART tolerances from every
    start (another basin); the SOBOL_SCREENED nominally fastest of them (their program: the evaluator's choice at
    the centre) are polished for SCREEN_ITERATIONS LPs, and the SOBOL_STARTS lowest ends returned (the largest time
    over the box points at a Sobol centre says little of its basin: on the S-800 the seventh fastest, 5 % slower
    nominally and among the worst over its box, descends to the lowest basin). Returns (seeds, evaluations).
    """
    task = prob.task
    if not np.all(np.isfinite(prob.lo) & np.isfinite(prob.hi)) or not Program(task, starts[0]).batched:
        return [], 0
    from scipy.stats import qmc

    Z = prob.lo + qmc.Sobol(d=len(prob.lo), scramble=True, seed=0).random(SOBOL_CANDIDATES) * (prob.hi - prob.lo)
    X = np.tile(prob.x0, (len(Z), 1))
    X[:, prob.free] = Z
    t_best = min(float(e.time) for e in starts)
    nominal = prob.evaluator.evaluate_many(X).time
    Z0 = np.array([np.asarray(e.base_vector, float)[prob.free] for e in starts])
    apart = np.min(np.max(np.abs(Z[:, None] - Z0[None]) / scale, axis=-1), axis=1) > SOBOL_APART
    keep = np.nonzero((nominal <= t_best * (1 + NOMINAL_WINDOW)) & apart)[0]
    keep = keep[np.argsort(nominal[keep])[:SOBOL_SCREENED]]
    V = box_points(delta)
    out, count = [], 0
    for i in keep:
        ev = prob.evaluate(Z[i], task.branch if task.branch != "auto" else "auto")
        if ev is None:
            continue
        r = box_minimax(prob, ev, Z[i], V, scale, SCREEN_ITERATIONS)
        count += r.evaluations
        if r.z is not None:
            out.append((r.value, r.z, ev))
    out.sort(key=lambda o: o[0])
    return [(z, ev) for _, z, ev in out[:SOBOL_STARTS]], count


def _minimax_polish(prob: Problem, ev0: Evaluation, z0: np.ndarray, delta: np.ndarray, scale: np.ndarray):
    """Minimize the largest time over the box points around z (the program taught at ev0 held).

    :func:`.box_minimax.box_minimax` over :func:`box_points` (a trust-region sequential LP of the epigraph).
    Returns (z or None when a box point is not usable at the start, evaluations).
    """
    if not Program(prob.task, ev0).batched:  # one base at a time (damped or redundant IK): too slow for 65 points
        return None, 0
    out = box_minimax(prob, ev0, z0, box_points(delta), scale, POLISH_ITERATIONS)
    return out.z, out.evaluations


def _robustness_of_program(task, ev0: Evaluation, x: np.ndarray, delta: np.ndarray):
    """The robustness at x of the program taught at ev0 (when the evaluator's selection at x differs)."""
    from ..evaluation.evaluator import Evaluator
    from ..robustness import Robustness, event_distances

    prog = Program(task, ev0)
    t = float(program_time(prog, prog.at(x[None], jacobians=False))[0])
    events = event_distances(prog, Evaluator(task), x, delta)
    cert = certify_box(prog, x, delta, prove_cells=PROVE_CELLS, **final_refinement(delta))
    return Robustness(delta, x, t, cert, events, prog.pose_branches, 0.0)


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
