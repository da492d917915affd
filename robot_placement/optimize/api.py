"""The entry point :func:`optimize`: checks the arguments, runs one method on one BLAS thread."""

from __future__ import annotations

import time as _time

import numpy as np
import pinocchio as pin

from ..exceptions import InfeasibleError, TaskError
from ..parallel import single_blas_thread
from ..poses import pose_from_vector, vector_from_pose
from ..task import Task
from .global_ import GlobalOptions, global_search
from .paper import paper_descent
from .problem import METHODS, OptimizationResult, Problem, improvement_pct, respects_margin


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
    prob = Problem(task, x0, min_manipulability)
    z0 = x0[prob.free]
    initial = prob.evaluate(z0, task.branch, gradient=True) if task.branch != "auto" else None
    if task.branch == "auto":
        initial = prob.evaluate(z0, "auto", gradient=True)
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
    if method == "paper":
        out = paper_descent(prob, initial.branch, alpha, np.asarray(dof_alpha_scale, float), max_iterations)
    elif method == "minimax":
        from .minimax import minimax  # scipy.optimize is imported only when minimax runs

        out = minimax(prob, z0, initial.branch, max_iterations)
        if out is None:
            raise InfeasibleError("no iterate from the initial base keeps the singularity margin; try --method global")
    else:
        *out, optima = global_search(prob, seed, GlobalOptions(n_seeds, polish_per_branch), max_iterations)
    z, ev, iterations, history, times, message = out
    if initial_ok and ev.time > initial.time:
        z, ev, message = z0, initial, message + "; no improvement on the initial base"
    local = tuple(e for _, e in optima) if optima else (ev,)
    return OptimizationResult(
        method=method,
        initial=initial,
        optimal=ev,
        base=pose_from_vector(prob.full(z)),
        improvement_pct=improvement_pct(initial, ev),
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
