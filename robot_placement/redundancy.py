"""The redundancy of 7-joint arms as a choice of the task: the arm angle of every pose that minimizes the time.

A 7R SRS arm (:mod:`robot_placement.ik.srs`) reaches a tip pose with a one-parameter family of
configurations, the arm angle psi (Shimizu et al. 2008), times 8 discrete solutions. The user chooses
the arm angles as freely as the base, so the task time of a base is

    t(x_b) = min over (family_k, psi_k) of  sum over moves (a, b) of  max_i t_i(|q_i(b) - q_i(a)|)

(the time model of the task, eq. 1-2 summed). It is computed in two stages per option (a branch for
every pose, or ``mixed``):

1. **Grid**: every pose's solutions at ``n_psi`` sampled arm angles (the solver's slots) and a dynamic
   programme over the pose sequence, as for the discrete branches of a 6R arm (a cycle keeps its start
   slot in the state; for more than ``CYCLE_STARTS`` slots a pose, the starts are every k-th slot).
2. **Polish**: on each pose's family, a local grid of ``LOCAL`` arm angles spanning +-h around the
   current one and the same dynamic programme over those (all poses at once: it follows the moves'
   coupling, which a coordinate descent would not); the span shrinks 4x per level, from the grid's
   spacing down to ``PSI_TOL``. The time is then the minimum over arm angles to that resolution, so it is
   continuous in the base wherever the optimum moves continuously (away from joint limits, where it can
   switch family or basin at equal times).
"""

from __future__ import annotations

import numpy as np

from .ik.srs import arm_angle_grid
from .wraps import along_path, candidates

CYCLE_STARTS = 24  # start slots of a cycle's dynamic programme
LOCAL = 9  # arm angles per pose in a polish level
PSI_TOL = 1e-5  # [rad] the finest spacing of the polish
MAX_LEVELS = 40  # local grids per polish, at most
POLISH_BATCH = 4096  # solutions per polish batch
DP_VALUES = 2_000_000  # joint values per batch of the dynamic programme's move costs


def _move_costs(time_model, Qa, oka, Qb, okb) -> np.ndarray:
    """Move times [s] between states a (M, A, nv) and b (M, B, nv): shape (M, A, B); inf where invalid."""
    d = Qb[:, None, :, :] - Qa[:, :, None, :]
    t = time_model.joint_times(d).max(axis=-1)
    return np.where(oka[:, :, None] & okb[:, None, :], t, np.inf)


def chain_dp(time_model, Q: np.ndarray, ok: np.ndarray, cycle: bool, starts: np.ndarray | None = None):
    """The state of each pose minimizing the summed move times, for M bases.

    Args:
        Q: controller angles of each pose's states [rad], shape (M, N, K, nv).
        ok: which states exist, shape (M, N, K).
        cycle: a move from the last pose back to the first closes the task.
        starts: for a cycle, the states of pose 1 tried as the start (None: all).

    Returns:
        states (M, N) and the time of the moves [s] (M,) (inf where no sequence exists), without overheads.
    """
    M, N, K, _ = Q.shape
    s0 = np.arange(K) if starts is None or not cycle else starts
    if cycle:
        best = np.where(s0[None, :, None] == np.arange(K)[None, None, :], 0.0, np.inf)
        best = np.where(ok[:, 0, None, :], best, np.inf)  # (M, S0, K)
    else:
        best = np.where(ok[:, 0], 0.0, np.inf)[:, None, :]  # (M, 1, K)
    back = []
    for k in range(N - 1):
        c = _move_costs(time_model, Q[:, k], ok[:, k], Q[:, k + 1], ok[:, k + 1])  # (M, K, K)
        tot = best[:, :, :, None] + c[:, None, :, :]
        b = np.argmin(tot, axis=2)
        back.append(b)
        best = np.take_along_axis(tot, b[:, :, None, :], axis=2)[:, :, 0, :]
    if cycle:
        close = _move_costs(time_model, Q[:, N - 1], ok[:, N - 1], Q[:, 0][:, s0], ok[:, 0][:, s0])  # (M, K, S0)
        best = best + np.swapaxes(close, 1, 2)
    flat = best.reshape(M, -1)
    pick = np.argmin(flat, axis=1)
    total = flat[np.arange(M), pick]
    i0, cur = np.divmod(pick, K)
    out = np.zeros((M, N), dtype=int)
    out[:, N - 1] = cur
    for k in range(N - 1, 0, -1):
        cur = back[k - 1][np.arange(M), i0, cur]
        out[:, k - 1] = cur
    return out, total


def _is_cycle(task) -> bool:
    N = len(task.poses)
    return len(task.moves) == N and N > 1 and tuple(task.moves[-1]) == (N - 1, 0)


