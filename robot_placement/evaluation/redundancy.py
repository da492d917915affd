"""The redundancy of 7-joint arms as a choice of the task: the arm angle of every pose that minimizes the time.

A 7R SRS arm (:mod:`robot_placement.ik.srs`) reaches a tip pose with a one-parameter family of
configurations, the arm angle psi (Shimizu et al. 2008), times 8 discrete solutions ("families": the
roots of the shoulder, elbow and wrist subproblems). The user chooses the arm angles as freely as the
base, so the task time of a base x_b is

    t(x_b) = min over (f_k, psi_k), k = 1..N, of  F(psi; x_b) = sum over moves (a, b) of  max_i t_i(|q_i(b) - q_i(a)|)

(the time model of the task, eq. 1-2 summed; q_i(k) the controller angles of pose k's solution
``f_k`` at arm angle ``psi_k``). The Panda's closed form (:mod:`robot_placement.ik.panda`, He & Liu 2021) has
the same layout with joint 7's value as psi (8 solutions per q7); the compiled kernels solve it too
(``srs_kernel.panda_solve``), the numpy path by its solver's ``solve_parameter``. Per option (a branch for every
pose, or ``mixed``) it is found in two stages:

1. **Grid** (global): every pose's solutions at the solver's ``n_psi`` sampled arm angles (slots
   ``8 i + f``) and an exact dynamic programme over the pose sequence. A cycle's best sequence is found
   exactly by branch and bound over the start slot of pose 1: a backward pass gives, for every start s,
   a lower bound ``L(s)`` (the cheapest open path from s, closed to any slot of pose 1); the starts are
   solved exactly (a forward pass each) in the order of ``L`` until ``L(s)`` exceeds the best cycle
   found by :func:`grid_margin`. Every start solved gives the best sequence through it.
2. **Polish** (local, continuous): from the best sequence and up to ``CANDIDATES - 1`` others within
   :func:`grid_margin` of it whose arm angles differ by 2 grid steps or more at some pose (other basins), a
   pattern search on the product lattice ``psi_k + h {0, -1, 1, -1/2, 1/2}`` of all poses at once: the
   same dynamic programme picks the lattice point of least F (so the coupling of neighbouring poses
   through a move's maximum, a kink of F, is followed along any diagonal, where a coordinate descent
   stalls); h stays while F decreases and shrinks 4x when the current point is the lattice's best,
   down to ``PSI_TOL``. The candidates' results are compared exactly.

Rounds (compiled path): the candidates of all options in ascending grid cost c are polished coarsely while
``c (1 - GRID_GAIN) <= T_a`` (T_a the least coarse time so far, an upper bound of the optimum), then to
``PSI_TOL`` where their coarse time ``T_c`` has ``T_c (1 - FINE_GAIN) <= T_a``. ``GRID_GAIN`` and
``FINE_GAIN`` bound the relative drop of a candidate's time from the grid, and from the coarse round, to
the end; where they hold, a candidate left out cannot end below the best polished one (its time, an upper
bound, is then above the chosen time). They are measured, not proven (docs/method.md section 3b: drops of
at most 25.5 % and 8.3 % on random cycles); ``GRID_GAIN = FINE_GAIN = 1`` polishes everything.

Windows (compiled path): a family can be inside the joint limits on an interval of psi narrower than the
grid's step, both samples outside (the Panda's q7, near the edge of a pose's reach). ``srs_kernel.window_probes``
adds a slot (its own psi and family) in each such window it finds: a golden-section search of the limit violation
over every step whose samples are both outside by at most ``WINDOW_REACH`` times the step, and over every step
inside which the solution ends (shrunk to where it exists by bisection). The numpy path has the grid only.

The time is then the minimum of F over the candidates to the resolution of the polish (F is Lipschitz in
psi and in the base, so its minimum over psi is continuous in the base), except where a basin is not
among an option's ``CANDIDATES`` best on the grid, or where the optimum moves across a joint limit's
boundary between families.

Near-SRS arms (the iiwa URDF's 0.29 mm offsets): the grid and the polish down to a span of
``EXACT_SPAN`` use the nearest SRS geometry (no Newton steps: joint angles off by ~1e-3 rad), the
levels below it the real chain; the final configurations are solved on the real chain and verified by FK.

Gradient (:meth:`robot_placement.objective.Evaluator.evaluate`): by the envelope theorem, where the
optimal arm angles are interior and F is smooth in them, dt/dx_b is the partial of F at fixed psi, and
any other completion of the base motion (the pseudo-inverse sensitivity) differs from it by
``dF/dpsi = 0``; at a kink of F (two joints' times equal in a move, the usual optimum) the gradient is one
of the one-sided ones.

Above 500 lines on purpose: the redundancy stage (grid, candidates, polish, the compiled and the
numpy paths) is one stage of the evaluation.
"""

from __future__ import annotations

import numpy as np

from ..ik import POSITION_TOL, ROTATION_TOL
from ..ik.panda import panda_geometry_arrays
from ..ik.solutions import branch_test_table
from ..ik.srs import arm_angle_grid, geometry_arrays, solve_srs_at
from .dp import is_cycle
from .results import Option
from .wraps import along_path, candidates

