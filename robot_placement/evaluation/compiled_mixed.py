"""The compiled core for ``branch: mixed``: when it applies, and its results as :class:`.Evaluations`.

The kernel (numba, :mod:`.compiled_mixed_kernel`) evaluates, per base, every pose's closed-form solutions and
then the numpy path's exact mixed selection (the least task time over every solution of every pose and every
in-limit 2-pi wrap, :func:`.selection.exact_mixed`), fused; it flags every base where it cannot vouch for the
numpy path's answer, and those are evaluated again on the numpy path (:meth:`.Evaluator.evaluate_many` with
``compiled=False``). So the answers are the numpy path's to 1e-12 s, with the same statuses, per-pose branches
and limiting joints (tests/evaluation/test_compiled_mixed.py).

It applies where the compiled core does (:func:`.compiled.use_compiled`: OPW, UR and planar 2R closed forms with
one slot per branch, the paper time model, separable lanes, no obstacles, a fixed order) and the moves are the
chain of the poses (open or closed). Everything else, and every other time model, stays on the numpy path. The
default follows the compiled core's (:func:`.evaluator.default_compiled`: ``COMPILED_MIN_BASES`` and
``ROBOT_PLACEMENT_COMPILED=0``), so that a map cut into pieces (Dask) takes the same path as in one process.

Concurrency: each call allocates its own outputs; the kernel writes only its own rows of them.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

from ..jit import compile_note
from ..robot.model import MAX_WRAP_CANDIDATES, WRAP_TURNS
from .compiled import BATCH, kernel_inputs, use_compiled
from .results import MIXED

# the inputs of compiled_kernel.evaluate_bases that the mixed kernel does not read (the options, the move list)
_UNUSED = ("starts", "ends")


def use_compiled_mixed(evaluator) -> bool:
    """True when the compiled mixed core evaluates this task as the numpy path does, to rounding.

    The compiled core's conditions (:func:`.compiled.use_compiled`, the same kernels and time model), and the
    moves the chain 0-1-...-N-1, closed when the task is a cycle (the kernel's programmes run along it).
    """
    task = evaluator.task
    N = len(task.poses)
    chain = [(i, i + 1) for i in range(N - 1)] + ([(N - 1, 0)] if task.cycle else [])
    return use_compiled(evaluator, "auto") and list(task.moves) == chain


def full_programme_applies(evaluator) -> bool:
    """True when the kernel's candidates of a pose are ``Robot.wrap_candidates``' (the same ones, in its order).

    Then the kernel runs the numpy path's programme over every combination (:func:`.dp.select_wraps`) itself
    where more than ``MAX_JOINT_LANES`` lanes wind. That holds when every lane's range holds (-pi, pi] (each
    solution's principal value is inside, the centre of its window), its shifts are within ``WRAP_TURNS`` turns
    of it and their product is at most ``MAX_WRAP_CANDIDATES`` (no window is cut).
    """
    robot, lanes = evaluator.task.robot, evaluator.lanes
    j = lanes.joint
    return bool(
        np.all(robot.urdf_lower[j] <= -np.pi)
        and np.all(robot.urdf_upper[j] >= np.pi)
        and np.all(np.abs(lanes.k[lanes.k_ok]) <= WRAP_TURNS)
        and np.prod(lanes.k_ok.sum(axis=1), dtype=float) <= MAX_WRAP_CANDIDATES
    )


def run_mixed_kernel(evaluator, X: np.ndarray):
    """:func:`.compiled_mixed_kernel.evaluate_mixed` over bases X (M, 6).

    Returns:
        time (M,) [s], move_times (M, moves) [s], limiting (M, moves), labels (M, N) branch index or -1,
        flagged (M,) bool (the numpy path must evaluate them again), ik_reach (M,) bool.
    """
    inputs = {k: v for k, v in kernel_inputs(evaluator).items() if k not in _UNUSED}
    M, N, nm = len(X), len(evaluator.task.poses), len(evaluator.task.moves)
    time = np.empty(M)
    move = np.empty((M, nm))
    lim = np.empty((M, nm), dtype=np.int64)
    labels = np.empty((M, N), dtype=np.int64)
    flag = np.empty(M, dtype=np.int64)
    ik_reach = np.empty(M, dtype=np.int64)
    X = np.ascontiguousarray(X, dtype=float)
    import numba

    from .compiled_mixed_kernel import evaluate_mixed  # numba: imported and compiled on first use

    note = compile_note("the mixed evaluation core") if getattr(evaluate_mixed, "signatures", None) == [] else None
    with note if note is not None else nullcontext():
        evaluate_mixed(
            X=X,
            **inputs,
            out_time=time,
            out_move=move,
            out_lim=lim,
            out_labels=labels,
            out_flag=flag,
            out_ik_reach=ik_reach,
            n_blocks=8 * numba.get_num_threads(),
            full_ok=full_programme_applies(evaluator),
        )
    return time, move, lim, labels, flag.astype(bool), ik_reach.astype(bool)


def evaluate_mixed_compiled(evaluator, X: np.ndarray, progress=None, memory_budget: int | None = None):
    """:meth:`.Evaluator.evaluate_many` with ``branch="mixed"`` through the compiled core (same fields).

    The bases go in batches of ``BATCH`` for the progress calls (the kernel's scratch is one base's per
    thread, so memory is the results'). Flagged bases are evaluated again on the numpy path.
    """
    from .results import Evaluations

    task, robot = evaluator.task, evaluator.task.robot
    names = robot.branch_names
    M, N, nm = len(X), len(task.poses), len(task.moves)
    time = np.empty(M)
    move = np.empty((M, nm))
    lim = np.empty((M, nm), dtype=np.int64)
    labels = np.empty((M, N), dtype=np.int64)
    flag = np.empty(M, dtype=bool)
    ik_reach = np.empty(M, dtype=bool)
    for a in range(0, M, BATCH):
        sl = slice(a, min(a + BATCH, M))
        time[sl], move[sl], lim[sl], labels[sl], flag[sl], ik_reach[sl] = run_mixed_kernel(evaluator, X[sl])
        if progress is not None:
            progress(sl.stop)
    evaluator.evaluations += int(M - flag.sum())
    reachable = np.isfinite(time)
    text = np.array([*names, ""], dtype=object)  # label -1 is ""
    pose_branches = text[np.where(reachable[:, None], labels, -1)]
    chosen = np.where(reachable, MIXED, "").astype(object)
    limited = ik_reach & ~reachable
    singular = np.zeros(M, dtype=bool)  # a pose near a singularity is flagged: the numpy path settles it
    out = Evaluations(
        X, time, reachable, chosen, pose_branches, lim, move, singular, evaluator.solver.name, (),
        np.zeros((M, 0)), None, limited=limited,
    )  # fmt: skip
    if flag.any():
        at = np.nonzero(flag)[0]
        ref = evaluator.evaluate_many(X[at], branch=MIXED, memory_budget=memory_budget, compiled=False)
        for name in ("time", "reachable", "branch", "pose_branches", "limiting_joint", "move_times", "singular"):
            getattr(out, name)[at] = getattr(ref, name)
        out.limited[at] = ref.limited
    return out