def _limits_ok(robot, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Controller angles of u (..., nv) and whether u is inside the URDF and controller limits."""
    Q = u @ robot.C.T
    ok = np.all((u >= robot.urdf_lower - 1e-9) & (u <= robot.urdf_upper + 1e-9), axis=-1)
    ok &= np.all((Q >= robot.lower - 1e-9) & (Q <= robot.upper + 1e-9), axis=-1)
    return Q, ok


def grid_choice(task, sols, label: int | None):
    """Stage 1 for M bases: the slot of each pose, shape (M, N), and whether a sequence exists, (M,)."""
    robot = task.robot
    u = np.where(sols.valid[..., None], sols.u, 0.0)
    Q, ok = _limits_ok(robot, u)
    ok &= sols.valid
    if label is not None:
        ok &= sols.branch == label
    M, N, S = ok.shape
    count = ok.sum(axis=2)
    K = max(int(count.max(initial=0)), 1)
    order = np.argsort(~ok, axis=2, kind="stable")[:, :, :K]  # the valid slots first
    Qc = np.take_along_axis(Q, order[..., None], axis=2)
    okc = np.take_along_axis(ok, order, axis=2)
    cycle = _is_cycle(task)
    starts = None if K <= CYCLE_STARTS else np.arange(0, K, int(np.ceil(K / CYCLE_STARTS)))
    n0 = K if starts is None or not cycle else len(starts)
    per_base = max(1, DP_VALUES // (n0 * K * K * robot.nv + 1))
    states = np.zeros((M, N), dtype=int)
    total = np.full(M, np.inf)
    for a in range(0, M, per_base):
        sl = slice(a, a + per_base)
        states[sl], total[sl] = chain_dp(task.time_model, Qc[sl], okc[sl], cycle, starts)
    slots = np.take_along_axis(order, states[..., None], axis=2)[..., 0]
    return slots, np.isfinite(total)


def polish(task, solver, R, p, psi, family, label: np.ndarray):
    """Stage 2: the arm angles refined on each pose's family by local dynamic programmes.

    Args:
        R, p: targets in the base frames, (M, N, 3, 3) and (M, N, 3) [m].
        psi: arm angle of each pose [rad], (M, N); family: its solution index (0-7), (M, N).

        label: the branch each row must keep (M,), -1 for any (mixed).

    Returns:
        psi (M, N) [rad], u (M, N, nv) [rad] and ok (M,).
    """
    robot = task.robot
    cycle = _is_cycle(task)
    M, N = psi.shape
    h = np.full(M, 2.0 * np.pi / solver.n_psi)  # half-span of each row's local grid [rad]
    offsets = np.linspace(-1.0, 1.0, LOCAL)
    fam = family[:, :, None]
    total = np.full(M, np.inf)
    u_best = np.zeros((M, N, robot.nv))
    for _ in range(MAX_LEVELS):
        trial = psi[:, :, None] + h[:, None, None] * offsets  # (M, N, LOCAL)
        u, ok, f = solver.solve_at(R[:, :, None], p[:, :, None], trial, fam)
        Q, lim = _limits_ok(robot, u)
        ok &= lim
        if (label >= 0).any():
            ok &= (robot.branch_index(u, f) == label[:, None, None]) | (label[:, None, None] < 0)
        # offset 0 keeps the current arm angle a candidate: a level never makes the time worse
        states, total = chain_dp(task.time_model, Q, ok, cycle)
        psi = np.take_along_axis(trial, states[..., None], axis=2)[..., 0]
        u_best = np.take_along_axis(u, states[..., None, None], axis=2)[:, :, 0]
        # a row whose optimum is at the edge of its grid moves its window on at the same span (a valley
        # of the joint time need not run along the grid), the others shrink it
        edge = np.any((states == 0) | (states == LOCAL - 1), axis=1)
        h = np.where(edge & (h < 2.0 * np.pi / solver.n_psi * 1.01), h, h / 4.0)
        if np.all(h * 2.0 / (LOCAL - 1) <= PSI_TOL):
            break
    return psi, u_best, np.isfinite(total)


def select_redundant(evaluator, sols, labels, R, p):
    """Stages 3-4 of the evaluation for a redundant (SRS) solver: the options of :meth:`Evaluator._select`.

    Every option (a branch index, or None for mixed) takes the grid choice and the polish above (the
    options' polishes run together, one batch of rows per option and base); the configurations then get
    their wraps (:func:`robot_placement.wraps.along_path`) and the task time.
    """
    from .objective import _Option

    ev, task = evaluator, evaluator.task
    robot, solver = task.robot, evaluator.solver
    M, N, S, nv = sols.u.shape
    grid = arm_angle_grid(solver.n_psi)
    rows, row_label, psi0, fam0 = [], [], [], []
    for label in labels:
        slots, found = grid_choice(task, sols, label)
        at = np.nonzero(found)[0]
        rows.append(at)
        row_label.append(np.full(len(at), -1 if label is None else label))
        psi0.append(grid[slots[at] // 8])
        fam0.append(slots[at] % 8)
    base = np.concatenate(rows)
    lab = np.concatenate(row_label)
    psi0, fam0 = np.concatenate(psi0), np.concatenate(fam0)
    n = len(base)
    u_all, ok_all = np.zeros((n, N, nv)), np.zeros(n, dtype=bool)
    step = max(1, POLISH_BATCH // (N * LOCAL))  # the FK of large stacks is slower per configuration
    for b in range(0, n, step):
        sl = slice(b, b + step)
        idx = base[sl]
        _, u_all[sl], ok_all[sl] = polish(task, solver, R[idx], p[idx], psi0[sl], fam0[sl], lab[sl])
    time_all = np.full(n, np.inf)
    q_all = u_all
    if n:
        c = candidates(robot, ev.lanes, u_all[:, :, None], np.broadcast_to(ok_all[:, None, None], (n, N, 1)))
        sel = along_path(c, task.time_model, task.moves, np.zeros((n, N), dtype=int))
        time_all, q_all = np.where(ok_all, sel.time, np.inf), sel.q
    out = []
    start = 0
    for at in rows:
        sl = slice(start, start + len(at))
        start += len(at)
        time, q = np.full(M, np.inf), np.zeros((M, N, nv))
        time[at], q[at] = time_all[sl], q_all[sl]
        reach = np.isfinite(time)
        singular = np.zeros((M, N), dtype=bool)
        if reach.any():
            singular[reach] = ev._singular(q[reach])
        pose_labels = np.where(reach[:, None], robot.branch_index(q), -1)
        out.append(_Option(time, q, pose_labels, singular, np.zeros(M, dtype=bool)))
    return out