CANDIDATES = 5  # polished sequences per option and base, at most (10: times within 1.9e-5 on random cycles)
# Evaluator.redundancy_screen (auto's seeds on a redundant arm, which only rank basins): candidates per option, at
# most, polished in the coarse round only, without the exact finish (benchmarks/bench_auto_redundant.py: the same
# optima on 12 Panda cases with 2 as with 5; 32 seeds: 0.25-0.31 of the exact evaluation's CPU time, the times
# 0.035-0.3 % above it on average, 5.5 % at most, never below)
SCREEN_CANDIDATES = 2
ROUND = 8  # starts solved exactly per round of the branch and bound
OFFSETS = np.array([0.0, -1.0, 1.0, -0.5, 0.5])  # the polish lattice (centre first: ties keep it)
SHRINK = 4.0
PSI_TOL = 1e-5  # [rad] the polish stops below this span
GAIN = 1e-9  # [-] a polish level is a descent where it lowers F by more than this fraction (1e-12: 3e-6 lower times)
EXACT_SPAN = 3e-3  # [rad] near-SRS arms: polish levels below this span solve the real chain
MAX_LEVELS = 60  # polish levels, at most
FW_STEPS = 40  # Frank-Wolfe steps of the steepest descent direction
BATCH_VALUES = 400_000  # joint values per batch of the grid's move costs
COMPILED_KINDS = ("paper", "trapezoid", "fanuc")  # time models the compiled kernels evaluate
# compiled path, the rounds of the polish (redundancy_kernel.optimize_bases)
MIXED_BB_MARGIN = 0.0  # mixed beside single branches: the grid's branch and bound up to the best cycle only
# solvers whose mixed option beside single branches takes its full margin all the same: the Panda's q7 turns the
# whole arm, and its best mixed sequence is often in a basin none of the grid's first starts reaches (panda_floor
# at its initial base: 2.1584 s mixed, 2.1843 s with the grid's best start only, as the numpy path it took before)
FULL_MIXED = ("panda",)
COARSE_SHRINKS = 2  # the coarse round stops at the initial span / SHRINK**COARSE_SHRINKS
# the in-limit windows between two grid samples (srs_kernel.window_probes)
PROBES_PER_STEP = 2.0  # probe slots per grid step and pose, at most (beside the grid's 8)
WINDOW_REACH = 4.0  # [rad / rad] a step is searched where its samples are outside by at most this times the step
WINDOW_ITERS = 30  # golden-section levels (0.618^30: 5e-7 of the step)
GRID_GAIN = 0.4  # [-] bound on a candidate's relative drop from its grid cost to its end (measured: <= 0.255)
FINE_GAIN = 0.15  # [-] bound on its relative drop from the coarse round to the end (measured: <= 0.083)


def grid_margin() -> float:
    """Starts and candidates within this of an option's best grid cycle are solved and taken [-]:
    ``1 / (1 - GRID_GAIN) - 1``, the costs whose lower bound ``c (1 - GRID_GAIN)`` can be at most the best cycle."""
    return 1.0 / (1.0 - GRID_GAIN) - 1.0 if GRID_GAIN < 1.0 else np.inf


def _move_costs(time_model, Qa, oka, Qb, okb) -> np.ndarray:
    """Move times [s] between states a (M, A, nv) and b (M, B, nv): shape (M, A, B); inf where invalid."""
    d = Qb[:, None, :, :] - Qa[:, :, None, :]
    t = time_model.joint_times(d).max(axis=-1)
    return np.where(oka[:, :, None] & okb[:, None, :], t, np.inf)


def _costs(time_model, Q, ok, cycle):
    """The moves' cost matrices of a pose chain (M, K, K) each, and the closing one (zero for an open chain)."""
    M, N, K, _ = Q.shape
    C = [_move_costs(time_model, Q[:, k], ok[:, k], Q[:, k + 1], ok[:, k + 1]) for k in range(N - 1)]
    if cycle:
        close = _move_costs(time_model, Q[:, N - 1], ok[:, N - 1], Q[:, 0], ok[:, 0])
    else:
        close = np.where(ok[:, N - 1, :, None] & ok[:, 0, None, :], 0.0, np.inf)
    return C, close


def _from_starts(C, close, starts):
    """Exact best sequence through each given start slot of pose 1: costs (M, B), paths (M, B, N).

    Args:
        C: move cost matrices (M, K, K), N - 1 of them; close: the closing one (M, K, K) (last -> first).
        starts: slots of pose 1, shape (M, B).
    """
    M, B = starts.shape
    N = len(C) + 1
    rows = np.arange(M)[:, None]
    if N == 1:
        return close[rows, starts, starts], starts[:, :, None].copy()
    F = C[0][rows, starts]  # (M, B, K)
    back = []
    for k in range(1, N - 1):
        tot = F[:, :, :, None] + C[k][:, None]  # (M, B, K, K)
        b = np.argmin(tot, axis=2)
        back.append(b)
        F = np.take_along_axis(tot, b[:, :, None, :], axis=2)[:, :, 0, :]
    closing = np.swapaxes(np.take_along_axis(close, starts[:, None, :], axis=2), 1, 2)  # (M, B, K)
    tot = F + closing
    last = np.argmin(tot, axis=2)
    cost = np.take_along_axis(tot, last[..., None], axis=2)[..., 0]
    path = np.zeros((M, B, N), dtype=int)
    path[:, :, 0], path[:, :, N - 1] = starts, last
    for k in range(N - 2, 0, -1):
        path[:, :, k] = np.take_along_axis(back[k - 1], path[:, :, k + 1 : k + 2], axis=2)[..., 0]
    return cost, path


