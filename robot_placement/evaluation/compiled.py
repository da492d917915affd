"""The compiled evaluation core: when it applies, its inputs, and its results as :class:`.Evaluations`.

The kernels (numba) live in :mod:`.compiled_kernel`: per base the closed-form IK of every pose, the FK
check, the branch labels, the in-limit 2-pi wraps, the selection of each option and the time model,
fused (no (bases x poses x slots x joints) array). The numpy path of :mod:`.evaluator` stays the
reference: the kernel flags every base where it cannot vouch for the numpy path's answer (near a
limit, a singularity, a winding lane; see :mod:`.compiled_kernel`), and those bases are evaluated
again on the numpy path. The results agree with the numpy path's to rounding (1e-12 s, tested in
tests/evaluation/test_compiled.py); it is the default of ``evaluate_many`` where :func:`use_compiled` holds, and
``evaluate_many(..., compiled=False)`` forces the numpy path.

:func:`use_compiled` is the one predicate that sends a task to this core; a feature the kernel does
not model (obstacles, a free visiting order, another IK family or time model) adds a condition there.

Concurrency: each call allocates its own outputs; the kernel writes only its own rows of them and
reads the shared inputs, and numba's thread pool runs one parallel loop per call (its launch is
serialized across Python threads by numba's threading layer), so concurrent callers are safe.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

from ..jit import compile_note
from .results import MIXED
from .wraps import TOL

BATCH = 16384  # bases per kernel call (progress granularity; the kernel itself needs no batches)


IK_KINDS = {"opw": 0, "ur": 1, "planar2r": 2}  # the closed forms the kernel has (compiled_kernel._solve)
SPACES = {"opw": "pose", "ur": "pose", "planar2r": "planar"}  # the task space each is written for


def use_compiled(evaluator, branch: str, cell_ok: bool = False) -> bool:
    """True when the compiled core evaluates this task as the numpy path does, to rounding (the one gate).

    Conditions: a closed form the kernel has (OPW, UR family, planar 2R) with a slot map that gives every
    branch one slot, in its task space, the paper time model (eq. 1-2), separable lanes, one branch or
    ``auto`` (not ``mixed``), no obstacles or self-collision, a fixed visiting order. Where it holds the
    core is the default of :meth:`.Evaluator.evaluate_many`: its answers are the numpy path's to 1e-12 s
    (the same statuses, branches and limiting joints), not always bit for bit (the two paths' libm
    differ by an ulp), see tests/evaluation/test_compiled.py. ``cell_ok``: a task with a cell passes too
    (:mod:`.cell_compiled` checks the kernel's configurations for collisions).
    """
    solver, task = evaluator.solver, evaluator.task
    robot = task.robot
    name = getattr(solver, "name", "")
    label_map = getattr(solver, "label_map", None)
    return (
        name in IK_KINDS
        and label_map is not None
        and sorted(label_map.tolist()) == list(range(len(robot.branch_names)))
        and robot.task_space == SPACES[name]
        and getattr(task.time_model, "kind", "") == "paper"
        and evaluator.lanes.separable
        and branch != "mixed"
        and len(task.poses) >= 2
        and (cell_ok or evaluator.cell is None)  # collisions: .cell_compiled; a free order: the numpy path
        and evaluator.free_order is None
    )


def _geometry(solver) -> np.ndarray:
    """The closed form's parameters as the kernel reads them (:func:`.compiled_kernel._solve`)."""
    g = solver.params
    if solver.name == "planar2r":
        return np.array([*g.origin, g.l1, g.l2, g.phi1, g.phi2, *g.signs], dtype=float)
    if solver.name == "opw":
        lengths, T_base, T_flange = [g.a1, g.a2, g.b, g.c1, g.c2, g.c3, g.c4], g.T_base_opw, g.T_flange_tip
    else:  # ur
        lengths, T_base, T_flange = [g.d1, g.a2, g.a3, g.d4, g.d5, g.d6, 0.0], g.T_base_ur, g.T_flange_tip
    return np.concatenate(
        [lengths, g.offsets, g.signs, T_base[:3, :3].ravel(), T_base[:3, 3], T_flange[:3, :3].ravel(), T_flange[:3, 3]]
    ).astype(float)


# -- the evaluator's side ----------------------------------------------------------------------------------


def kernel_inputs(evaluator) -> dict:
    """The constant inputs of :func:`.compiled_kernel.evaluate_bases` for a task (built per call: no module cache)."""
    task, robot, solver = evaluator.task, evaluator.task.robot, evaluator.solver
    geo = _geometry(solver)
    kinds = {"joint_sign": 0, "shoulder": 1, "elbow": 2}
    tests = np.array(
        [
            [
                kinds[t.type],
                t.joints[0] - 1,
                t.joints[1] - 1 if len(t.joints) > 1 else 0,
                (t.point - 1) if t.point is not None else 0,
            ]
            for t in robot.branch_tests
        ],
        dtype=np.int64,
    ).reshape(-1, 4)
    ch, lanes = robot.chain, evaluator.lanes
    return {
        "Rw": np.array([P.rotation for P in task.poses]),
        "pw": np.array([P.translation for P in task.poses]),
        "geo": geo,
        "chain_R": np.ascontiguousarray(ch.place_R),
        "chain_p": np.ascontiguousarray(ch.place_p),
        "axes": np.ascontiguousarray(ch.axes, dtype=float),
        "K": np.ascontiguousarray(ch._K),
        "K2": np.ascontiguousarray(ch._K2),
        "revolute": np.ascontiguousarray(ch.revolute, dtype=np.bool_),
        "tip_joint": int(ch.tip_joint),
        "tip_R": np.ascontiguousarray(ch.tip_R),
        "tip_p": np.ascontiguousarray(ch.tip_p),
        "reach": float(ch.reach),
        "tests": tests,
        "label_map": np.ascontiguousarray(solver.label_map, dtype=np.int64),
        "C": np.ascontiguousarray(robot.C, dtype=float),
        "fixed_k": np.ascontiguousarray(lanes.fixed_k, dtype=np.int64),
        "lane_joint": np.ascontiguousarray(lanes.joint, dtype=np.int64),
        "lane_ctrl": np.ascontiguousarray(lanes.ctrl, dtype=np.int64),
        "lane_sign": np.ascontiguousarray(lanes.sign, dtype=float),
        "lane_k": np.ascontiguousarray(lanes.k, dtype=np.int64).reshape(len(lanes.joint), -1),
        "lane_k_ok": np.ascontiguousarray(lanes.k_ok, dtype=np.bool_).reshape(len(lanes.joint), -1),
        "lo_u": robot.urdf_lower - TOL,
        "hi_u": robot.urdf_upper + TOL,
        "lo_c": robot.lower - TOL,
        "hi_c": robot.upper + TOL,
        "accel": np.ascontiguousarray(task.time_model.accel, dtype=float) * np.ones(robot.nv),
        "overhead": float(task.time_model.move_overhead_s),
        "starts": np.array([i for i, _ in task.moves], dtype=np.int64),
        "ends": np.array([j for _, j in task.moves], dtype=np.int64),
        "cycle": bool(task.cycle),
        "w_singular": float(evaluator._w_singular),
        "ik_kind": IK_KINDS[solver.name],
        "planar": robot.task_space == "planar",
    }


def run_kernel(evaluator, X: np.ndarray, searched: tuple[str, ...], out_q: np.ndarray | None = None):
    """:func:`.compiled_kernel.evaluate_bases` over bases X (M, 6) for the options ``searched`` (branch names).

    Args:
        out_q: None, or (M, B, N, nv) float: written with each option's configurations, URDF [rad] (the rows
            of options with a finite time only are meaningful).

    Returns:
        times (M, B) [s], move_times (M, moves) [s], limiting (M, moves), pick (M,) option index or -1,
        ik_reach (M,) bool: at an unflagged base with no option, every pose has an IK solution (joint limits
        aside: the status ``joint limit``), and flagged (M,) bool: the bases the numpy path must evaluate again.
    """
    names = evaluator.task.robot.branch_names
    inputs = kernel_inputs(evaluator)
    label_map = inputs["label_map"]
    option_slots = np.array([int(np.nonzero(label_map == names.index(b))[0][0]) for b in searched], dtype=np.int64)
    M, nm = len(X), len(inputs["starts"])
    times = np.empty((M, len(searched)))
    move = np.empty((M, nm))
    lim = np.empty((M, nm), dtype=np.int64)
    pick = np.empty(M, dtype=np.int64)
    flag = np.empty(M, dtype=np.int64)
    reach = np.empty(M, dtype=np.int64)
    X = np.ascontiguousarray(X, dtype=float)
    import numba

    from .compiled_kernel import evaluate_bases  # numba: imported and compiled on first use

    with compile_note("the evaluation core") if getattr(evaluate_bases, "signatures", None) == [] else nullcontext():
        evaluate_bases(
            X=X,
            option_slots=option_slots,
            **inputs,
            out_times=times,
            out_move=move,
            out_lim=lim,
            out_pick=pick,
            out_flag=flag,
            out_reach=reach,
            out_q=np.empty((0, 0, 0, 0)) if out_q is None else out_q,
            n_blocks=8 * numba.get_num_threads(),
        )
    return times, move, lim, pick, reach.astype(bool), flag.astype(bool)


def evaluate_compiled(evaluator, X: np.ndarray, branch: str, progress=None, memory_budget: int | None = None):
    """:meth:`.Evaluator.evaluate_many` through the compiled core (same fields, same numbers to rounding).

    The kernel keeps one base's scratch per thread, so memory is the results' only; the bases go in
    batches of ``BATCH`` for the progress calls. Flagged bases are evaluated again on the numpy path.
    """
    from .results import Evaluations

    task, robot = evaluator.task, evaluator.task.robot
    names = robot.branch_names
    searched = tuple(names) if branch == "auto" else (branch,)
    M, N = len(X), len(task.poses)
    nm = len(task.moves)
    times = np.empty((M, len(searched)))
    move = np.empty((M, nm))
    lim = np.empty((M, nm), dtype=np.int64)
    pick = np.empty(M, dtype=np.int64)
    flag = np.empty(M, dtype=bool)
    limited = np.empty(M, dtype=bool)  # no option, every pose solved: ``joint limit``
    for a in range(0, M, BATCH):
        sl = slice(a, min(a + BATCH, M))
        times[sl], move[sl], lim[sl], pick[sl], limited[sl], flag[sl] = run_kernel(evaluator, X[sl], searched)
        if progress is not None:
            progress(sl.stop)
    evaluator.evaluations += int(M - flag.sum())
    codes = np.array([names.index(b) for b in searched])
    chosen_code = np.where(pick >= 0, codes[np.maximum(pick, 0)], -1)
    time_ = np.where(pick >= 0, times[np.arange(M), np.maximum(pick, 0)], np.inf)
    text = np.array([*names, MIXED, ""], dtype=object)  # code -1 is ""
    chosen = text[chosen_code]
    pose_branches = np.repeat(chosen[:, None], N, axis=1)
    singular = np.zeros(M, dtype=bool)  # a singular pose is flagged: the numpy path settles it
    out = Evaluations(
        X, time_, np.isfinite(time_), chosen, pose_branches, lim, move, singular, evaluator.solver.name, searched,
        times, None, limited=limited,
    )  # fmt: skip
    if flag.any():
        at = np.nonzero(flag)[0]
        ref = evaluator.evaluate_many(X[at], branch=branch, memory_budget=memory_budget, compiled=False)
        for name in ("time", "reachable", "branch", "pose_branches", "limiting_joint", "move_times", "singular"):
            getattr(out, name)[at] = getattr(ref, name)
        out.branch_times[at] = ref.branch_times
        out.limited[at] = ref.limited
    return out
