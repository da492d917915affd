"""The program held over many bases, fast: each pose's one IK slot solved and checked, not all of them.

:meth:`robot_placement.robustness.Program.at` continues the program taught at a base (each pose's branch
label and 2 pi wrap) to other bases. Its reference path solves every IK slot of every pose and checks each by
forward kinematics (``ClosedFormSolver.solve_many``), then keeps the slot on the pose's branch: on a 6-axis arm
8 FK per pose and base, of which one is used. The robustness of a long program (the tolerance box, the event
scan along each DOF) evaluates hundreds of bases this way and the FK of the unused slots dominated it.

A closed form whose slots carry fixed branches (``label_map``, one slot per branch) names the one slot of each
pose's branch in advance. :func:`held_at` solves the closed form unchecked, keeps that slot, and checks it as the
reference does (FK within ``POSITION_TOL`` / ``ROTATION_TOL``, its branch test equal to the pose's label). Where
that check passes, the reference path would have kept exactly this slot: its candidates are the checked slots
labelled with the pose's branch, and a slot whose label map differs can carry the label only as a duplicate of
ours, which the reference relabels by the map. Every pose of a base that fails the check (out of reach, at a
singularity, a label that differs from the map, a solution polished by the reference) is evaluated by the
reference path instead, that pose alone (the reference treats each pose of each base on its own; a whole base
evaluated again cost every slot's FK of every pose where one pose of a long program left its reach). The
result is therefore the reference's, value for value (tests/test_held.py).

SI inside (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .evaluation import targets_in_base
from .ik import POSITION_TOL, ROTATION_TOL, manipulability_of_frames


@dataclass(frozen=True, eq=False)
class ProgramAt:
    """The program (:class:`robustness.Program`) at M bases; built by ``Program.at`` and by :func:`held_at`.

    Attributes:
        q: URDF joint values [rad], shape (M, N, nv) (meaningless where not ``solved``).
        q_controller: controller angles [rad], shape (M, N, nv).
        solved: the pose has a solution on its branch, shape (M, N).
        any_solution: the pose has a solution on some branch, shape (M, N).
        manipulability: sqrt(det(J J^T)) of the task Jacobian, shape (M, N) (0 where not solved).
        S: d q_c / d x_b (eq. 12) [rad/m, rad/rad], shape (M, N, nv, 6), or None.
    """

    q: np.ndarray
    q_controller: np.ndarray
    solved: np.ndarray
    any_solution: np.ndarray
    manipulability: np.ndarray
    S: np.ndarray | None


def held_slots(prog) -> np.ndarray | None:
    """The closed form's slot of each pose's branch, shape (N,), or None where the fast path does not apply.

    It applies to a batched closed form of more than two slots whose ``label_map`` gives each branch exactly one.
    """
    from .ik import ClosedFormSolver

    solver = prog.solver
    label_map = getattr(solver, "label_map", None)
    if not prog.batched or not isinstance(solver, ClosedFormSolver) or label_map is None:
        return None
    label_map = np.asarray(label_map)
    if len(label_map) <= 2:  # two slots (planar 2R): checking both costs less than the held path's fallback
        return None
    n_branches = len(prog.robot.branch_names)
    if sorted(label_map.tolist()) != list(range(n_branches)):
        return None
    slot_of = np.empty(n_branches, dtype=int)
    slot_of[label_map] = np.arange(len(label_map))
    labels = np.asarray(prog.labels)
    if labels.shape != (len(prog.task.poses),) or np.any((labels < 0) | (labels >= n_branches)):
        return None
    return slot_of[labels]


def held_at(prog, X: np.ndarray, jacobians: bool, q_ref: np.ndarray | None) -> ProgramAt | None:
    """:meth:`robustness.Program.at` of bases X (M, 6) [m, rad] by the held slots; None: not applicable.

    Args:
        prog: the program (:class:`robustness.Program`).
        X: bases (M, 6) [m, rad].
        jacobians: also the sensitivities d q_c / d x_b (eq. 12).
        q_ref: taught configurations per base (M, N, nv) [rad], or None (the program's own).
    """
    slots = held_slots(prog)
    if slots is None:
        return None
    robot, task = prog.robot, prog.task
    M, N, nv = len(X), len(task.poses), robot.nv
    R, p = targets_in_base(task, X)
    sols = prog.solver.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3), checked=False)
    S_ = sols.valid.shape[1]
    poses = np.arange(N)
    u = sols.u.reshape(M, N, S_, nv)[:, poses, slots]  # (M, N, nv): the one slot of each pose's branch
    valid = sols.valid.reshape(M, N, S_)[:, poses, slots]
    f = robot.chain.frames(u)
    dp, dR = robot.space.errors(f.tip_R, f.tip_p, R, p)
    ok = valid & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL) & (robot.branch_index(u, f) == prog.labels[None, :])
    trusted = ok.all(axis=1)
    base_ref = np.broadcast_to(prog.q_ref[None], (M, N, nv)) if q_ref is None else q_ref
    # the wrap nearest the taught configuration, as the reference computes it for the kept slot
    k = np.round(np.divide(base_ref - u, prog.turn, out=np.zeros_like(u), where=prog.turn > 0))
    q = u + k * prog.turn
    solved = np.ones((M, N), bool)
    any_solution = np.ones((M, N), bool)
    bad = np.nonzero(~trusted)[0]
    again = (k != 0).any(axis=-1)
    if bad.size:
        # the reference path (every slot checked) for each pose whose held slot did not pass, alone: the
        # reference treats every pose of every base on its own, so the other poses keep the held values
        m, n = np.nonzero(~ok)
        q[m, n], solved[m, n], any_solution[m, n] = _reference_pairs(prog, R[m, n], p[m, n], n, base_ref[m, n])
        again[m, n] = True
    # the frames of q: those of the checked slot where no joint was shifted by 2 pi (q is u there, bit for bit),
    # computed again only where a wrap moved a joint or the reference path chose the configuration
    frames = f if not again.any() else _frames_replaced(robot, f, q, again)
    w = np.where(solved, manipulability_of_frames(robot, frames), 0.0)
    S = prog._sensitivities(X, frames, p) if jacobians else None
    return ProgramAt(q, robot.to_controller(q), solved, any_solution, w, S)


def _reference_pairs(prog, R: np.ndarray, p: np.ndarray, poses: np.ndarray, q_ref: np.ndarray):
    """:meth:`robustness.Program.at`'s reference path for K (base, pose) pairs: every IK slot solved and checked.

    Args:
        R, p: the pairs' targets in the base frame, shapes (K, 3, 3) and (K, 3) [m].
        poses: each pair's pose index (its branch label), shape (K,).
        q_ref: each pair's taught configuration [rad], shape (K, nv).

    Returns:
        (q (K, nv) [rad]: the labelled slot whose 2 pi wrap is nearest the taught configuration, the taught one
        where none; solved (K,): the pose has a solution on its branch; any_solution (K,): on some branch).
    """
    sols = prog.solver.solve_many(R, p)
    on = sols.valid & (sols.branch == prog.labels[poses][:, None])
    ref = q_ref[:, None, :]
    k = np.round(np.divide(ref - sols.u, prog.turn, out=np.zeros_like(sols.u), where=prog.turn > 0))
    near = sols.u + k * prog.turn
    dist = np.where(on, np.max(np.abs(near - ref), axis=-1), np.inf)
    q = near[np.arange(len(near)), np.argmin(dist, axis=-1)]
    solved = on.any(axis=-1)
    return np.where(solved[:, None], q, q_ref), solved, sols.valid.any(axis=-1)


def _frames_replaced(robot, f, q: np.ndarray, rows: np.ndarray):
    """The frames f of a stack (M, N) with the configurations at ``rows`` (M, N) bool replaced by those of q."""
    from .kinematics import Frames

    g = robot.chain.frames(q[rows])
    p, z, tip_p = f.p.copy(), np.array(f.z), f.tip_p.copy()
    p[rows], z[rows], tip_p[rows] = g.p, g.z, g.tip_p

    def rotations():
        R, tip_R = f.R.copy(), f.tip_R.copy()
        R[rows], tip_R[rows] = g.R, g.tip_R
        return R, tip_R

    return Frames(p, z, tip_p, rotations)


@dataclass(frozen=True, eq=False)
class _Slots:
    """Every closed-form solution of every pose at M bases, unchecked, each at its 2 pi wrap nearest the held one.

    Attributes:
        u: the solutions, URDF joint values [rad], shape (M, N, S, nv).
        valid: the closed form has the slot, shape (M, N, S).
        near: ``u`` wrapped by whole turns nearest the held configuration [rad], shape (M, N, S, nv).
        label_map: each slot's branch index, shape (S,).
        R, p: the targets in the base frame (eq. 4-5), shapes (M, N, 3, 3) and (M, N, 3) [m].
    """

    u: np.ndarray
    valid: np.ndarray
    near: np.ndarray
    label_map: np.ndarray
    R: np.ndarray
    p: np.ndarray


def _slots_near(prog, X: np.ndarray, q: np.ndarray) -> _Slots:
    """The slots of every pose at bases X (M, 6) [m, rad], wrapped nearest the held program q (M, N, nv) [rad]."""
    M, N, nv = q.shape
    R, p = targets_in_base(prog.task, X)
    sols = prog.solver.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3), checked=False)
    S_ = sols.valid.shape[1]
    u = sols.u.reshape(M, N, S_, nv)
    k = np.round(np.divide(q[:, :, None] - u, prog.turn, out=np.zeros_like(u), where=prog.turn > 0))
    return _Slots(u, sols.valid.reshape(M, N, S_), u + k * prog.turn, np.asarray(prog.solver.label_map), R, p)


def _inside_limits(robot, cand: np.ndarray, cc: np.ndarray | None = None) -> np.ndarray:
    """Configurations (..., nv) [rad] inside the URDF's and the controller's limits (to 1e-9), shape (...)."""
    cc = robot.to_controller(cand) if cc is None else cc
    tol = 1e-9
    return np.all(
        (cand >= robot.urdf_lower - tol)
        & (cand <= robot.urdf_upper + tol)
        & (cc >= robot.lower - tol)
        & (cc <= robot.upper + tol),
        axis=-1,
    )


def swap_switches(prog, X: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where a ``mixed`` selection would leave the held program: some pose's solution swapped alone is faster.

    For each pose n and each other IK solution of it (a slot on another branch, FK-checked, its 2 pi wrap
    nearest the held configuration, inside the joint limits), the task time with that pose alone replaced:
    the held moves into and out of pose n re-timed, the rest unchanged (eq. 1-2 per move). Where one is
    faster than the held program by more than 1e-9 of its time, the task's own selection (an exact minimum
    over every selection) is not the held program there: a *branch switch*, certainly. A switch that needs
    two or more poses changed at once, none of which alone is faster, is not seen (:mod:`robustness` runs
    the exact mixed selection instead for programs of at most ``BUDGET_POSES`` poses).

    Args:
        prog: the program (``branch: mixed``).
        X: bases (M, 6) [m, rad] where the held program is usable.
        q: the held program there, URDF joint values (M, N, nv) [rad].

    Returns:
        switch (M,) bool; pose (M,) the first pose whose swap is faster (-1 where none); to_branch (M,) the
        branch index of its fastest swap (-1 where none).
    """
    robot, task = prog.robot, prog.task
    tm = task.time_model
    M, N, nv = q.shape
    # unchecked (every slot by the closed form); the few swaps found faster are FK-checked below
    slots = _slots_near(prog, X, q)
    u, label_map, cand, R, p = slots.u, slots.label_map, slots.near, slots.R, slots.p
    S_ = u.shape[2]
    other = slots.valid & (label_map[None, None, :] != prog.labels[None, :, None])
    cc = robot.to_controller(cand)
    other &= _inside_limits(robot, cand, cc)
    qc = robot.to_controller(q)
    gain = np.zeros((M, N, S_))  # the task time's change with pose n's solution replaced by slot s [s]
    held = np.zeros(M)
    for i, j in task.moves:
        t_held = tm.move_times(qc[:, j] - qc[:, i])  # (M,)
        held += t_held
        gain[:, j] += tm.move_times(cc[:, j] - qc[:, i, None]) - t_held[:, None]
        gain[:, i] += tm.move_times(qc[:, j, None] - cc[:, i]) - t_held[:, None]
    faster = other & (gain < -1e-9 * held[:, None, None])  # (M, N, S)
    branch = np.full((M, N, S_), -1)
    idx = np.nonzero(faster)
    if idx[0].size:
        # the solver's own check of a solution: FK within its tolerances, its branch test, not singular
        uf = u[idx]
        f = robot.chain.frames(uf)
        dp, dR = robot.space.errors(f.tip_R, f.tip_p, R[idx[0], idx[1]], p[idx[0], idx[1]])
        b = robot.branch_index(uf, f)
        w = manipulability_of_frames(robot, f)
        good = (dp <= POSITION_TOL) & (dR <= ROTATION_TOL) & (b != prog.labels[idx[1]]) & (w >= prog.w_singular)
        faster[idx] = good
        branch[idx] = np.where(good, b, -1)
    gain = np.where(faster, gain, np.inf)
    any_pose = faster.any(axis=2)
    switch = any_pose.any(axis=1)
    pose = np.where(switch, np.argmax(any_pose, axis=1), -1)
    rows = np.arange(M)
    best = np.argmin(gain[rows, np.maximum(pose, 0)], axis=-1)  # (M,)
    to = np.where(switch, branch[rows, np.maximum(pose, 0), best], -1)
    return switch, pose, to


def selection_switches(prog, X: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where a ``mixed`` selection would leave the held program, by a selection over the held wraps.

    Each pose's options are the held configuration and every other branch's solution (the closed form's slot,
    its 2 pi wrap nearest the held configuration, inside the joint limits); the fastest sequence of options
    over the task's moves (a shortest path over poses, eq. 1-2 per move; for a cycle, one path per option of
    the first pose) is found for every base at once. Where it is faster than the held program by more than
    1e-9 of its time, with every solution it uses FK-checked (the solver's tolerances, its branch test, not
    singular; a solution that fails is removed and the path found again), the task's own selection (an exact
    minimum over every selection, which includes these options) is not the held program there: a *branch
    switch*, certainly. A switch only the other wraps of a solution reach is not seen (:mod:`robustness` runs
    the exact mixed selection instead for programs of at most ``BUDGET_POSES`` poses).

    Args:
        prog: the program (``branch: mixed``).
        X: bases (M, 6) [m, rad] where the held program is usable.
        q: the held program there, URDF joint values (M, N, nv) [rad].

    Returns:
        switch (M,) bool; pose (M,) the first pose whose option changes (-1 where none); to_branch (M,) that
        option's branch index (-1 where none).
    """
    robot, task = prog.robot, prog.task
    tm = task.time_model
    M, N, nv = q.shape
    slots = _slots_near(prog, X, q)
    u, label_map, valid, near, R, p = slots.u, slots.label_map, slots.valid, slots.near, slots.R, slots.p
    # each slot's wraps also chained along the poses (nearest the previous pose's same slot, where it exists):
    # a switch of several poses in a row follows its own wraps, not the held program's
    chain = near.copy()
    for n in range(1, N):
        kc = np.round(np.divide(chain[:, n - 1] - u[:, n], prog.turn, out=np.zeros_like(u[:, n]), where=prog.turn > 0))
        chain[:, n] = np.where(valid[:, n - 1, :, None], u[:, n] + kc * prog.turn, near[:, n])
    cand = np.concatenate([q[:, :, None], near, chain], axis=2)  # option 0: the held configuration
    cc = robot.to_controller(cand)  # (M, N, O, nv)
    inside = _inside_limits(robot, cand, cc)
    other = valid & (label_map != prog.labels[:, None])[None]
    allowed = np.concatenate([np.ones((M, N, 1), bool), other, other], axis=2)
    allowed &= inside
    allowed[:, :, 0] = True
    moves = task.moves
    # move times between every pair of options, (M, nm, O, O) [s]
    T = np.stack([tm.move_times(cc[:, j, None, :] - cc[:, i, :, None]) for i, j in moves], axis=1)
    held = T[:, :, 0, 0].sum(axis=1)
    checked = np.zeros_like(allowed)
    checked[:, :, 0] = True
    branch = np.full(allowed.shape, -1)
    branch[:, :, 0] = prog.labels[None]
    switch = np.zeros(M, bool)
    pick = np.zeros((M, N), int)
    todo = np.arange(M)
    for _ in range(N + 1):  # each round removes at least one failing solution of every base it repeats
        if not todo.size:
            break
        t_best, path = _fastest_path(T[todo], allowed[todo], task.cycle)
        faster = t_best < held[todo] * (1 - 1e-9)
        todo, path = todo[faster], path[faster]
        if not todo.size:
            break
        need = ~checked[todo[:, None], np.arange(N)[None], path] & (path > 0)  # (A, N)
        a, n = np.nonzero(need)
        if a.size:
            m, s = todo[a], path[a, n]
            uf = cand[m, n, s]
            f = robot.chain.frames(uf)
            dp, dR = robot.space.errors(f.tip_R, f.tip_p, R[m, n], p[m, n])
            b = robot.branch_index(uf, f)
            good = (dp <= POSITION_TOL) & (dR <= ROTATION_TOL) & (b != prog.labels[n])
            good &= manipulability_of_frames(robot, f) >= prog.w_singular
            checked[m, n, s] = True
            branch[m, n, s] = np.where(good, b, -1)
            allowed[m, n, s] = good
            retry = np.zeros(M, bool)
            retry[m[~good]] = True
        else:
            retry = np.zeros(M, bool)
        done = ~retry[todo]
        switch[todo[done]] = True
        pick[todo[done]] = path[done]
        todo = todo[~done]
    changed = pick != 0
    pose = np.where(switch, np.argmax(changed, axis=1), -1)
    rows = np.arange(M)
    to = np.where(switch, branch[rows, np.maximum(pose, 0), pick[rows, np.maximum(pose, 0)]], -1)
    return switch, pose, to


def _fastest_path(T: np.ndarray, allowed: np.ndarray, cycle: bool) -> tuple[np.ndarray, np.ndarray]:
    """The fastest sequence of options: T (M, nm, O, O) move times [s], allowed (M, N, O); (times (M,), path (M, N)).

    The moves are (n, n + 1) for n < N - 1, then (N - 1, 0) for a cycle (Task.moves); a cycle fixes the first
    pose's option on an extra axis and closes the path with its move.
    """
    M, N, n_opt = allowed.shape
    first = np.where(allowed[:, 0], 0.0, np.inf)  # (M, O)
    if cycle:
        cost = np.where(np.eye(n_opt, dtype=bool)[None], first[:, :, None], np.inf)  # (M, O0, O)
    else:
        cost = first[:, None, :]  # (M, 1, O)
    back = np.empty((N - 1, *cost.shape), dtype=np.int64)
    for n in range(N - 1):
        tot = cost[..., :, None] + T[:, None, n]  # (M, O0, O, O')
        back[n] = np.argmin(tot, axis=-2)
        cost = np.take_along_axis(tot, back[n][..., None, :], axis=-2)[..., 0, :]
        cost = np.where(allowed[:, None, n + 1], cost, np.inf)
    if cycle:
        cost = cost + np.swapaxes(T[:, N - 1], -1, -2)[:, :, :]  # (M, O0, O_last): the move back to pose 0's option
    flat = cost.reshape(M, -1)
    best = np.argmin(flat, axis=1)
    o0, last = np.unravel_index(best, cost.shape[1:])
    t = flat[np.arange(M), best]
    path = np.empty((M, N), dtype=np.int64)
    path[:, N - 1] = last
    rows = np.arange(M)
    for n in range(N - 2, -1, -1):
        path[:, n] = back[n][rows, o0, path[:, n + 1]]
    return t, path


class HeldMemo:
    """:meth:`robustness.Program.at` (with Jacobians) of the bases already evaluated, by their exact coordinates.

    Cached state of one certificate (:func:`robustness.certify_box`): halving a cell along a DOF gives children
    whose samples repeat some of the parent's (the vertices on the parent's faces, its centre and face centres
    along the split DOF) and each other's (the vertices of their common face). The program at a base depends on
    that base alone (every pose of every base is solved and continued on its own), so a base whose six
    coordinates are equal bit for bit to one evaluated before takes the stored rows, and only the others are
    evaluated, in one batch.

    Args:
        prog: the program (:class:`robustness.Program`).
    """

    def __init__(self, prog):
        self.prog = prog
        self._rows: dict[bytes, tuple] = {}
        self.hits = 0  # bases taken from the memo (for the record, benchmarks/bench_robustness_scale.py)

    def at(self, X: np.ndarray) -> ProgramAt:
        """The program at bases X (M, 6) [m, rad], with Jacobians, as ``prog.at(X)`` gives it."""
        X = np.asarray(X, float)
        keys = [x.tobytes() for x in X]
        new = list(dict.fromkeys(k for k in keys if k not in self._rows))
        self.hits += len(keys) - len(new)
        if new:
            first = {k: i for i, k in reversed(list(enumerate(keys)))}
            P = self.prog.at(X[[first[k] for k in new]])
            for r, k in enumerate(new):
                self._rows[k] = (P.q[r], P.q_controller[r], P.solved[r], P.any_solution[r], P.manipulability[r], P.S[r])
        rows = [self._rows[k] for k in keys]
        return ProgramAt(*(np.stack([row[f] for row in rows]) for f in range(6)))
