"""The default method ``auto`` and the notes on an optimum: other branches, flat DOFs, bounds.

``auto`` gives the best base the toolkit finds in about a second. When every free DOF has bounds:
minimax from the initial base on its branch, exactly as method ``minimax`` runs it
(:func:`initial_run`, so that ``auto`` is never slower than ``minimax``), then the global method
with fewer seeds and polishes than ``global``'s default (:data:`AUTO_GLOBAL`): short polishes of
the seeds' 3 best basins and of the initial base on every other branch it reaches, the best of
them polished to the end; the fastest optimum kept. Without bounds: minimax from the initial base
on every IK branch it reaches (:func:`best_branch_run`). The notes say what a user would otherwise
miss: a branch faster than the one minimax kept, a DOF the time does not depend on, an optimum on
a bound of the base region.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..evaluation import Evaluation
from ..poses import DEG, MM
from .global_ import GlobalOptions
from .problem import Problem


def minimax(*args, **kwargs):
    """:func:`.local.local_minimax`, imported when first run (it loads scipy.optimize)."""
    from .local import local_minimax as run

    return run(*args, **kwargs)


# auto's global: the optima of the old auto (global with 128 seeds and minimax from the initial base
# on every branch) on the shipped tasks and the UR10 pick of tests/optimize/test_auto.py, at 0.5-0.85 of its
# evaluations (benchmarks/bench_auto.py); 64 seeds miss the S-800's best basin (0.9902 s for 0.9877 s)
AUTO_GLOBAL = GlobalOptions(n_seeds=128, polish_per_branch=0, max_polishes=3, full_polishes=1)
# a redundant arm: minimax over the base and the arm angles (.redundant) converges in a few iterations, but each
# evaluation searches every pose's arm angle and family (~10-40 ms for the Panda), and a polish costs ~6 of them
# whatever its iterations (its start, the choice made again after each piece, its end, minimax.LAZY_BEST iterates):
# fewer seeds (panda_floor: 16, 32, 64 and 128 seeds reach the same optimum, 1.962850 s; 16 miss on 2 of 3 random
# Panda tasks), each scored coarsely (screen_seeds: the seeds only rank basins, every polish evaluates its start
# again), the 2 best basins polished, and the initial base not again on its other branches (minimax from it on its
# own branch runs first, and the seeds cover every branch). Against PREVIOUS_REDUNDANT, 12 Panda cases (panda_floor
# from 5 initial bases, 7 random tasks of 3-5 poses, open and cycles) reach the same optimum, one 4e-5 lower, at
# 0.36-0.79 of the CPU time, median 0.58 (benchmarks/bench_auto_redundant.py, load 9-13)
AUTO_GLOBAL_REDUNDANT = replace(
    AUTO_GLOBAL, n_seeds=32, max_polishes=2, screen_seeds=True, polish_initial_branches=False
)
PREVIOUS_REDUNDANT = replace(AUTO_GLOBAL, n_seeds=32)  # the last stop's (exact seeds, 3 basins): the benchmark's
FLAT_SAMPLES = 7  # values of a DOF across its bounds tried by the flatness test
FLAT_RTOL = 1e-9  # flat: the time varies by less than this fraction of itself over the bounds
BOUND_RTOL = 1e-6  # on a bound: within this fraction of the bounds' width
DOF_NAMES = {"w": "w (roll)", "p": "p (pitch)", "r": "r (yaw)"}


def auto_global(prob: Problem) -> GlobalOptions:
    """``auto``'s global settings: :data:`AUTO_GLOBAL_REDUNDANT` where minimax optimizes the arm angles with the
    base (:func:`.redundant.applies`), else :data:`AUTO_GLOBAL`."""
    from . import redundant

    return AUTO_GLOBAL_REDUNDANT if redundant.applies(prob) else AUTO_GLOBAL


def has_bounds(prob: Problem) -> bool:
    """True when every free DOF has finite bounds (the global method can run)."""
    return bool(np.all(np.isfinite(prob.lo)) and np.all(np.isfinite(prob.hi)))


def reachable_branches(prob: Problem, z0: np.ndarray) -> list[str]:
    """The IK branches that reach every pose at z0 (the task's own unless it is ``auto``)."""
    task = prob.task
    names = task.robot.branch_names if task.branch == "auto" else (task.branch,)
    return [b for b in names if prob.evaluate(z0, b) is not None]


def initial_run(prob: Problem, z0: np.ndarray, initial: Evaluation | None, max_iterations: int):
    """Minimax from the initial base on its branch, as method ``minimax`` runs it: ``((branch, output),)``.

    Empty when the initial base reaches no pose set or no iterate keeps the singularity margin. The
    run is the first on ``prob`` (its cache empty), so that its iterates are those of ``minimax``
    asked for explicitly, and ``auto``'s optimum is at least as fast.
    """
    if initial is None:
        return ()
    out = minimax(prob, z0, initial.branch, max_iterations)
    if out is None:
        return ()
    prob.mark(out[1].time)
    return ((initial.branch, out),)


def best_branch_run(prob: Problem, z0: np.ndarray, branches, max_iterations: int):
    """Minimax from z0 on every branch of ``branches``: the fastest end, as minimax's output, or None.

    Short polishes (``AUTO_GLOBAL.short_polish_iterations``) of every branch screen them; the best
    two are polished to the end (as the global method does with its seeds). Minimax with ``branch:
    auto`` may move on to the fastest branch after a piece (:func:`.minimax.minimax`): the output's
    evaluation names the branch it ended on. The iterations are summed over every polish.
    """
    short = [out for b in branches if (out := minimax(prob, z0, b, AUTO_GLOBAL.short_polish_iterations))]
    short.sort(key=lambda out: out[1].time)
    used = sum(out[2] for out in short)
    best = None
    for out in short[:2]:
        full = minimax(prob, out[0], out[1].branch, max_iterations)
        if full is not None:
            used += full[2]
            if best is None or full[1].time < best[1].time:
                best = full
    if best is None:
        return None
    z, ev, _, history, times, _ = best
    return z, ev, used, history, times, f"minimax from the initial base on {len(short)} branches, the fastest kept"


def faster_branch_note(task, x0: np.ndarray, min_manipulability, result_ev: Evaluation, max_iterations: int):
    """A note when another branch's minimax optimum from x0 beats ``result_ev`` (None otherwise).

    Runs :func:`best_branch_run` on a fresh :class:`Problem`, so that the result's evaluation counts stay
    those of its own run.
    """
    prob = Problem(task, x0, min_manipulability)
    z0 = x0[prob.free]
    others = [b for b in reachable_branches(prob, z0) if b != result_ev.branch]
    out = best_branch_run(prob, z0, others, max_iterations)
    if out is None or not out[1].time < result_ev.time * (1 - 1e-6):
        return None
    best = out[1]
    return (
        f"branch {best.branch} is faster at its optimum: {best.time:.4f} s against {result_ev.time:.4f} s "
        f"(minimax keeps the initial base's branch {result_ev.branch}); use --method auto or global"
    )


def flat_dofs(prob: Problem, z: np.ndarray, ev: Evaluation) -> list[int]:
    """The free DOFs (indices into ``prob.free``) along which the time is flat at z.

    Flat: the time at ``FLAT_SAMPLES`` values across the DOF's bounds (the others held at z, on
    ev's branch) varies by less than ``FLAT_RTOL`` of itself, and the gradient's component times the
    bounds' width is as small (a yaw about joint 1's axis only shifts q1 by a constant). The
    evaluations are not counted in the run's.
    """
    if not has_bounds(prob) or not ev.time > 0.0:
        return []
    evaluator = prob.evaluator
    before = evaluator.evaluations
    flat = []
    for i in range(prob.free.size):
        width = prob.hi[i] - prob.lo[i]
        if not width > 0.0:
            continue
        if ev.gradient is not None and abs(ev.gradient[prob.free[i]]) * width > FLAT_RTOL * ev.time:
            continue
        X = np.tile(prob.full(z), (FLAT_SAMPLES, 1))
        X[:, prob.free[i]] = np.linspace(prob.lo[i], prob.hi[i], FLAT_SAMPLES)
        t = evaluator.evaluate_many(X, branch=ev.branch).time
        if np.all(np.isfinite(t)) and np.ptp(np.append(t, ev.time)) <= FLAT_RTOL * ev.time:
            flat.append(i)
    evaluator.evaluations = before
    return flat


def flat_note(prob: Problem, flat: list[int]) -> str | None:
    """``r (yaw) does not change the time ...`` for the flat DOFs, or None."""
    if not flat:
        return None
    names = [DOF_NAMES.get(prob.task.free[i], prob.task.free[i]) for i in flat]
    verb = "does" if len(names) == 1 else "do"
    return (
        f"{' and '.join(names)} {verb} not change the time (flat across base.bounds at the optimum): "
        "optima that differ only there are one"
    )


def distinct_optima(optima: list[Evaluation], free: np.ndarray, flat: list[int]) -> tuple[Evaluation, ...]:
    """The optima (best first) without those equal to a better one but for the flat DOFs.

    Equal: the same branch, the other free coordinates within 1e-3 (m, rad) as the global method's own
    test, and the time within 1e-6 of itself.
    """
    keep = [i for i in range(free.size) if i not in flat]
    out: list[Evaluation] = []
    for e in optima:
        z = e.base_vector[free][keep]
        if not any(
            o.branch == e.branch
            and np.linalg.norm(o.base_vector[free][keep] - z) < 1e-3
            and abs(o.time - e.time) <= 1e-6 * e.time
            for o in out
        ):
            out.append(e)
    return tuple(out)


def bound_notes(prob: Problem, z: np.ndarray, ev: Evaluation, flat: list[int]) -> list[str]:
    """``x is at its bound -400 mm: a larger region may be faster`` for every free DOF on a bound.

    On a bound: within ``BOUND_RTOL`` of the bounds' width. Flagged only when it is true: a short
    minimax polish from z, with that bound moved out by a tenth of the width, ends faster (a step
    along the DOF alone may not be: the optimum of a max of joint times sits on a kink, where only
    a combined move descends). Flat DOFs are never flagged. The polishes run on their own problems.
    """
    notes = []
    for i, dof in enumerate(prob.task.free):
        lo, hi = prob.lo[i], prob.hi[i]
        if i in flat or not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            continue
        for bound, outward in ((lo, -1.0), (hi, 1.0)):
            if abs(z[i] - bound) > BOUND_RTOL * (hi - lo):
                continue
            a, b = (lo - 0.1 * (hi - lo), hi) if outward < 0 else (lo, hi + 0.1 * (hi - lo))
            wider = replace(prob.task, bounds=dict(prob.task.bounds) | {dof: (a, b)})
            out = minimax(
                Problem(wider, prob.full(z), prob.min_manipulability),
                z,
                ev.branch,
                2 * AUTO_GLOBAL.short_polish_iterations,
            )
            if out is not None and out[1].time < ev.time * (1 - 1e-6):
                unit, name = (MM, "mm") if dof in "xyz" else (DEG, "deg")
                notes.append(
                    f"{dof} is at its bound {bound / unit:g} {name}: a larger region may be faster "
                    f"(widen base.bounds.{dof})"
                )
    return notes


def margin_text(task, base, min_manipulability: float) -> str:
    """The scale of a singularity margin: the least manipulability at the initial base and the arm's range.

    ``sqrt(det(J J^T))`` of the task Jacobian (SI units: m^3 for a 6-axis arm's mixed rows) at the
    initial base's poses, and the range ``0`` (singular) to the largest over the IK seeds.
    """
    from ..evaluation import evaluate
    from ..exceptions import UnreachableError
    from ..sensitivity import manipulability_index, reference_manipulability

    top = reference_manipulability(task.robot)
    try:
        ev = evaluate(task, base)
        least = min(manipulability_index(task.robot, u) for u in ev.q)
        at = f"the least over the poses at the initial base is {least:.4g}, "
    except UnreachableError:
        at = ""
    return (
        f"min_manipulability {min_manipulability:g}: {at}and the arm's lies between 0 (singular) and about "
        f"{top:.4g} (sqrt(det(J J^T)), SI units); give a value in that range"
    )
