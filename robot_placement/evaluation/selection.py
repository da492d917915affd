"""The ``mixed`` selection: the solution slot of every pose and the wraps, least over every choice.

:func:`best_slots` is a Viterbi over slots on the lane bound (:func:`bound_costs`);
:func:`exact_mixed` proves its answer least or finds the least where a lane winds (see
docs/evaluation.md).
"""

from __future__ import annotations

import numpy as np

from .dp import is_cycle, viterbi
from .wraps import MAX_JOINT_LANES, Candidates, Selection, along_path, joint_time, move_bound

PRODUCT_DP_VALUES = 1 << 22  # bases x states^3 of one batch of the slot-and-lane programme (32 MB a float array)


def best_slots(costs: list[np.ndarray], moves, mask: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Slot sequences minimizing the lane bound (a Viterbi over slots), mask shape (M, N, S) -> (M, N).

    Used for ``mixed`` (each pose on any branch); with cycles the start slot is part of the state.
    Ties within 1e-9 of the least time (the two wrist branches of a spherical wrist take exactly
    as long) are decided by branch order, ``labels`` (M, N, S), not by rounding or slot order.
    The bound is exact where every lane reaches it (:func:`along_path`); :func:`exact_mixed`
    settles the other bases.

    Args:
        costs: per move, its lane bound between every pair of slots (:func:`bound_costs`).
    """
    by_move = dict(zip(moves, costs, strict=True))
    return viterbi(lambda pa, pb: by_move[pa, pb], mask, labels, moves, np.arange(mask.shape[2]))


def _rows(c: Candidates, rows) -> Candidates:
    """The candidates of some bases only (rows: indices or a slice)."""
    return Candidates(c.u[rows], c.Q[rows], c.V[rows], c.V_ok[rows], c.ok[rows], c.C, c.lanes)


def _slots_of(c: Candidates, order: np.ndarray) -> Candidates:
    """The candidates with the slots of each base and pose reordered and cut, order shape (M, N, S')."""

    def take(a):
        o = order.reshape(order.shape + (1,) * (a.ndim - 3))
        return np.take_along_axis(a, o, axis=2)

    return Candidates(take(c.u), take(c.Q), take(c.V), take(c.V_ok), take(c.ok), c.C, c.lanes)


def bound_costs(c: Candidates, time_model, moves, mask: np.ndarray) -> list[np.ndarray]:
    """Per move pa -> pb, its lane bound between every pair of usable slots [s], shape (M, S, S) each.

    The time of the move with each lane at its least motion over the shifts (:func:`move_bound`);
    inf where a slot is not usable.
    """
    s = np.arange(mask.shape[2])
    out = []
    for pa, pb in moves:
        d = move_bound(c, pa, pb, s[None, :, None], s[None, None, :])
        t = time_model.joint_times(d).max(axis=-1)
        out.append(np.where(mask[:, pa, :, None] & mask[:, pb, None, :], t, np.inf))
    return out


def _through(costs: list[np.ndarray], mask: np.ndarray, moves) -> np.ndarray:
    """Least lane bound of a slot sequence through each slot of each pose [s], shape (M, N, S).

    A forward and a backward pass of the bound's Viterbi over the moves' ``costs``
    (:func:`bound_costs`), the start slot kept in the state so that a cycle closes on it;
    the move overhead is not included.
    """
    M, N, S = mask.shape
    cycle = is_cycle(moves, N)
    close = costs[-1] if cycle else None
    costs = costs[:-1] if cycle else costs
    fwd = [np.where(np.eye(S, dtype=bool)[None] & mask[:, 0, None, :], 0.0, np.inf)]  # (M, s0, s)
    for k in costs:
        fwd.append((fwd[-1][:, :, :, None] + k[:, None, :, :]).min(axis=2))
    bwd = [np.swapaxes(close, 1, 2) if cycle else np.zeros((M, S, S))]  # (M, s0, s): to the end
    for k in reversed(costs):
        bwd.append((k[:, None, :, :] + bwd[-1][:, :, None, :]).min(axis=3))
    bwd.reverse()
    return np.stack([(f + b).min(axis=1) for f, b in zip(fwd, bwd, strict=True)], axis=1)


def _slot_lane_dp(c: Candidates, time_model, moves, mask, labels, group: tuple[int, ...]) -> np.ndarray:
    """Slots of least time with the shifts of the lanes in ``group`` chosen exactly, the others relaxed.

    The state of a pose is (slot, shift of each lane in the group); every other lane moves
    its least motion in each move (:func:`move_bound`), a relaxation: the least of this
    programme is a lower bound of the task time over every slot sequence and every wrap,
    and it is the task time of its own slot sequence wherever the other lanes reach their
    least motions along it (:func:`exact_mixed` checks that). Batches above
    ``PRODUCT_DP_VALUES`` are split.

    Args:
        mask: usable slots, shape (M, N, S); labels: their branch indices, shape (M, N, S).
        group: lane indices (into ``c.lanes``).

    Returns:
        the slot of each pose, shape (M, N).
    """
    M, N, S = mask.shape
    lanes = c.lanes
    # each slot's valid shifts first: a lane takes at most 2 of its 3 turns at one slot (+-360 deg)
    Vs, oks = [], []
    for lane in group:
        ok_l = c.V_ok[:, :, :, lane, :] & mask[..., None]
        order = np.argsort(~ok_l, axis=-1, kind="stable")[..., : max(int(ok_l.sum(axis=-1).max(initial=1)), 1)]
        Vs.append(np.take_along_axis(c.V[:, :, :, lane, :], order, axis=-1))
        oks.append(np.take_along_axis(ok_l, order, axis=-1))
    Ks = [V.shape[-1] for V in Vs]
    A = int(np.prod(Ks))
    P = S * A
    if M > 1 and M * P**3 > PRODUCT_DP_VALUES:
        h = M // 2
        return np.vstack(
            [
                _slot_lane_dp(_rows(c, part), time_model, moves, mask[part], labels[part], group)
                for part in (slice(0, h), slice(h, M))
            ]
        )
    index = np.unravel_index(np.arange(A), Ks)  # per lane, its shift in each product state
    ctrl = [int(lanes.ctrl[lane]) for lane in group]
    ok = np.all([ok_l[..., a] for ok_l, a in zip(oks, index, strict=True)], axis=0)
    ok = ok.reshape(M, N, P)  # state (s, a) -> s * A + a
    V = [V_l[..., a].reshape(M, N, P) for V_l, a in zip(Vs, index, strict=True)]
    keys = np.repeat(labels, A, axis=2)
    s = np.arange(S)

    def cost(pa, pb):  # (M, P, P)
        d = move_bound(c, pa, pb, s[None, :, None], s[None, None, :])  # (M, S, S, nv)
        t = time_model.joint_times(d)
        t[..., ctrl] = 0.0
        t = np.repeat(np.repeat(t.max(axis=-1), A, axis=1), A, axis=2)
        for Vl, i in zip(V, ctrl, strict=True):
            t = np.maximum(t, joint_time(time_model, i, np.abs(Vl[:, pb, None, :] - Vl[:, pa, :, None])))
        return np.where(ok[:, pa, :, None] & ok[:, pb, None, :], t, np.inf)

    starts = np.nonzero(ok[:, 0].any(axis=0))[0]
    if not len(starts):
        return np.zeros((M, N), dtype=int)
    return viterbi(cost, ok, keys, moves, starts) // A


def exact_mixed(c: Candidates, time_model, moves, mask, labels, costs: list[np.ndarray], sel: Selection) -> Selection:
    """Make a ``mixed`` selection least over every slot sequence and every wrap (in place).

    Long on purpose: the pruning and the growing lane set are one fixed-point loop over the same rows.

    The Viterbi of :func:`best_slots` minimizes the lane bound, a lower bound of the task
    time of every slot sequence; where its slots reach the bound (no lane failed) their
    time is the least of all. Elsewhere, with T the time of those slots:

    1. only slot sequences of bound below T can be faster: a slot through which every
       sequence has a bound of at least T (forward and backward bound passes) is dropped;
       a base where only the chosen slots remain is settled;
    2. on the slots left, a set F of lanes (those that failed) is chosen exactly together
       with the slots (:func:`_slot_lane_dp`), the other lanes relaxed to their least motion;
       the least of that programme is a lower bound over every choice, and it is reached by
       its own slots when the lanes failing along them lie in F. Otherwise those lanes join
       F and the programme runs again: F only grows, so this ends; a base whose F exceeds
       ``MAX_JOINT_LANES`` lanes stays ``exact = False`` for the full dynamic programme.

    Args:
        mask: usable slots, shape (M, N, S); labels: their branch indices, shape (M, N, S).
        costs: the moves' lane bounds (:func:`bound_costs`), as for :func:`best_slots`.
        sel: the selection along :func:`best_slots`' slots (:func:`along_path`).

    Returns:
        ``sel``, its rows replaced where other slots are faster.
    """
    todo = np.nonzero(sel.exact & sel.failed.any(axis=1))[0]
    if not len(todo):
        return sel
    sub, sub_mask = _rows(c, todo), mask[todo]
    overhead = len(moves) * time_model.move_overhead_s
    through = _through([k[todo] for k in costs], sub_mask, moves) + overhead
    keep = sub_mask & (through < sel.time[todo, None, None] * (1 - 1e-12))
    alone = (keep.sum(axis=2) <= 1).all(axis=1)  # only the chosen slots can reach below T
    groups: dict[tuple[int, ...], list[int]] = {}
    for i in np.nonzero(~alone)[0]:
        groups.setdefault(tuple(np.nonzero(sel.failed[todo[i]])[0]), []).append(int(i))
    while groups:
        group, members = groups.popitem()
        at = np.array(members)
        rows = todo[at]
        if len(group) > MAX_JOINT_LANES:
            sel.exact[rows] = False
            continue
        k = keep[at]
        width = int(k.sum(axis=2).max())
        order = np.argsort(~k, axis=2, kind="stable")[:, :, :width]  # the slots left, first
        part = _rows(sub, at)
        cut = _slots_of(part, order)
        cut_mask = np.take_along_axis(k, order, axis=2)
        cut_labels = np.take_along_axis(labels[rows], order, axis=2)
        slots = _slot_lane_dp(cut, time_model, moves, cut_mask, cut_labels, group)
        slots = np.take_along_axis(order, slots[:, :, None], axis=2)[:, :, 0]
        new = along_path(part, time_model, moves, slots)
        for j, m in enumerate(rows):
            more = set(np.nonzero(new.failed[j])[0]) - set(group)
            if not new.exact[j]:
                sel.exact[m] = False
            elif more:
                groups.setdefault(tuple(sorted(set(group) | more)), []).append(int(at[j]))
            elif new.time[j] < sel.time[m]:
                sel.time[m], sel.slots[m], sel.q[m], sel.failed[m] = new.time[j], new.slots[j], new.q[j], new.failed[j]
    return sel
