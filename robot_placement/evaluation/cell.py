"""Collisions in the choice of solutions: a colliding configuration is not a solution, a colliding move not a choice.

Two stages, on the evaluator's options (:mod:`.evaluator`), only for a task with obstacles or self-collision on:

* :func:`free_slots`, before the selection, for ``mixed`` (each pose on its own branch): every IK solution slot
  in collision (or closer than the clearance) is removed, so the selection chooses among the free ones, exactly;
* :func:`check_options`, after the selection, lazily and best first: per base the option stage 5 would pick
  (the fastest, ties by branch order) is checked (its poses, unless :func:`free_slots` did that, and with
  ``paths: true`` its moves); one that collides gets time inf and the next fastest is checked, until one is free
  or none is left. A single branch has one solution per pose (its wraps do not change the geometry), so this is
  exact for ``auto`` and named branches. A ``mixed`` choice whose move collides is chosen again exactly by
  :func:`free_sequence` (a dynamic programme over every free solution and wrap of each pose, the colliding moves
  removed lazily) when the evaluator passes its ``repair``; without it the base is dropped whole (conservative).

With ``check_all`` (one base, :func:`robot_placement.evaluate`) every option is checked, so that the branch times
reported are collision-free; in a batch the options slower than the chosen one keep their unchecked times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ik import IKSolutions
from .dp import backtrack, is_cycle
from .results import Option

MIXED = "mixed"
NEAR_BATCH = 32  # free_sequence's first batch of moves besides the least sequence's; doubled every round
MAX_NEAR_BATCH = 4096  # ... up to this many (a round's cost is mostly its overhead while its batch is small)


@dataclass(frozen=True, eq=False)
class CellVerdict:
    """What the collision checks did to M bases' options.

    Attributes:
        before: each option's time before the checks [s], shape (M,) per option name.
        collides: the base had an option before the checks and has none after, shape (M,).
        slots_hit: IK solution slots removed as colliding, shape (M, N) counts (zeros without :func:`free_slots`).
    """

    before: dict[str, np.ndarray]
    collides: np.ndarray
    slots_hit: np.ndarray


def reach_of(sols: IKSolutions) -> np.ndarray:
    """Every pose has an IK solution (joint limits aside), shape (M,)."""
    return sols.valid.any(axis=2).all(axis=1)


def free_slots(cell, X: np.ndarray, sols: IKSolutions) -> tuple[IKSolutions, np.ndarray]:
    """The IK solutions without the slots in collision, and how many were removed per base and pose (M, N).

    Args:
        X: the bases [m, rad], shape (M, 6); ``sols`` shapes (M, N, S, ...).
    """
    M, N, S = sols.valid.shape
    at = np.nonzero(sols.valid)
    hit = np.zeros_like(sols.valid)
    if len(at[0]):
        hit[at] = cell.collides(X, sols.u[at], at[0])
    valid = sols.valid & ~hit
    return IKSolutions(sols.u, valid, sols.branch, sols.manipulability, sols.checked), hit.sum(axis=2)


def _option_collides(cell, task, X: np.ndarray, q: np.ndarray, poses: bool, parts=None) -> np.ndarray:
    """Which of K bases' chosen configurations q (K, N, nv) collide at a pose or (paths) along a move.

    ``parts``: :func:`robot_placement.poses.base_parts` of X (made once by the caller), or None."""
    K, N, nv = q.shape
    out = np.zeros(K, dtype=bool)
    if parts is None:
        from ..poses import base_parts

        parts = base_parts(X)
    if poses:
        at = np.repeat(np.arange(K), N)
        out |= cell.collides(X, q.reshape(-1, nv), at, parts).reshape(K, N).any(axis=1)
    if cell.options.paths and task.moves:
        live = np.nonzero(~out)[0]
        if len(live):
            starts = np.array([i for i, _ in task.moves])
            ends = np.array([j for _, j in task.moves])
            nm = len(starts)
            ua = q[live][:, starts].reshape(-1, nv)
            ub = q[live][:, ends].reshape(-1, nv)
            rows = np.repeat(live, nm)
            hit = cell.paths_collide(X[rows], ua, ub, parts[rows]).reshape(len(live), nm)
            out[live] |= hit.any(axis=1)
    return out


def check_options(
    cell,
    task,
    X: np.ndarray,
    options: dict[str, Option],
    pick,
    branch: str,
    masked: bool,
    check_all: bool,
    slots_hit: np.ndarray,
    reach: np.ndarray,
    repair=None,
) -> CellVerdict:
    """Set the time of every colliding option to inf, lazily best first (in place; see the module docstring).

    Args:
        options: the evaluator's options by name, shapes (M, ...).
        pick: stage 5, ``(options, branch) -> (first, names)`` (the evaluator's ``_pick``).
        masked: the poses were checked by :func:`free_slots` (only the moves remain).
        check_all: check every option with a finite time, not only the one picked.
        slots_hit: from :func:`free_slots`, shape (M, N), or zeros.
        reach: :func:`reach_of` the solutions before :func:`free_slots`, shape (M,).
        repair: for ``mixed`` with ``paths: true``, ``rows -> fixed``: chooses the rows' solutions again among the
            free ones with the moves checked (in place, :func:`free_sequence`) and says which rows found one;
            None drops a colliding mixed choice whole.
    """
    M = len(X)
    before = {b: o.time.copy() for b, o in options.items()}
    checked = {b: np.zeros(M, dtype=bool) for b in options}
    pose_check = not masked
    if not pose_check and not cell.options.paths:
        checked = {b: np.ones(M, dtype=bool) for b in options}

    from ..poses import base_parts

    parts = base_parts(X)  # the free flyer's part of every base, once for every round of checks

    def check(b: str, rows: np.ndarray) -> None:
        o = options[b]
        hit = _option_collides(cell, task, X[rows], o.q[rows], pose_check, parts[rows])
        if b == MIXED and repair is not None and masked and hit.any():  # only moves can collide here
            at = np.nonzero(hit)[0]
            hit[at[repair(rows[at])]] = False
        o.time[rows[hit]] = np.inf
        checked[b][rows] = True

    if check_all:
        for b, o in options.items():
            rows = np.nonzero(np.isfinite(o.time) & ~checked[b])[0]
            if len(rows):
                check(b, rows)
    else:
        while True:
            first, names = pick(options, branch)
            if branch == MIXED:
                chosen = np.zeros(M, dtype=int)
            else:
                chosen = np.asarray(first)
            todo = False
            for i, b in enumerate(names):
                rows = np.nonzero((chosen == i) & np.isfinite(options[b].time) & ~checked[b])[0]
                if len(rows):
                    check(b, rows)
                    todo = True
            if not todo:
                break
        if MIXED in options and branch != MIXED:  # auto's note on a faster mixed choice: only a free one
            rows = np.nonzero(np.isfinite(options[MIXED].time) & ~checked[MIXED])[0]
            if len(rows):
                check(MIXED, rows)
    was = np.zeros(M, dtype=bool)
    now = np.zeros(M, dtype=bool)
    for b, o in options.items():
        if b == MIXED and branch != MIXED:
            continue
        was |= np.isfinite(before[b])
        now |= np.isfinite(o.time)
    collides = ~now & (was | ((slots_hit.sum(axis=1) > 0) & reach))
    return CellVerdict(before, collides, slots_hit)


def _least_sequence(costs: list[np.ndarray], cycle: bool) -> tuple[list[int], float]:
    """One candidate per pose minimizing the sum of the move costs (a dynamic programme; a cycle keeps its start).

    Args:
        costs: per move k -> k + 1 (and N - 1 -> 0 for a cycle, last), the cost between every pair of candidates,
            shape (K_k, K_k+1).

    Returns:
        the chosen index per pose and the least sum (inf when every sequence has an infinite move).
    """
    chain = costs[:-1] if cycle else costs
    k0 = costs[0].shape[0]
    best = np.where(np.eye(k0, dtype=bool), 0.0, np.inf) if cycle else np.zeros((1, k0))  # (start, current)
    back = []
    for c in chain:
        tot = best[:, :, None] + c[None]
        back.append(np.argmin(tot, axis=1)[None])
        best = tot.min(axis=1)
    if cycle:
        best = best + costs[-1].T
    s0, last = np.unravel_index(int(np.argmin(best)), best.shape)
    path = backtrack(back, np.array([s0]), np.array([last]))[0].tolist()
    return path, float(best[s0, last])


def _near_moves(costs, checked, moves, limit: int, have: set) -> list[tuple[int, int, int]]:
    """The ``limit`` unchecked moves on the least sequences, checked in the same batch as the least one's.

    Only a speed-up (fewer rounds of :func:`free_sequence`; the answer does not depend on it): the least time through
    a move (i, j) of move k is bounded below by the least from pose 0 to i, the move, and the least from j on (a
    cycle's start is not matched here, which only widens the set); the moves of least bound come first.
    """
    n = len(moves)
    fwd = [np.zeros(costs[0].shape[0])]
    for c in costs[: n - 1]:
        fwd.append((fwd[-1][:, None] + c).min(axis=0))
    bwd = [np.zeros(costs[-1].shape[1])]
    for c in reversed(costs[1:]):
        bwd.append((c + bwd[-1][None, :]).min(axis=1))
    bwd.reverse()  # bwd[k]: from the end of move k on
    through = [np.where(checked[k], np.inf, fwd[k][:, None] + c + bwd[k][None, :]) for k, c in enumerate(costs)]
    flat = np.concatenate([t.ravel() for t in through])
    take = min(limit + len(have), int(np.isfinite(flat).sum()))
    if not take:
        return []
    best = np.argpartition(flat, take - 1)[:take]
    best = best[np.argsort(flat[best], kind="stable")]
    starts = np.cumsum([0] + [t.size for t in through])
    k = np.searchsorted(starts, best, side="right") - 1
    out = []
    for kk, f in zip(k.tolist(), (best - starts[k]).tolist(), strict=True):
        i, j = divmod(f, costs[kk].shape[1])
        if (kk, i, j) not in have:
            out.append((kk, i, j))
    return out[:limit]


def free_sequence(cell, task, x_b: np.ndarray, cands: list[np.ndarray]) -> tuple[float, np.ndarray] | None:
    """The fastest choice of one configuration per pose whose moves' joint-interpolated paths are free.

    Exact over ``cands``: a dynamic programme over the candidates of every pose (:func:`_least_sequence`, move
    times from the controller angles as the selection's, eq. 2), the moves checked lazily: the least sequence's
    unchecked moves are checked (:meth:`Cell.paths_collide`), a colliding one gets time inf and the programme runs
    again, until the least sequence's moves are all free (no other sequence is faster: every move not yet checked
    was counted at its time, a lower bound) or none is left. Each round checks at least one new move, so it ends.

    Args:
        x_b: the base [m, rad], shape (6,).
        cands: per pose, the URDF values of its collision-free solutions with every wrap inside the limits [rad],
            shape (K_k, nv) each (the poses themselves are not checked here).

    There is no budget of move checks: one made the answer depend on the batch size and reported bases as
    colliding that have a free sequence (2 of 30 bases of the CoBRA task whitman2020_3g3o_72 on its 9^3 grid).
    Proving that no sequence is free can take every pair of candidates of a move; a colliding move costs few
    samples (:meth:`Cell.paths_collide` checks coarse to fine).

    Returns:
        (task time [s], the configurations (N, nv)), or None when every sequence has a colliding move.
    """
    robot, tm = task.robot, task.time_model
    N = len(cands)
    if any(not len(c) for c in cands):
        return None
    if N == 1 or not task.moves:
        return 0.0 + len(task.moves) * tm.move_overhead_s, np.array([c[0] for c in cands])
    moves = list(task.moves)
    cycle = is_cycle(moves, N)
    if moves != [(k, k + 1) for k in range(N - 1)] + ([(N - 1, 0)] if cycle else []):
        return None  # a chain of moves or a cycle only; else the caller keeps the conservative answer
    Qc = [robot.to_controller(c) for c in cands]
    costs = [tm.joint_times(Qc[b][None] - Qc[a][:, None]).max(axis=2) for a, b in moves]
    checked = [np.zeros(c.shape, dtype=bool) for c in costs]
    batch = NEAR_BATCH
    while True:
        path, total = _least_sequence(costs, cycle)
        if not np.isfinite(total):
            return None
        todo = [(k, path[a], path[b]) for k, (a, b) in enumerate(moves) if not checked[k][path[a], path[b]]]
        if not todo:
            return total + len(moves) * tm.move_overhead_s, np.array([cands[k][i] for k, i in enumerate(path)])
        todo += _near_moves(costs, checked, moves, batch, set(todo))
        batch = min(2 * batch, MAX_NEAR_BATCH)
        ua = np.array([cands[moves[k][0]][i] for k, i, _ in todo])
        ub = np.array([cands[moves[k][1]][j] for k, _, j in todo])
        hit = cell.paths_collide(np.tile(x_b, (len(todo), 1)), ua, ub)
        for (k, i, j), h in zip(todo, hit, strict=True):
            checked[k][i, j] = True
            if h:
                costs[k][i, j] = np.inf
