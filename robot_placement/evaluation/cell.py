"""Collisions in the choice of solutions: a colliding configuration is not a solution, a colliding move not a choice.

Two stages, on the evaluator's options (:mod:`.evaluator`), only for a task with obstacles or self-collision on:

* :func:`free_slots`, before the selection, for ``mixed`` (each pose on its own branch): every IK solution slot
  in collision (or closer than the clearance) is removed, so the selection chooses among the free ones, exactly;
* :func:`check_options`, after the selection, lazily and best first: per base the option stage 5 would pick
  (the fastest, ties by branch order) is checked (its poses, unless :func:`free_slots` did that, and with
  ``paths: true`` its moves); one that collides gets time inf and the next fastest is checked, until one is free
  or none is left. A single branch has one solution per pose (its wraps do not change the geometry), so this is
  exact for ``auto`` and named branches. A ``mixed`` choice whose move collides is dropped whole (its other slot
  sequences are not searched; conservative, docs/collisions.md).

With ``check_all`` (one base, :func:`robot_placement.evaluate`) every option is checked, so that the branch times
reported are collision-free; in a batch the options slower than the chosen one keep their unchecked times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ik import IKSolutions
from .results import Option

MIXED = "mixed"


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
        hit[at] = cell.collides(X[at[0]], sols.u[at])
    valid = sols.valid & ~hit
    return IKSolutions(sols.u, valid, sols.branch, sols.manipulability, sols.checked), hit.sum(axis=2)


def _option_collides(cell, task, X: np.ndarray, q: np.ndarray, poses: bool) -> np.ndarray:
    """Which of K bases' chosen configurations q (K, N, nv) collide at a pose or (paths) along a move."""
    K, N, nv = q.shape
    out = np.zeros(K, dtype=bool)
    if poses:
        out |= cell.collides(np.repeat(X, N, axis=0), q.reshape(-1, nv)).reshape(K, N).any(axis=1)
    if cell.options.paths and task.moves:
        live = np.nonzero(~out)[0]
        if len(live):
            starts = np.array([i for i, _ in task.moves])
            ends = np.array([j for _, j in task.moves])
            nm = len(starts)
            ua = q[live][:, starts].reshape(-1, nv)
            ub = q[live][:, ends].reshape(-1, nv)
            hit = cell.paths_collide(np.repeat(X[live], nm, axis=0), ua, ub).reshape(len(live), nm)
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
) -> CellVerdict:
    """Set the time of every colliding option to inf, lazily best first (in place; see the module docstring).

    Args:
        options: the evaluator's options by name, shapes (M, ...).
        pick: stage 5, ``(options, branch) -> (first, names)`` (the evaluator's ``_pick``).
        masked: the poses were checked by :func:`free_slots` (only the moves remain).
        check_all: check every option with a finite time, not only the one picked.
        slots_hit: from :func:`free_slots`, shape (M, N), or zeros.
        reach: :func:`reach_of` the solutions before :func:`free_slots`, shape (M,).
    """
    M = len(X)
    before = {b: o.time.copy() for b, o in options.items()}
    checked = {b: np.zeros(M, dtype=bool) for b in options}
    pose_check = not masked
    if not pose_check and not cell.options.paths:
        checked = {b: np.ones(M, dtype=bool) for b in options}

    def check(b: str, rows: np.ndarray) -> None:
        o = options[b]
        hit = _option_collides(cell, task, X[rows], o.q[rows], pose_check)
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
