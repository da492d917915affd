"""Global: Sobol seeds over the bounds on every branch, then minimax from the best seeds of each basin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..collision import no_free_base
from ..evaluation import MIXED, Evaluation
from ..exceptions import InfeasibleError, TaskError
from .problem import Problem


@dataclass(frozen=True)
class GlobalOptions:
    """The global method's settings (:func:`robot_placement.optimize.optimize` builds one from its arguments).

    Attributes:
        n_seeds: Sobol seeds over the bounds.
        polish_per_branch: the best seeds of every branch polished, besides the basins'.
        neighbours: a seed faster than this many nearest feasible seeds stands for a basin.
        max_polishes: basin seeds polished (besides the best of every branch).
        short_polish_iterations: SLSQP iterations of each first, short polish.
        full_polishes: the best short polishes polished again to the end.
        stall_iterations_full_polish: the stall stop of those final polishes (patience costs little there).
        screen_seeds: a redundant arm's seeds scored with the arm angles polished coarsely, without the exact finish
            (``Evaluator.redundancy_screen``): the seeds only rank basins, each polish evaluates its start again.
        polish_initial_branches: with known runs from the initial base (``auto``), the initial base also starts a
            short polish on every other branch that reaches it, beyond the caps.
    """

    n_seeds: int = 256
    polish_per_branch: int = 2
    neighbours: int = 6
    max_polishes: int = 12
    short_polish_iterations: int = 8
    full_polishes: int = 4
    stall_iterations_full_polish: int = 10
    screen_seeds: bool = False
    polish_initial_branches: bool = True


def _polish_starts(prob: Problem, seeds: np.ndarray, branches, options: GlobalOptions, always=()):
    """The seeds worth polishing, as (time [s], seed index, branch), from one batched evaluation.

    Every seed is scored on every branch (:func:`evaluate_many`). A seed starts a polish on a
    branch when it is the fastest of its ``options.neighbours`` nearest feasible seeds there (it stands
    for a basin; a seed's time alone is a poor predictor of its basin's optimum), at most
    ``options.max_polishes`` of them, fastest first, plus the best ``options.polish_per_branch`` seeds of every
    branch. A branch whose time at a seed equals another's (the wrist flip of a spherical wrist
    does not change |dq|) is the same problem there and is polished once. The seeds ``always``
    (indices; ``auto``: the initial base) start a polish on every branch that reaches them, beyond
    the caps and the equal-time rule.
    """
    ev = prob.evaluator
    X = np.tile(prob.x0, (len(seeds), 1))
    X[:, prob.free] = seeds
    before = ev.evaluations
    ev.redundancy_screen = options.screen_seeds
    try:
        if branches == (MIXED,):
            res = ev.evaluate_many(X, branch=MIXED)
            T, names = res.time[:, None], (MIXED,)
        else:
            # every branch's time is read: with collisions checked, each must be collision-free
            res = ev.evaluate_many(X, branch="auto" if len(branches) > 1 else branches[0], every_branch=True)
            T, names = res.branch_times, res.branch_names
    finally:
        ev.redundancy_screen = False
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
        near = np.argsort(Df, axis=1)[:, 1 : options.neighbours + 1]
        basin = np.all(t[feasible][:, None] <= t[feasible][near], axis=1)
        order = feasible[np.argsort(t[feasible], kind="stable")]
        best = set(order[: options.polish_per_branch].tolist())
        for i in order:
            if i in best or i in always or basin[np.searchsorted(feasible, i)]:
                candidates.append((float(t[i]), int(i), b))
    candidates.sort(key=lambda c: c[0])
    starts: list[tuple[float, int, str]] = []
    per_branch = dict.fromkeys(names, 0)
    capped = 0  # the starts under the caps (not those of ``always``)
    for t, i, b in candidates:
        if i in always:
            starts.append((t, i, b))
            continue
        if any(j == i and abs(t - u) <= 1e-9 * t for u, j, _ in starts):
            continue
        if capped < options.max_polishes or per_branch[b] < options.polish_per_branch:
            starts.append((t, i, b))
            per_branch[b] += 1
            capped += 1
    return starts


def global_search(prob: Problem, seed: int, options: GlobalOptions, max_iterations: int, known=()):
    """Sobol seeds over the bounds on every branch, then minimax from the best of each branch.

    Args:
        known: minimax outputs ``(z, ev, iterations, history, times, message)`` of runs from the
            initial base (seed 0) polished before (``auto``): the start at seed 0 on a branch a known
            run started from is not polished again, and the known optima compete with the seeds'.
            Each is given as ``(start branch, output)``.
    """
    if not (np.all(np.isfinite(prob.lo)) and np.all(np.isfinite(prob.hi))):
        missing = [
            d
            for d, lo, hi in zip(prob.task.free, prob.lo, prob.hi, strict=True)
            if not (np.isfinite(lo) and np.isfinite(hi))
        ]
        raise TaskError(f"method global needs base.bounds for every free DOF; add bounds for {', '.join(missing)}")
    branches = prob.task.robot.branch_names if prob.task.branch == "auto" else (prob.task.branch,)
    k = prob.free.size
    # scipy.stats (about 1 s) and scipy.optimize are imported only when the global method runs
    from scipy.stats import qmc

    from .local import local_minimax as minimax

    pts = qmc.Sobol(d=k, scramble=True, seed=seed).random(options.n_seeds)
    seeds = np.vstack([prob.x0[prob.free], prob.lo + pts * (prob.hi - prob.lo)])
    always = (0,) if known and options.polish_initial_branches else ()
    starts = _polish_starts(prob, seeds, branches, options, always=always)
    if starts:
        prob.mark(starts[0][0])  # the best seed (the starts are sorted by time)
    if known:  # the initial base's polish on its branch is done already
        starts = [s for s in starts if not (s[1] == 0 and s[2] in {b for b, _ in known})]
    if not starts and not known and prob.evaluator.cell is not None:
        raise InfeasibleError(no_free_base(prob, seeds))
    if not starts and not known:
        raise InfeasibleError(
            f"no base pose among {len(seeds)} seeds inside base.bounds reaches every pose within the joint "
            "limits; widen the bounds or move the poses"
        )
    optima: list[tuple[np.ndarray, Evaluation]] = [(out[0], out[1]) for _, out in known]
    iterations = sum(out[2] for _, out in known)
    history, times = [], []
    for _, out in sorted(known, key=lambda k: k[1][1].time)[:1]:
        history, times = out[3], out[4]
    # two rounds: a short polish of every start, then a full one of the best few
    short = []
    for _, i, b in sorted(starts, key=lambda s: s[0]):
        out = minimax(prob, seeds[i], b, options.short_polish_iterations)
        if out is not None:
            prob.mark(out[1].time)
            iterations += out[2]
            short.append((out[1].time, out[0], b))
    short.sort(key=lambda s: s[0])
    for _, z_short, b in short[: options.full_polishes]:
        out = minimax(prob, z_short, b, max_iterations, options.stall_iterations_full_polish)
        if out is None:
            continue
        z, ev, it, h, t, _ = out
        prob.mark(ev.time)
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
