"""The entry point :func:`optimize`: checks the arguments, runs one method on one BLAS thread."""

from __future__ import annotations

import time as _time

import numpy as np
import pinocchio as pin

from ..exceptions import InfeasibleError, TaskError
from ..parallel import single_blas_thread
from ..poses import pose_from_vector, vector_from_pose
from ..task import Task
from . import auto
from .global_ import GlobalOptions, global_search
from .paper import paper_descent
from .problem import METHODS, OptimizationResult, Problem, improvement_pct, respects_margin


def optimize(
    task: Task,
    method: str = "auto",
    *,
    base: pin.SE3 | None = None,
    seed: int = 0,
    min_manipulability: float | None = None,
    alpha: float = 1e4,
    dof_alpha_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3),
    n_seeds: int | None = None,
    polish_per_branch: int | None = None,
    max_iterations: int | None = None,
    tolerance: np.ndarray | None = None,
    robust: bool | None = None,
) -> OptimizationResult:
    """Find the base pose that minimizes the task time.

    Args:
        task: the task; ``task.free`` and ``task.bounds`` say which base DOFs move and how far.
        method: ``"auto"`` (default: ``global`` with fewer seeds when every free DOF has bounds, else
            ``minimax`` from the initial base on every branch it reaches; :mod:`.auto`), ``"minimax"``
            (local, on the initial base's branch), ``"paper"`` (eq. 7) or ``"global"``.
        base: initial base pose; None for ``task.base``.
        seed: seed of the global method's Sobol sequence.
        min_manipulability: singularity margin, the least Yoshikawa manipulability
            ``sqrt(det(J J^T))`` of the task Jacobian allowed at any pose
            (planar arm: ``l1 l2 |sin q2|`` [m^2]); None for no margin.
        alpha: the paper's initial step (eq. 7) in mm^2/s (a gradient in s/mm times alpha is mm).
        dof_alpha_scale: per-DOF factors on alpha for x y z w p r (small for
            orientation, so that it stays nearly fixed, as in the paper).
        n_seeds: global: number of Sobol seeds; None for 256 (``auto``: 128).
        polish_per_branch: global: seeds polished per IK branch; None for 2 (``auto``: 0, the basins only).
        max_iterations: iteration cap of the local methods; None for 1000 accepted
            steps (paper) or 200 SLSQP iterations (minimax and each global polish).
        tolerance: half-widths of the installation tolerance box (x, y, z, w, p, r) [m, rad]
            (:func:`robot_placement.robustness.tolerance_vector`); None for ``task.tolerance``
            (default +-5 mm / +-0.5 deg). The result's ``robustness`` is computed over it.
        robust: minimize the certified worst case over the box (:mod:`.robust`, after the
            method's nominal optimum); None for ``task.robust``.

    Raises:
        InfeasibleError: no base inside the bounds reaches every pose (global),
            or the initial base cannot (paper, minimax); with ``robust``, no base found keeps every
            base of its tolerance box usable ("the tightest is ...").
        TaskError: unknown method, empty ``free``, missing bounds for global; a tolerance wider than
            ``base.bounds``; ``robust`` without free DOFs or without a tolerance.
    """
    # SLSQP's LAPACK calls round differently with 1 and 2 BLAS threads (its iterates, and so the
    # base found, then differ in their last bits, and a degenerate optimum moves): every optimizer
    # runs on one BLAS thread, so that a laptop, a CI runner and a Dask worker give the same bits
    with single_blas_thread():
        try:
            return _with_robustness(
                task,
                tolerance,
                robust,
                _optimize,
                (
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
                ),
            )
        except InfeasibleError as e:
            if min_manipulability is None:
                raise
            raise e.reworded(f"{e}; {auto.margin_text(task, base, min_manipulability)}") from None


