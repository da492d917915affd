"""The cell on the compiled core: IK, selection and time from the kernels, then the collision checks best first.

For a task with obstacles (or self-collision on) and one branch or ``auto`` on a closed form the compiled core
has (:func:`.compiled.use_compiled` apart from the cell), :meth:`.Evaluator.evaluate_many` sends large batches
here instead of the numpy path: the compiled core's kernel (:func:`.compiled_kernel.evaluate_bases`, keeping
what the obstacle-free call throws away) gives every option's time and chosen configurations at every base (the
obstacle-free compiled call's numbers, bit for bit: the same kernel), and :func:`.cell.check_options` checks
them lazily, best first, as the numpy path does (a colliding option gets time inf, the next fastest is checked).

The numpy path of :mod:`.evaluator` stays the reference: the bases the kernel flags (a decision that could go
either way by rounding, see :mod:`.compiled_kernel`, and a base with no option where an IK solution's FK check is
not passed by a wide margin, so that ``unreachable`` and ``joint limit`` could be told apart wrongly) are
evaluated there. The rest agree with
the numpy path's answers to rounding (1e-12 s), the same statuses, branches and pairs, as the obstacle-free
compiled core does (tests/cell/test_cell_compiled.py).
"""

from __future__ import annotations

import numpy as np

from . import cell as cell_checks
from .arrays import argmax_short, reduce_short
from .compiled import run_kernel, use_compiled
from .results import Evaluations, Option

BATCH = 4096  # bases per kernel call, at most
Q_BYTES = 64 * 2**20  # [bytes] bound on a call's (bases, options, poses, joints) configurations array


def use_cell_compiled(evaluator, branch: str) -> bool:
    """True when a task with a cell can take this path: the compiled core applies to it but for the cell."""
    cell = evaluator.cell
    return (
        cell is not None
        and not getattr(evaluator.solver, "redundant", False)
        and use_compiled(evaluator, branch, cell_ok=True)
    )


def run_cell_kernel(evaluator, X: np.ndarray, searched: tuple[str, ...]):
    """The compiled core's kernel over bases X (M, 6) for the options ``searched``, keeping the configurations.

    Returns:
        times (M, B) [s] inf where unreachable, configurations (M, B, N, nv) URDF [rad], flagged (M,) bool,
        and (M,) bool: at a base with no option, every pose has an IK solution (the status ``joint limit``).
    """
    N, nv = len(evaluator.task.poses), evaluator.task.robot.nv
    q = np.empty((len(X), len(searched), N, nv))
    times, _, _, _, reach, flag = run_kernel(evaluator, X, searched, out_q=q)
    return times, q, flag, reach


def evaluate_cell_compiled(evaluator, X: np.ndarray, branch: str, progress=None, memory_budget: int | None = None):
    """:meth:`.Evaluator.evaluate_many` for a task with a cell through the compiled core (same fields and numbers).

    Args:
        X: the bases [m, rad], shape (M, 6); branch: a branch name or ``auto``.
    """
    from .wraps import to_controller

    task, robot, cell = evaluator.task, evaluator.task.robot, evaluator.cell
    tm = task.time_model
    names = robot.branch_names
    searched = tuple(names) if branch == "auto" else (branch,)
    M, N, nm = len(X), len(task.poses), len(task.moves)
    time = np.full(M, np.inf)
    chosen = np.full(M, "", dtype=object)
    pose_branches = np.full((M, N), "", dtype=object)
    limiting = np.full((M, nm), -1, dtype=int)
    move_times = np.full((M, nm), np.inf)
    singular = np.zeros(M, dtype=bool)
    branch_times = np.full((M, len(searched)), np.inf)
    collides = np.zeros(M, dtype=bool)
    limited = np.zeros(M, dtype=bool)
    redo = np.zeros(M, dtype=bool)
    starts = np.array([i for i, _ in task.moves], dtype=int)
    ends = np.array([j for _, j in task.moves], dtype=int)
    batch = max(1, min(BATCH, Q_BYTES // (8 * len(searched) * N * robot.nv)))
    for a in range(0, M, batch):
        sl = slice(a, min(a + batch, M))
        times, q, flag, solved = run_cell_kernel(evaluator, X[sl], searched)
        none = ~np.isfinite(times).any(axis=1)  # unreachable, or joint limits where every pose is solved
        redo[sl] = flag
        limited[sl] = none & solved & ~flag
        at = np.nonzero(~(flag | none))[0]
        if len(at):
            m = len(at)
            labels = [np.full((m, N), names.index(b)) for b in searched]
            options = {
                b: Option(times[at, i].copy(), q[at, i], labels[i], np.zeros((m, N), bool), np.zeros(m, bool))
                for i, b in enumerate(searched)
            }
            verdict = cell_checks.check_options(
                cell, task, X[sl][at], options, evaluator._pick, branch, False, False,
                np.zeros((m, N), dtype=int), np.ones(m, dtype=bool),
            )  # fmt: skip
            first, singles = evaluator._pick(options, branch)
            t = np.array([options[b].time for b in singles])[first, np.arange(m)]
            qc = np.array([options[b].q for b in singles])[first, np.arange(m)]  # (m, N, nv)
            ok = np.isfinite(t)
            rows = np.arange(sl.start, sl.stop)[at]
            time[rows] = t
            chosen[rows] = np.where(ok, np.array(singles, dtype=object)[first], "")
            pose_branches[rows] = np.where(ok[:, None], chosen[rows][:, None], "")
            for col, b in enumerate(searched):
                branch_times[rows, col] = options[b].time
            Q = to_controller(qc, robot.C)
            jt = tm.joint_times(Q[:, ends] - Q[:, starts])  # (m, moves, nv)
            limiting[rows] = np.where(ok[:, None], argmax_short(jt, 2), -1)
            move_times[rows] = np.where(ok[:, None], reduce_short(np.maximum, jt, 2) + tm.move_overhead_s, np.inf)
            collides[rows] = verdict.collides
        if progress is not None:
            progress(sl.stop)
    evaluator.evaluations += int(M - redo.sum())
    out = Evaluations(
        X, time, np.isfinite(time), chosen, pose_branches, limiting, move_times, singular, evaluator.solver.name,
        searched, branch_times, None, collides, limited=limited,
    )  # fmt: skip
    if redo.any():
        at = np.nonzero(redo)[0]
        ref = evaluator.evaluate_many(X[at], branch=branch, memory_budget=memory_budget, compiled=False)
        for name in ("time", "reachable", "branch", "pose_branches", "limiting_joint", "move_times", "singular"):
            getattr(out, name)[at] = getattr(ref, name)
        out.branch_times[at] = ref.branch_times
        out.collides[at] = ref.collides
        out.limited[at] = ref.limited
    return out