def best_sequences(time_model, Q: np.ndarray, ok: np.ndarray, cycle: bool, margin: float = 0.0):
    """Exact dynamic programme over the states of a pose chain, for M bases: the best sequence through every start
    whose lower bound is within ``margin`` of the best sequence.

    Args:
        Q: controller angles of each pose's states [rad], shape (M, N, K, nv).
        ok: which states exist, shape (M, N, K).
        cycle: a move from the last pose back to the first closes the task.
        margin: relative; 0 gives the best sequence only (exactly).

    Returns:
        costs (M, K) [s] (inf for the starts not solved or without a sequence) and paths (M, K, N), indexed by
        pose 1's start state, the time of the moves without overheads.
    """
    M, N, K, _ = Q.shape
    C, close = _costs(time_model, Q, ok, cycle)
    # backward pass: V(x) the cheapest rest of the chain from state x; V at pose 1 bounds each start
    V = np.min(close, axis=2)
    for k in range(N - 2, -1, -1):
        V = np.min(C[k] + V[:, None, :], axis=2)
    if N == 1:
        V = np.where(ok[:, 0], 0.0, np.inf)
    V = np.where(ok[:, 0], V, np.inf)
    order = np.argsort(V, axis=1, kind="stable")
    lb = np.take_along_axis(V, order, axis=1)
    costs = np.full((M, K), np.inf)
    paths = np.zeros((M, K, N), dtype=int)
    best = np.full(M, np.inf)
    for r in range(0, K, ROUND):
        active = np.isfinite(lb[:, r]) & (lb[:, r] <= best * (1.0 + margin))
        if not active.any():
            break
        a = np.nonzero(active)[0]
        starts = order[a, r : r + ROUND]
        cost, path = _from_starts([c[a] for c in C], close[a], starts)
        costs[a[:, None], starts] = cost
        paths[a[:, None], starts] = path
        best[a] = np.minimum(best[a], cost.min(axis=1))
    return costs, paths


def _is_cycle(task) -> bool:
    """Whether the task's moves close a cycle (:func:`.dp.is_cycle`)."""
    return is_cycle(task.moves, len(task.poses))