def _with_robustness(task: Task, tolerance, robust, run, args) -> OptimizationResult:
    """``run(*args)``, then the robust search (``robust``) or the robustness of its optimum."""
    from dataclasses import replace

    from ..robustness import check_tolerance, task_tolerance

    robust = task.robust if robust is None else bool(robust)
    delta = task_tolerance(task) if tolerance is None else np.asarray(tolerance, float)
    if robust and not task.free:
        raise TaskError("--robust (base.robust) needs free DOFs to move; name them in base.free (x y z w p r)")
    if robust and not np.any(delta > 0):
        raise TaskError("--robust needs a tolerance: give base.tolerance (or --tolerance) with a positive half-width")
    if robust or tolerance is not None or task.tolerance is not None:
        check_tolerance(task, delta)
    t_start = _time.perf_counter()
    result = run(*args)
    if not robust:
        from ..robustness import robustness

        rb = robustness(task, result.optimal, delta)
        return replace(result, robustness=rb)
    from .robust import robust_search

    prob = Problem(task, vector_from_pose(result.base), None)
    z, ev, rb, count, message = robust_search(prob, list(result.local_optima), delta)
    return replace(
        result,
        optimal=ev,
        base=pose_from_vector(prob.full(z)),
        improvement_pct=improvement_pct(result.initial, ev),
        branch=ev.branch,
        evaluations=result.evaluations + prob.evaluator.evaluations + count,
        wall_time_s=_time.perf_counter() - t_start,
        message=f"{result.message}; {message} (nominal optimum {result.optimal.time:.6g} s)",
        robustness=rb,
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
    prob = Problem(task, x0, min_manipulability)
    z0 = x0[prob.free]
    requested = method
    if method == "auto":
        method = "global" if auto.has_bounds(prob) else "minimax"
    initial = prob.evaluate(z0, task.branch, gradient=True) if task.branch != "auto" else None
    if task.branch == "auto":
        initial = prob.evaluate(z0, "auto", gradient=True)
    if initial is None and method != "global" and prob.evaluator.cell is not None:
        from ..collision import no_free_base

        raise InfeasibleError("at the initial base: " + no_free_base(prob, z0[None]) + "; or use --method global")
    if initial is None and method != "global":
        raise InfeasibleError(
            "the initial base does not reach every pose within the joint limits; "
            "move base.initial or use --method global"
        )
    initial_ok = respects_margin(prob, initial)
    if method == "paper" and not initial_ok:
        raise InfeasibleError(
            "the initial base violates the singularity margin, and the paper's descent only takes feasible "
            "steps; use --method minimax or global"
        )
    optima = None
    if max_iterations is None:
        max_iterations = 1000 if method == "paper" else 200
    if requested == "auto" and method == "minimax":
        out = auto.best_branch_run(prob, z0, auto.reachable_branches(prob, z0), max_iterations)
        if out is None:
            raise InfeasibleError("no iterate from the initial base keeps the singularity margin; try --method global")
    elif method == "paper":
        out = paper_descent(prob, initial.branch, alpha, np.asarray(dof_alpha_scale, float), max_iterations)
    elif method == "minimax":  # as asked
        from .local import local_minimax  # scipy.optimize is imported only when minimax runs

        out = local_minimax(prob, z0, initial.branch, max_iterations)
        if out is None:
            raise InfeasibleError("no iterate from the initial base keeps the singularity margin; try --method global")
    else:
        from dataclasses import replace

        defaults = auto.auto_global(prob) if requested == "auto" else GlobalOptions()
        options = replace(
            defaults,
            n_seeds=defaults.n_seeds if n_seeds is None else n_seeds,
            polish_per_branch=defaults.polish_per_branch if polish_per_branch is None else polish_per_branch,
        )
        # auto: minimax from the initial base first, as method minimax runs it (auto is never slower)
        known = auto.initial_run(prob, z0, initial, max_iterations) if requested == "auto" else ()
        *out, optima = global_search(prob, seed, options, max_iterations, known)
        if known:
            out[5] += ", and minimax from the initial base"
    z, ev, iterations, history, times, message = out
    if initial_ok and ev.time > initial.time:
        z, ev, message = z0, initial, message + "; no improvement on the initial base"
    local = tuple(e for _, e in optima) if optima else (ev,)
    evaluations, gradient_evaluations = prob.evaluator.evaluations, prob.evaluator.gradient_evaluations
    wall_time_s = _time.perf_counter() - t_start
    # the notes: measured after the run's own counts and wall time, so that these stay the method's
    flat = auto.flat_dofs(prob, z, ev) if method == "global" else []
    if optima:
        local = auto.distinct_optima(list(local), prob.free, flat)
        if flat:
            message = f"{len(local)} distinct local optima ({message})"
    notes = [n for n in (auto.flat_note(prob, flat),) if n] + auto.bound_notes(prob, z, ev, flat)
    if requested == "minimax" and task.branch == "auto":
        note = auto.faster_branch_note(task, x0, min_manipulability, ev, max_iterations)
        notes += [note] if note else []
    return OptimizationResult(
        method=method,
        initial=initial,
        optimal=ev,
        base=pose_from_vector(prob.full(z)),
        improvement_pct=improvement_pct(initial, ev),
        branch=ev.branch,
        iterations=iterations,
        evaluations=evaluations,
        gradient_evaluations=gradient_evaluations,
        wall_time_s=wall_time_s,
        history=np.array([prob.full(h) for h in history]),
        history_times=np.array(times),
        local_optima=local,
        message=message,
        task=task,
        notes=tuple(notes),
        requested_method=requested,
        convergence=np.array(prob.trace, dtype=float).reshape(-1, 2) if method == "global" else None,
    )