def _limits_ok(robot, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Controller angles of u (..., nv) and whether u is inside the URDF and controller limits."""
    Q = u @ robot.C.T
    ok = np.all((u >= robot.urdf_lower - 1e-9) & (u <= robot.urdf_upper + 1e-9), axis=-1)
    ok &= np.all((Q >= robot.lower - 1e-9) & (Q <= robot.upper + 1e-9), axis=-1)
    return Q, ok


def grid_candidates(task, sols, label: int | None, n_psi: int):
    """Stage 1 for M bases: up to ``CANDIDATES`` sequences of slots per base.

    Returns:
        slots (M, CANDIDATES, N) and their grid costs (M, CANDIDATES) [s] (inf where there is no candidate).
    """
    robot = task.robot
    u = np.where(sols.valid[..., None], sols.u, 0.0)
    Q, ok = _limits_ok(robot, u)
    ok &= sols.valid
    if label is not None:
        ok &= sols.branch == label
    M, N, S = ok.shape
    K = max(int(ok.sum(axis=2).max(initial=0)), 1)
    order = np.argsort(~ok, axis=2, kind="stable")[:, :, :K]  # the valid slots first
    Qc = np.take_along_axis(Q, order[..., None], axis=2)
    okc = np.take_along_axis(ok, order, axis=2)
    cycle = _is_cycle(task)
    per = max(1, BATCH_VALUES // (N * K * K * robot.nv + 1))
    costs, paths = np.full((M, K), np.inf), np.zeros((M, K, N), dtype=int)
    for a in range(0, M, per):
        sl = slice(a, a + per)
        costs[sl], paths[sl] = best_sequences(task.time_model, Qc[sl], okc[sl], cycle, grid_margin())
    slots = np.take_along_axis(order[:, None], np.swapaxes(paths, 1, 2)[:, None], axis=3)  # (M, 1, N, K)
    slots = np.swapaxes(slots[:, 0], 1, 2)  # (M, K, N): slot of each pose, per start
    # the candidates: the best sequence, then the best ones at 2 grid steps or more from those taken
    i_psi, fam = slots // 8, slots % 8
    out_slots = np.zeros((M, CANDIDATES, N), dtype=int)
    out_cost = np.full((M, CANDIDATES), np.inf)
    free = np.isfinite(costs)
    best = costs.min(axis=1)
    rows = np.arange(M)
    margin = grid_margin()
    for c in range(CANDIDATES):
        masked = np.where(free & (costs <= best[:, None] * (1.0 + margin)), costs, np.inf)
        j = np.argmin(masked, axis=1)
        found = np.isfinite(masked[rows, j])
        out_slots[:, c] = slots[rows, j]
        out_cost[:, c] = np.where(found, masked[rows, j], np.inf)
        step = np.abs(i_psi - i_psi[rows, j][:, None]) % n_psi
        step = np.minimum(step, n_psi - step)
        far = np.any((fam != fam[rows, j][:, None]) | (step >= 2), axis=2)
        free &= far
    return out_slots, out_cost


class _Solve:
    """The solutions of one family at given arm angles: approximate (nearest SRS geometry) or on the real chain."""

    def __init__(self, solver):
        self.solver = solver
        self.params = solver.params

    def __call__(self, R, p, psi, fam, exact: bool):
        own = getattr(self.solver, "solve_parameter", None)  # another closed form with a parameter (ik/panda.py)
        if own is not None:
            return own(R, p, psi, fam, exact)
        if exact and self.params.polish:
            return solve_srs_at(self.params, R, p, psi, self.solver.robot.chain, fam)
        return solve_srs_at(self.params, R, p, psi, None, fam, newton=False)


def _solve_rows(solve, R, p, psi, fam, exact):
    """Solutions at arm angles psi (A, N, T) of the rows' families fam (A, N), each row on its model (exact (A,))."""
    u = np.zeros(psi.shape + (7,))
    ok = np.zeros(psi.shape, dtype=bool)
    for mode in (False, True):
        m = exact == mode
        if m.any():
            u[m], ok[m] = solve(R[m][:, :, None], p[m][:, :, None], psi[m], fam[m][:, :, None], mode)
    return np.where(ok[..., None], u, 0.0), ok


def _usable(robot, u, ok, label):
    """Controller angles of u (A, N, T, nv) and which are in the limits and on the rows' branches (label (A,))."""
    Q, lim = _limits_ok(robot, u)
    lab = label[:, None, None]
    return Q, ok & lim & ((lab < 0) | (robot.branch_index(u) == lab))


def _task_times(task, Q, ok):
    """F [s] of configurations Q (A, N, T, nv) (controller), one sequence per T: shape (A, T); inf where not ok."""
    tm = task.time_model
    total = np.zeros(Q.shape[::2][:1] + Q.shape[2:3])
    for a, b in task.moves:
        total = total + tm.joint_times(Q[:, b] - Q[:, a]).max(axis=-1)
    return np.where(ok.all(axis=1), total, np.inf)


def _valley_step(task, solve, R, p, psi, fam, label, exact, h, F0):
    """A step along the valley of F's kinks, for rows where the lattice found no lower point.

    At a minimum of a sum of maxima the slowest joints of a move are often tied (t_i = t_j): F has a sharp
    valley along the set where they stay tied, which no product lattice follows unless the valley runs along
    one of its directions. Here the gradients of the joint times in psi (``dt_i/dpsi_k = t_i'(dq_i) dq_i/dpsi_k``,
    ``dq/dpsi`` by a forward difference of the closed form) of the joints within a step h of their move's
    slowest give F's h-subdifferential ``sum_m conv{grad t_i,m}``; its least-norm element g (Frank-Wolfe over
    each move's weights) is the steepest descent direction ``d = -g`` of the nonsmooth F, and steps of
    ``h {4, 2, 1, 1/2, 1/4}`` (max norm) along it are tried on the true F.

    Returns:
        psi (A, N) and F (A,) [s]: the best step where it lowers F, else the inputs.
    """
    robot, tm = task.robot, task.time_model
    A, N = psi.shape
    eps = 1e-7
    u, ok = _solve_rows(solve, R, p, np.stack([psi, psi + eps], axis=2), fam, exact)
    Q, ok = _usable(robot, u, ok, label)
    Q0, Qd = Q[:, :, 0], (Q[:, :, 1] - Q[:, :, 0]) / eps
    nv = robot.nv
    Gs, masks = [], []
    for a, b in task.moves:
        dq = Q0[:, b] - Q0[:, a]
        t, sl = tm.joint_times(dq), tm.joint_time_slopes(dq)  # (A, nv)
        G = np.zeros((A, nv, N))
        G[:, :, b] += sl * Qd[:, b]
        G[:, :, a] -= sl * Qd[:, a]
        top = np.argmax(t, axis=1)
        # the joints that can become the move's slowest within a step h
        reach = h[:, None] * (np.abs(G).sum(axis=2) + np.abs(G[np.arange(A), top]).sum(axis=1)[:, None])
        Gs.append(G)
        masks.append((t.max(axis=1)[:, None] - t <= reach) | (np.arange(nv) == top[:, None]))
    G = np.stack(Gs, axis=1)  # (A, moves, nv, N)
    mask = np.stack(masks, axis=1)  # (A, moves, nv)
    # steepest descent: the least-norm element of the h-subdifferential sum_m conv{grad t_i,m : i tied in m},
    # by Frank-Wolfe on the weights of each move's simplex
    lam = (mask & (np.cumsum(mask, axis=2) == 1)).astype(float)
    g = np.einsum("amv,amvn->an", lam, G)
    for _ in range(FW_STEPS):
        score = np.where(mask, np.einsum("amvn,an->amv", G, g), np.inf)
        vert = np.argmin(score, axis=2)  # (A, moves)
        e = np.zeros_like(lam)
        np.put_along_axis(e, vert[..., None], 1.0, axis=2)
        v = np.einsum("amv,amvn->an", e, G)
        D = v - g
        den = np.einsum("an,an->a", D, D)
        gam = np.clip(-np.einsum("an,an->a", g, D) / np.where(den > 0, den, 1.0), 0.0, 1.0)
        lam += gam[:, None, None] * (e - lam)
        g = g + gam[:, None] * D
    d = -g
    with np.errstate(invalid="ignore"):
        size = np.abs(d).max(axis=1)
        good = ok.all(axis=(1, 2)) & np.isfinite(size) & (size > 0)
        d = np.where(good[:, None], d / np.where(good, size, 1.0)[:, None], 0.0)
    steps = h[:, None] * np.array([4.0, 2.0, 1.0, 0.5, 0.25])
    trial = psi[:, :, None] + d[:, :, None] * steps[:, None, :]  # (A, N, 5)
    u, ok = _solve_rows(solve, R, p, trial, fam, exact)
    Q, ok = _usable(robot, u, ok, label)
    F = _task_times(task, Q, ok)
    j = np.argmin(F, axis=1)
    Fj = F[np.arange(A), j]
    better = good & (Fj < F0 * (1.0 - 1e-12))
    psi = np.where(better[:, None], trial[np.arange(A), :, j], psi)
    return psi, np.where(better, Fj, F0)


def polish(task, solve: _Solve, R, p, psi, fam, label: np.ndarray, h0: float):
    """Stage 2: the arm angles refined on each row's families by a pattern search (module docstring).

    Each level: the product lattice's best point (a dynamic programme); where it is the current point, a
    step along F's valley (:func:`_valley_step`); where neither lowers F, the span shrinks.

    Args:
        R, p: targets in the base frames, (n, N, 3, 3) and (n, N, 3) [m].
        psi: arm angle of each pose [rad], (n, N); fam: its solution index (0-7), (n, N).
        label: the branch each row must keep (n,), -1 for any (mixed).
        h0: the initial span [rad].

    Returns:
        psi (n, N) [rad].
    """
    robot = task.robot
    cycle = _is_cycle(task)
    n, N = psi.shape
    psi = psi.copy()
    h = np.full(n, h0)
    prev = np.full(n, np.inf)
    exact_prev = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    for _ in range(MAX_LEVELS):
        a = np.nonzero(active)[0]
        if not len(a):
            break
        exact = h[a] <= EXACT_SPAN
        trial = psi[a][:, :, None] + h[a][:, None, None] * OFFSETS  # (A, N, L)
        u, ok = _solve_rows(solve, R[a], p[a], trial, fam[a], exact)
        Q, ok = _usable(robot, u, ok, label[a])
        costs, paths = best_sequences(task.time_model, Q, ok, cycle)
        j = np.argmin(costs, axis=1)
        total = costs[np.arange(len(a)), j]
        states = paths[np.arange(len(a)), j]  # (A, N)
        found = np.isfinite(total)
        psi[a] = np.where(found[:, None], np.take_along_axis(trial, states[..., None], axis=2)[..., 0], psi[a])
        # a new model (the real chain) restarts the comparison
        improved = (total < prev[a] * (1.0 - 1e-12)) | (exact != exact_prev[a])
        stuck = np.nonzero(found & ~improved)[0]
        if len(stuck):
            b = a[stuck]
            psi[b], F = _valley_step(
                task, solve, R[b], p[b], psi[b], fam[b], label[b], exact[stuck], h[b], total[stuck]
            )
            improved[stuck] = F < total[stuck]
            total[stuck] = F
        h[a] = np.where(improved, h[a], h[a] / SHRINK)
        prev[a], exact_prev[a] = total, exact
        active[a] = found & (h[a] >= PSI_TOL)
    return psi


def _kernel():
    """The compiled kernels (numba, a dependency; imported on first use, not with the package)."""
    from ..ik import srs_kernel as redundancy_kernel  # numba: compiled on first use
    from ..jit import Noting

    return Noting(redundancy_kernel, "the redundancy kernels")


def _compiled_arrays(task, solver):
    """(geo, chain, lim, tim) of the kernels, or None where they do not apply (another time model or branch test)."""
    robot, tm = task.robot, task.time_model
    name = getattr(solver, "name", None)
    if name not in ("srs", "panda"):  # the kernels' closed forms (ik/srs_kernel.py)
        return None
    if tm.kind not in COMPILED_KINDS or robot.nv != 7 or not robot.revolute.all():
        return None
    c = robot.chain
    chain = tuple(np.ascontiguousarray(x, dtype=float) for x in (c.place_R, c.place_p, c.axes, c.tip_R, c.tip_p))
    sj = branch_test_table(robot.branch_tests)
    if sj is None:
        return None
    lim = (
        *(np.ascontiguousarray(x, dtype=float) for x in (robot.C, robot.urdf_lower, robot.urdf_upper)),
        *(np.ascontiguousarray(x, dtype=float) for x in (robot.lower, robot.upper)),
        sj,
    )
    a = np.asarray(getattr(tm, "effective_accel", tm.accel), dtype=float)
    v = np.asarray(getattr(tm, "velocity", np.full(7, np.inf)), dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        dv = np.where(np.isfinite(v), v * v / a, np.inf)
    geo = panda_geometry_arrays(solver.params) if name == "panda" else geometry_arrays(solver.params)
    return geo, chain, lim, (np.ascontiguousarray(a), np.ascontiguousarray(v), dv)


def _with_probes(geo, lim, TR, Tp, n_psi: int, sols):
    """The grid's slots and the probes of the in-limit windows between its samples (``srs_kernel.window_probes``).

    Returns:
        u (M, N, S, 7), ok (M, N, S), psi (M, N, S) [rad] and family (M, N, S) of every slot, S = the grid's
        8 n_psi and at most ``PROBES_PER_STEP`` n_psi probes (trimmed to the most any pose used).
    """
    M, N, G, nv = sols.u.shape
    S = G + int(PROBES_PER_STEP * n_psi)
    Ue, OKe = np.zeros((M * N, S, nv)), np.zeros((M * N, S), dtype=np.bool_)
    Pe, Fe = np.zeros((M * N, S)), np.zeros((M * N, S), dtype=np.int64)
    used = _kernel().window_probes(
        geo,
        lim,
        TR.reshape(M * N, 3, 3),
        Tp.reshape(M * N, 3),
        n_psi,
        np.ascontiguousarray(sols.u.reshape(M * N, G, nv), dtype=float),
        np.ascontiguousarray(sols.valid.reshape(M * N, G), dtype=np.bool_),
        WINDOW_REACH,
        WINDOW_ITERS,
        Ue,
        OKe,
        Pe,
        Fe,
    )
    S = int(used.max(initial=G))
    return (
        np.ascontiguousarray(Ue[:, :S].reshape(M, N, S, nv)),
        np.ascontiguousarray(OKe[:, :S].reshape(M, N, S)),
        np.ascontiguousarray(Pe[:, :S].reshape(M, N, S)),
        np.ascontiguousarray(Fe[:, :S].reshape(M, N, S)),
    )


def _select_compiled(evaluator, sols, labels, R, p, arrays):
    """:func:`select_redundant` with stages 1-2 compiled (one kernel call for every base, option and candidate)."""

    ev, task = evaluator, evaluator.task
    robot, solver = task.robot, evaluator.solver
    M, N, S, nv = sols.u.shape
    geo, chain, lim, tim = arrays
    opts = np.array([-1 if label is None else label for label in labels], dtype=np.int64)
    screen = evaluator.redundancy_screen  # a ranking of seeds only: fewer candidates, the coarse round, no finish
    n_opt, C = len(opts), SCREEN_CANDIDATES if screen else CANDIDATES
    out_psi = np.zeros((M, n_opt, C, N))
    out_fam = np.zeros((M, n_opt, C, N), dtype=np.int64)
    out_u = np.zeros((M, n_opt, C, N, nv))
    out_F = np.full((M, n_opt, C), np.inf)
    out_grid = np.full((M, n_opt), np.inf)
    out_gcost = np.full((M, n_opt, C), np.inf)
    out_level = np.zeros((M, n_opt), dtype=np.int64)
    h0 = np.pi / solver.n_psi
    # mixed beside single branches: its grid optimum only (any single branch's sequence is a mixed one, taken below)
    singles = any(label is not None for label in labels)
    margin = grid_margin()
    h_coarse = h0 / SHRINK**COARSE_SHRINKS
    tune = np.array(
        [
            margin,
            MIXED_BB_MARGIN if singles and solver.name not in FULL_MIXED else margin,
            GRID_GAIN,
            FINE_GAIN,
            h_coarse,
            h_coarse if screen else PSI_TOL,
            EXACT_SPAN,
            GAIN,
        ]
    )
    TR, Tp = np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(p, dtype=float)
    Ue, OKe, Pe, Fe = _with_probes(geo, lim, TR, Tp, solver.n_psi, sols)
    _kernel().optimize_bases(
        geo,
        chain,
        lim,
        tim,
        TR,
        Tp,
        Ue,
        OKe,
        Pe,
        Fe,
        opts,
        solver.n_psi,
        _is_cycle(task),
        C,
        tune,
        MAX_LEVELS,
        FW_STEPS,
        out_psi,
        out_fam,
        out_u,
        out_F,
        out_grid,
        out_gcost,
        out_level,
    )
    if not screen:
        _finish_fastest(task, solver, R, p, opts, out_psi, out_fam, out_u, out_F, arrays)
    evaluator.last_levels = out_level  # how far each option was refined (tests, diagnostics)
    evaluator.last_candidates = (out_gcost, out_F)  # each candidate's grid cost and final F [s] (diagnostics)
    # the final configurations: FK checked, on their option's branch, wraps chosen (along_path)
    m, o, c = np.nonzero(np.isfinite(out_F))
    u = out_u[m, o, c]  # (n, N, nv)
    f = robot.chain.frames(u)
    dp, dR = robot.space.frame_errors(f, R[m], p[m])
    ok = (dp <= POSITION_TOL) & (dR <= ROTATION_TOL)
    lab = opts[o]
    ok &= (lab[:, None] < 0) | (robot.branch_index(u, f) == lab[:, None])
    usable = ok.all(axis=1)
    time_rows = np.full(len(m), np.inf)
    q_rows = u
    if len(m):
        cands = candidates(robot, ev.lanes, u[:, :, None], ok[:, :, None])
        sel = along_path(cands, task.time_model, task.moves, np.zeros((len(m), N), dtype=int))
        time_rows, q_rows = np.where(usable, sel.time, np.inf), sel.q
    out = []
    for oi in range(n_opt):
        at = o == oi
        rows, t_rows, q_at = m[at], time_rows[at], q_rows[at]
        if opts[oi] < 0 and singles:  # a single branch's sequences are mixed ones too
            single = o != oi
            rows, t_rows, q_at = (
                np.concatenate([rows, m[single]]),
                np.concatenate([t_rows, time_rows[single]]),
                (np.concatenate([q_at, q_rows[single]])),
            )
        out.append(_fastest_option(ev, M, rows, t_rows, q_at))
    return out


def _finish_fastest(task, solver, R, p, opts, out_psi, out_fam, out_u, out_F, arrays) -> None:
    """Every base's fastest candidate finished exactly over its arm angles (:func:`.active_set.finish`, the joint
    limits as active rows), in place where it is faster and keeps its option's branch.

    At every base, not only near a limit: the pattern search also stops short on kinks of F away from the limits
    (3-pose open Panda task, 16 random bases: up to 1.5 % above a brute force over q7 without the finish). It runs
    again while capped and faster, and tries a pose's other family at a fold (where one run left 0.84 % and
    0.16 %); ``docs/method.md`` gives the cost (evaluate_many 1.22x on panda_floor)."""
    from .active_set import RESTART_GAIN, RESTARTS, finish_run, switch_families

    robot = task.robot
    cycle = _is_cycle(task)
    M = out_F.shape[0]
    flat = out_F.reshape(M, -1)
    for m in np.nonzero(np.isfinite(flat).any(axis=1))[0]:
        o, c = np.unravel_index(int(np.argmin(flat[m])), out_F.shape[1:])
        for _ in range(RESTARTS):
            got, capped = finish_run(
                task, solver, R[m], p[m], out_psi[m, o, c], out_fam[m, o, c], out_u[m, o, c], cycle, arrays
            )
            if got is None or (opts[o] >= 0 and not np.all(robot.branch_index(got[1]) == opts[o])):
                break
            moving = got[2] < out_F[m, o, c] * (1.0 - RESTART_GAIN)
            out_psi[m, o, c], out_u[m, o, c], out_F[m, o, c] = got
            if not (capped and moving):
                break
        # a family junction on the way: the finish keeps the families (active_set.switch_families)
        psi, fam, u, F = out_psi[m, o, c].copy(), out_fam[m, o, c].copy(), out_u[m, o, c].copy(), out_F[m, o, c]
        more = switch_families(task, solver, R[m], p[m], psi, fam, u, F, cycle, arrays)
        if more is not None and (opts[o] < 0 or np.all(robot.branch_index(more[2]) == opts[o])):
            out_psi[m, o, c], out_fam[m, o, c], out_u[m, o, c], out_F[m, o, c] = more


def _fastest_option(ev, M: int, rows: np.ndarray, t_rows: np.ndarray, q_rows: np.ndarray) -> Option:
    """One option from candidates of M bases: per base the fastest candidate, its singular poses and branches.

    Args:
        rows: the base of each candidate, shape (C,); t_rows: their task times [s], shape (C,);
        q_rows: their configurations [rad], shape (C, N, nv).
    """
    robot = ev.task.robot
    N, nv = q_rows.shape[1:]
    time, q = np.full(M, np.inf), np.zeros((M, N, nv))
    np.minimum.at(time, rows, t_rows)
    win = np.isfinite(t_rows) & (t_rows == time[rows])
    q[rows[win]] = q_rows[win]
    reach = np.isfinite(time)
    singular = np.zeros((M, N), dtype=bool)
    if reach.any():
        singular[reach] = ev._singular(q[reach])
    pose_labels = np.where(reach[:, None], robot.branch_index(q), -1)
    return Option(time, q, pose_labels, singular, np.zeros(M, dtype=bool))


def select_redundant(evaluator, sols, labels, R, p):
    """Stages 3-4 of the evaluation for a redundant (SRS) solver: the options of :meth:`Evaluator._select`.

    Every option (a branch index, or None for mixed) takes the grid candidates and their polish (all
    options' and candidates' polishes run together, one row each); the final configurations are solved on the
    real chain at the polished arm angles and verified by FK, then get their wraps
    (:func:`robot_placement.wraps.along_path`) and the task time; per option and base the fastest candidate.

    Args:
        sols: the grid's solutions (``solve_many(checked=False)``: on the nearest SRS geometry for a near-SRS arm).
    """
    arrays = _compiled_arrays(evaluator.task, evaluator.solver)
    if arrays is not None:
        return _select_compiled(evaluator, sols, labels, R, p, arrays)

    ev, task = evaluator, evaluator.task
    robot, solver = task.robot, evaluator.solver
    M, N, S, nv = sols.u.shape
    grid = arm_angle_grid(solver.n_psi)
    rows, row_label, psi0, fam0, grid_cost = [], [], [], [], []
    for label in labels:
        slots, cost = grid_candidates(task, sols, label, solver.n_psi)
        base, cand = np.nonzero(np.isfinite(cost))
        rows.append(base)
        row_label.append(np.full(len(base), -1 if label is None else label))
        psi0.append(grid[slots[base, cand] // 8])
        fam0.append(slots[base, cand] % 8)
        grid_cost.append(cost[base, cand])
    base = np.concatenate(rows)
    lab = np.concatenate(row_label)
    n = len(base)
    time_all = np.full(n, np.inf)
    q_all = np.zeros((n, N, nv))
    if n:
        psi, fam, cost = np.concatenate(psi0), np.concatenate(fam0), np.concatenate(grid_cost)
        # polished: the rows within grid_margin() of their base's best on the grid (any option); the others
        # keep their grid arm angles (their option's time is then an upper bound, and not the fastest)
        best = np.full(M, np.inf)
        np.minimum.at(best, base, cost)
        fine = cost <= best[base] * (1.0 + grid_margin())
        solve = _Solve(solver)
        at = base[fine]
        psi[fine] = polish(task, solve, R[at], p[at], psi[fine], fam[fine], lab[fine], np.pi / solver.n_psi)
        u, ok = solve(R[base], p[base], psi, fam, True)
        u = np.where(ok[..., None], u, 0.0)
        _, lim = _limits_ok(robot, u)
        f = robot.chain.frames(u)
        dp, dR = robot.space.frame_errors(f, R[base], p[base])
        ok &= lim & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL)
        ok &= (lab[:, None] < 0) | (robot.branch_index(u, f) == lab[:, None])
        usable = ok.all(axis=1)
        c = candidates(robot, ev.lanes, u[:, :, None], ok[:, :, None])
        sel = along_path(c, task.time_model, task.moves, np.zeros((n, N), dtype=int))
        time_all, q_all = np.where(usable, sel.time, np.inf), sel.q
    out = []
    start = 0
    for at in rows:
        sl = slice(start, start + len(at))
        start += len(at)
        out.append(_fastest_option(ev, M, at, time_all[sl], q_all[sl]))
    return out


CONTINUE_SPAN = 5e-3  # [rad] a continued polish (minimax's pieces) starts at this span


def families_of(solver, R, p, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The arm angle and the SRS family (0-7) of configurations u (N, 7) at targets R (N, 3, 3), p (N, 3).

    The family is the one whose solution at u's own arm angle is nearest u (largest wrapped joint difference).
    """
    psi = solver.arm_angles(u)
    own = getattr(solver, "solve_parameter", None)  # another closed form with a parameter (ik/panda.py)
    if own is not None:
        sol, ok = own(R[:, None], p[:, None], psi[:, None], None)
    else:
        sol, ok = solve_srs_at(solver.params, R[:, None], p[:, None], psi[:, None], solver.robot.chain, None)
    d = np.abs(np.angle(np.exp(1j * (sol.reshape(len(u), 8, 7) - u[:, None])))).max(axis=2)
    fam = np.argmin(np.where(ok.reshape(len(u), 8), d, np.inf), axis=1)
    return psi, fam


def can_continue(task, solver) -> bool:
    """Whether :func:`continue_polish` applies: an SRS or Panda solver, a time model the compiled kernels evaluate."""
    return getattr(solver, "redundant", False) and _compiled_arrays(task, solver) is not None


def continue_polish(evaluator, R, p, psi: np.ndarray, fam: np.ndarray):
    """The arm angles of one base polished from psi (N,) on fixed families (a piece of :mod:`..optimize.minimax`).

    F(psi; x_b) is minimized over psi near the given one (the pattern search and valley step of stage 2 from a
    span of ``CONTINUE_SPAN``, families fixed, any branch, inside the joint limits): the piece's time is the
    local minimum over the arm angles, and by the envelope theorem its gradient in the base is F's partial at
    the polished psi.

    Args:
        R, p: targets in the base frame (N, 3, 3), (N, 3) [m].

    Returns:
        (u (N, 7) on the real chain, psi (N,)), or None where a pose has no usable solution at the end or the
        compiled kernels do not apply (then the caller evaluates as a whole).
    """
    task, solver = evaluator.task, evaluator.solver
    cached = evaluator.__dict__.get("_kernel_arrays")  # (solver, arrays): the evaluator's task is fixed
    if cached is None or cached[0] is not solver:
        cached = (solver, _compiled_arrays(task, solver))
        evaluator._kernel_arrays = cached
    if cached[1] is None:
        return None
    geo, chain, lim, tim = cached[1]
    psi = np.array(psi, dtype=float)
    U = np.zeros((len(psi), 7))
    F = _kernel().continue_polish(
        geo,
        chain,
        lim,
        tim,
        np.ascontiguousarray(R, dtype=float),
        np.ascontiguousarray(p, dtype=float),
        psi,
        np.ascontiguousarray(fam, dtype=np.int64),
        _is_cycle(task),
        CONTINUE_SPAN,
        PSI_TOL,
        GAIN,
        EXACT_SPAN,
        MAX_LEVELS,
        FW_STEPS,
        U,
    )
    if not np.isfinite(F):
        return None
    dp, dR = task.robot.space.frame_errors(task.robot.chain.frames(U), R, p)
    if not (np.all(dp <= POSITION_TOL) and np.all(dR <= ROTATION_TOL)):
        return None
    return U, psi
