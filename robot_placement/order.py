"""Free visiting order: the rules a task's order keeps, and the order of least time for given move costs.

A task with ``order: free`` may visit its poses in any order that keeps the rules of a
:class:`VisitOrder`: ``start`` first, ``end`` last, each group consecutive and in its own order.
The best order at one base is a generalized travelling-salesman problem (GTSP): every pose is a
cluster of nodes, its usable IK solutions (slots), one node is visited per cluster, and the cost
of the arc (pose a, slot s) -> (pose b, slot s') is the move time between them (eq. 2), open or
closed into a cycle:

    min over orders pi and slots sigma of  sum_m  t(pi_m, sigma_m -> pi_{m+1}, sigma_{m+1})

:func:`solve_order` takes those costs as an array and returns the order found with a lower bound
over every order:

* up to ``EXACT_MAX_POSES`` poses the exact Held-Karp dynamic programme over (subset of poses
  visited, last node), ``O(2^N V^2)`` for V nodes (numba): the bound is the optimum, gap 0;
* above, LKH-3 (``elkai``): for ``mixed`` first on the whole GTSP after the Noon-Bean transform
  to an ATSP, then on the poses with each pose's slot fixed, alternating with the exact Viterbi of
  the slots along the order until neither improves or the time limit is reached. The lower bound
  is the Held-Karp 1-tree bound (subgradient ascent) on the symmetric least cost between two poses
  over their slots; it relaxes every rule, so it bounds the constrained problem too. The gap
  ``(cost - bound) / cost`` is reported.

Inside, pose numbers are 0-based; the task file's ``start``, ``end`` and ``groups`` are 1-based.
"""

from __future__ import annotations

import time as _time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .exceptions import TaskError

ORDER_KEYS = ("order", "start", "end", "groups")
EXACT_MAX_POSES = 12  # Held-Karp up to here: 2^12 subsets x V^2 arcs (V = poses x slots) stays below 0.1 s
TIME_LIMIT_S = 10.0  # the heuristic's budget for one order; it returns its best order with its proven gap
LKH_RUNS = 4  # LKH runs per call (each is a full Lin-Kernighan-Helsgaun search from a new start)
LKH_UNIT_S = 1e-5  # LKH takes integer costs: move times in units of 10 us (the order found is re-timed exactly)
ONE_TREE_ITERATIONS = 120  # subgradient steps of the 1-tree bound


@dataclass(frozen=True)
class VisitOrder:
    """The rules of a free visiting order (0-based pose numbers).

    Attributes:
        start: the pose visited first, or None.
        end: the pose visited last, or None (in a cycle: the one before the move back to the first).
        groups: runs of poses visited consecutively in the given order.
    """

    start: int | None = None
    end: int | None = None
    groups: tuple[tuple[int, ...], ...] = ()

    def check(self, n_poses: int) -> None:
        """Raises TaskError (one line, the key and the fix) when the rules cannot be kept with ``n_poses``."""
        if n_poses < 3:
            raise TaskError(
                f"order: free needs at least 3 poses to choose an order, the task has {n_poses}; "
                "drop order: free or add poses"
            )
        for key, k in (("start", self.start), ("end", self.end)):
            if k is not None and not 0 <= k < n_poses:
                raise TaskError(f"{key}: {k + 1} names no pose; give a pose number from 1 to {n_poses}")
        if self.start is not None and self.start == self.end:
            raise TaskError(f"start and end both name pose {self.start + 1}; give two different poses")
        seen: dict[int, int] = {}
        for g, group in enumerate(self.groups):
            if len(group) < 2:
                raise TaskError(f"groups[{g}] has {len(group)} pose(s); a group lists at least 2 poses")
            for k in group:
                if not 0 <= k < n_poses:
                    raise TaskError(f"groups[{g}] names pose {k + 1}, which does not exist; use 1 to {n_poses}")
                if k in seen:
                    where = f"groups[{seen[k]}] and groups[{g}]" if seen[k] != g else f"groups[{g}] twice"
                    raise TaskError(f"pose {k + 1} is in {where}; a pose can be in one group, once")
                seen[k] = g
        for g, group in enumerate(self.groups):
            if self.start is not None and self.start in group and group[0] != self.start:
                raise TaskError(
                    f"start: {self.start + 1} is inside groups[{g}] {[k + 1 for k in group]} but not its first "
                    "pose; put it first in the group or choose another start"
                )
            if self.end is not None and self.end in group and group[-1] != self.end:
                raise TaskError(
                    f"end: {self.end + 1} is inside groups[{g}] {[k + 1 for k in group]} but not its last "
                    "pose; put it last in the group or choose another end"
                )
            if self.start in group and self.end in group and len(group) < n_poses:
                raise TaskError(
                    f"start: {self.start + 1} and end: {self.end + 1} are the ends of groups[{g}], which leaves "
                    "the other poses no place; drop start or end, or the group"
                )

    def successors(self, n_poses: int) -> np.ndarray:
        """The pose each pose must be followed by (-1: any), shape (N,)."""
        succ = np.full(n_poses, -1, dtype=np.int64)
        for group in self.groups:
            for a, b in zip(group[:-1], group[1:], strict=True):
                succ[a] = b
        return succ

    def predecessors(self, n_poses: int) -> np.ndarray:
        """The pose each pose must follow (-1: any), shape (N,)."""
        pred = np.full(n_poses, -1, dtype=np.int64)
        for group in self.groups:
            for a, b in zip(group[:-1], group[1:], strict=True):
                pred[b] = a
        return pred

    def keeps(self, order, cycle: bool = False) -> bool:
        """True when ``order`` (0-based, visiting order) is a permutation that keeps every rule."""
        n = len(order)
        if sorted(order) != list(range(n)):
            return False
        if self.start is not None and order[0] != self.start:
            return False
        if self.end is not None and order[-1] != self.end:
            return False
        at = {k: i for i, k in enumerate(order)}
        for group in self.groups:
            i = at[group[0]]
            if any(at[k] != i + j for j, k in enumerate(group)):
                return False
        return True


def parse_visit_order(spec: Mapping, n_poses: int) -> VisitOrder | None:
    """The task file's ``order``, ``start``, ``end``, ``groups`` (1-based) as a :class:`VisitOrder`; None if fixed.

    Raises:
        TaskError: a bad value, or rules that no order can keep (see :meth:`VisitOrder.check`).
    """
    kind = spec.get("order", "fixed")
    if kind not in ("fixed", "free"):
        raise TaskError(f"order must be fixed or free, got {kind!r}")
    if kind == "fixed":
        given = [k for k in ("start", "end", "groups") if k in spec]
        if given:
            raise TaskError(f"{', '.join(given)} only apply with order: free; add order: free or drop them")
        return None

    def pose_number(value, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TaskError(f"{where} must be a pose number from 1 to {n_poses}, got {value!r}")
        if not 1 <= value <= n_poses:
            raise TaskError(f"{where}: {value} names no pose; give a pose number from 1 to {n_poses}")
        return value - 1

    start = None if spec.get("start") is None else pose_number(spec["start"], "start")
    end = None if spec.get("end") is None else pose_number(spec["end"], "end")
    raw = spec.get("groups") or []
    if not isinstance(raw, list) or not all(isinstance(g, list) for g in raw):
        raise TaskError(f"groups must be a list of lists of pose numbers, e.g. [[2, 3, 4]], got {raw!r}")
    groups = tuple(tuple(pose_number(k, f"groups[{g}]") for k in group) for g, group in enumerate(raw))
    rule = VisitOrder(start, end, groups)
    rule.check(n_poses)
    return rule


@dataclass(frozen=True)
class OrderSolution:
    """The order found for one set of move costs.

    Attributes:
        order: poses in visiting order (0-based), shape (N,).
        slots: the slot (node of its cluster) of each pose, shape (N,), indexed by pose.
        cost: the order's cost under the costs given [s].
        bound: a lower bound of every order's cost under those costs [s] (the optimum for Held-Karp).
        solver: ``held-karp`` (exact) or ``lkh`` (LKH-3 heuristic).
        gap: ``(cost - bound) / cost``, 0 when proven optimal.
        timed_out: the heuristic stopped at its time limit.
    """

    order: tuple[int, ...]
    slots: tuple[int, ...]
    cost: float
    bound: float
    solver: str
    gap: float
    timed_out: bool = False


@dataclass(frozen=True)
class OrderOptions:
    """Settings of :func:`solve_order`."""

    exact_max_poses: int = EXACT_MAX_POSES
    time_limit_s: float = TIME_LIMIT_S
    lkh_runs: int = LKH_RUNS


def anchor_of(rule: VisitOrder, n_poses: int, cycle: bool) -> int:
    """The pose a cycle's order is written from: ``start``, else the head of the group of pose 1 (or pose 1).

    A cycle's time does not depend on where it is cut; cutting it before a group's head keeps every group
    in one piece. With only ``end`` given, the cycle is cut after ``end`` (:func:`solve_order` rotates).
    """
    if rule.start is not None:
        return rule.start
    pred = rule.predecessors(n_poses)
    k = 0
    while pred[k] >= 0:
        k = int(pred[k])
    return k


def path_cost(cost: np.ndarray, order, slots, cycle: bool) -> float:
    """The cost of visiting ``order`` on ``slots`` (by pose) [s], cost shape (N, N, S, S)."""
    total = 0.0
    arcs = list(zip(order[:-1], order[1:], strict=True)) + ([(order[-1], order[0])] if cycle else [])
    for a, b in arcs:
        total += float(cost[a, b, slots[a], slots[b]])
    return total


def solve_order(
    cost: np.ndarray, usable: np.ndarray, rule: VisitOrder, cycle: bool, options: OrderOptions | None = None
) -> OrderSolution | None:
    """The order of least cost over poses x slots (a GTSP), exact up to ``exact_max_poses`` poses.

    Args:
        cost: move time from (pose a, slot s) to (pose b, slot s') [s], shape (N, N, S, S); inf where
            a slot is not usable. Only a != b is read.
        usable: which slots each pose may use, shape (N, S).
        rule: the order's rules.
        cycle: the order closes with the move from its last pose back to its first.

    Returns:
        the solution, or None when no order with usable slots has a finite cost.
    """
    options = OrderOptions() if options is None else options
    N, S = usable.shape
    if not usable.any(axis=1).all():
        return None
    if N <= options.exact_max_poses:
        return _exact(cost, usable, rule, cycle)
    return _heuristic(cost, usable, rule, cycle, options)


# -- exact: Held-Karp over (subset of poses, last node) ---------------------------------------------


def _cycle_anchor(rule: VisitOrder, n: int) -> int:
    """The pose a cycle's Held-Karp starts from: ``end`` when only it is given (written last), else the anchor."""
    return rule.end if (rule.start is None and rule.end is not None) else anchor_of(rule, n, True)


def solve_nodes(
    C: np.ndarray, pose: np.ndarray, rule: VisitOrder, cycle: bool
) -> tuple[tuple[int, ...], np.ndarray, float] | None:
    """Exact Held-Karp over nodes: one node of every pose, least total arc cost.

    Args:
        C: arc costs between nodes [s], shape (V, V) (inf: no arc; arcs within a pose are not read).
        pose: the pose of each node, shape (V,), every pose 0..N-1 present, non-decreasing.

    Returns:
        (order (0-based poses), the node of each pose (N,), cost [s]), or None when no path is finite.
    """
    from .order_kernel import held_karp  # numba: compiled on first use, not with the package

    N = int(pose.max()) + 1
    if np.any(np.diff(pose) < 0):
        raise ValueError("solve_nodes: the nodes must be sorted by pose")
    C = np.array(C, dtype=float)
    C[pose[:, None] == pose[None, :]] = np.inf
    cl = pose.astype(np.int64)
    succ, pred = rule.successors(N), rule.predecessors(N)
    best, path = np.inf, None
    if cycle:
        # with only an end, cut the cycle after it: the path starts at end, and end is written last
        anchor = _cycle_anchor(rule, N)
        end = rule.end if rule.start is not None else None
        for v in np.nonzero(cl == anchor)[0]:
            starts = np.zeros(len(cl), dtype=np.bool_)
            starts[v] = True
            t, p = held_karp(C, cl, N, succ, pred, starts, -1 if end is None else end, v)
            if t < best:
                best, path = t, p
    else:
        starts = np.ones(len(cl), dtype=np.bool_) if rule.start is None else cl == rule.start
        starts &= pred[cl] < 0
        best, path = held_karp(C, cl, N, succ, pred, starts, -1 if rule.end is None else rule.end, -1)
    if not np.isfinite(best) or path is None or (path < 0).any():
        return None
    order = [int(pose[v]) for v in path]
    if cycle and rule.start is None and rule.end is not None:
        order = order[1:] + order[:1]
    nodes = np.zeros(N, dtype=int)
    nodes[pose[path]] = path
    return tuple(order), nodes, float(best)


def _exact(cost: np.ndarray, usable: np.ndarray, rule: VisitOrder, cycle: bool) -> OrderSolution | None:
    """Held-Karp over every (pose, slot) node (:func:`solve_nodes`)."""
    pose, slot = np.nonzero(usable)
    C = cost[pose[:, None], pose[None, :], slot[:, None], slot[None, :]]
    out = solve_nodes(C, pose, rule, cycle)
    if out is None:
        return None
    order, nodes, best = out
    slots = tuple(int(slot[v]) for v in nodes)
    return OrderSolution(order, slots, best, best, "held-karp", 0.0)


# -- heuristic: LKH-3 with the slots fixed, alternating with the slots' Viterbi ---------------------


def _slots_along(cost: np.ndarray, usable: np.ndarray, order, cycle: bool) -> tuple[np.ndarray, float]:
    """The least-cost slots along a fixed order (a Viterbi; the start slot in the state for a cycle)."""
    N, S = usable.shape
    o = list(order)
    first = np.where(usable[o[0]], 0.0, np.inf)
    starts = range(S) if cycle else [None]
    best_total, best_slots = np.inf, None
    for s0 in starts:
        if s0 is not None and not usable[o[0], s0]:
            continue
        f = first.copy() if s0 is None else np.where(np.arange(S) == s0, 0.0, np.inf)
        back = []
        for a, b in zip(o[:-1], o[1:], strict=True):
            tot = f[:, None] + np.where(usable[a][:, None] & usable[b][None, :], cost[a, b], np.inf)
            back.append(np.argmin(tot, axis=0))
            f = tot.min(axis=0)
        if s0 is not None:
            f = f + np.where(usable[o[-1]], cost[o[-1], o[0], :, s0], np.inf)
        last = int(np.argmin(f))
        if f[last] < best_total:
            seq = [last]
            for bk in reversed(back):
                seq.append(int(bk[seq[-1]]))
            seq.reverse()
            best_total, best_slots = float(f[last]), seq
    slots = np.zeros(N, dtype=int)
    if best_slots is not None:
        slots[o] = best_slots
    return slots, best_total


def _lkh(D: np.ndarray, rule: VisitOrder, cycle: bool, runs: int) -> list[int] | None:
    """LKH-3 (elkai) on pose-to-pose costs D [s], shape (N, N), with the rules as forced and forbidden arcs.

    An open path becomes a tour through a dummy node; a forced arc a -> b forbids every other
    arc out of a and into b. Forbidden arcs cost ``big`` (more than any tour of allowed arcs).
    """
    import elkai  # a compiled LKH-3; imported here so that the exact path needs none

    N = len(D)
    finite = np.isfinite(D)
    np.fill_diagonal(finite, True)
    if not finite.all():
        return None
    units = np.rint(np.where(np.eye(N, dtype=bool), 0.0, D) / LKH_UNIT_S).astype(np.int64)
    big = int(units.max(initial=1)) * (N + 2) + 1
    n = N if cycle else N + 1
    W = np.zeros((n, n), dtype=np.int64)
    W[:N, :N] = units
    allowed = np.ones((n, n), dtype=bool)
    np.fill_diagonal(allowed, False)
    for a, b in enumerate(rule.successors(N)):
        if b >= 0:
            allowed[a, :] = False
            allowed[:, b] = False
            allowed[a, b] = True
    if cycle:
        if rule.start is not None and rule.end is not None:
            allowed[rule.end, :] = False
            allowed[:, rule.start] = False
            allowed[rule.end, rule.start] = True
    else:
        d = N  # the dummy: dummy -> first pose, last pose -> dummy, both free of cost
        if rule.start is not None:
            allowed[d, :] = False
            allowed[d, rule.start] = True
        if rule.end is not None:
            allowed[:, d] = False
            allowed[rule.end, d] = True
    W = np.where(allowed | np.eye(n, dtype=bool), W, big)
    if n < 3:
        return None
    tour = elkai.DistanceMatrix(W.tolist()).solve_tsp(runs=runs)[:-1]
    if cycle:
        a = rule.end if (rule.start is None and rule.end is not None) else anchor_of(rule, N, cycle)
        i = tour.index(a)
        tour = tour[i:] + tour[:i]
        if rule.start is None and rule.end is not None:
            tour = tour[1:] + tour[:1]
        return [int(k) for k in tour]
    i = tour.index(N)
    path = tour[i + 1 :] + tour[:i]
    # LKH writes a symmetric matrix's tour in either direction: read it the way that keeps the rules
    if not rule.keeps(path) and rule.keeps(path[::-1]):
        path = path[::-1]
    return [int(k) for k in path]


def _gtsp_lkh(cost: np.ndarray, usable: np.ndarray, rule: VisitOrder, cycle: bool, runs: int) -> list[int] | None:
    """The poses' order of a GTSP tour by LKH-3 after the Noon-Bean transform to an ATSP.

    Each pose's usable slots form a zero-cost ring; the arc from node u of pose a to node w of pose b
    costs ``c(next(u), w) + M``: a tour enters a pose at a node v, runs round the ring and leaves from
    the node before v at the cost of leaving v, so each pose is visited once, at its entry node, and
    ``M`` (above any tour's real cost) keeps each ring in one piece. The costs are integers of 1/1000
    of the largest move (LKH's range); the caller times the order exactly and polishes it.
    """
    import elkai

    N, S = usable.shape
    nodes = [(k, s) for k in range(N) for s in np.nonzero(usable[k])[0]]
    if not cycle:
        nodes.append((N, 0))  # the dummy pose of an open path
    n = len(nodes)
    if n < 3:
        return None
    pose = np.array([k for k, _ in nodes])
    slot = np.array([s for _, s in nodes])
    nxt = np.empty(n, dtype=int)  # the next node of each pose's ring
    for k in np.unique(pose):
        members = np.nonzero(pose == k)[0]
        nxt[members] = np.roll(members, -1)
    real = pose < N
    finite = cost[usable[:, None, :, None] & usable[None, :, None, :]]
    finite = finite[np.isfinite(finite)]
    top = float(finite.max(initial=0.0))
    if top <= 0:
        return None
    unit = top / 1000.0
    c = np.zeros((n, n))
    a, w = nxt[:, None], np.arange(n)[None, :]
    both = real[a] & real[w]
    pa, pw = np.broadcast_to(pose[a], (n, n)), np.broadcast_to(pose[w], (n, n))
    sa, sw = np.broadcast_to(slot[a], (n, n)), np.broadcast_to(slot[w], (n, n))
    c[both] = cost[pa[both], pw[both], sa[both], sw[both]]
    if not np.isfinite(c).all():
        return None
    units = np.rint(c / unit).astype(np.int64)
    M = 1000 * (N + 1) + 1
    big = min(2 * (N + 1) * (M + 1000), 20_000_000)
    src, dst = np.broadcast_to(pose[:, None], (n, n)), np.broadcast_to(pose[None, :], (n, n))
    W = units + M
    W[src == dst] = big
    W[np.arange(n), nxt] = 0  # the ring
    allowed = src != dst
    for pa_, pb_ in enumerate(rule.successors(N)):
        if pb_ >= 0:
            # a -> b forced: every arc leaving a's ring goes to b, every arc into b's ring comes from a
            allowed &= ~((src == pa_) & (dst != pb_)) & ~((dst == pb_) & (src != pa_))
    if not cycle:
        if rule.start is not None:
            allowed &= ~((src == N) & (dst != rule.start) & (dst != N))
        if rule.end is not None:
            allowed &= ~((dst == N) & (src != rule.end) & (src != N))
    elif rule.start is not None and rule.end is not None:
        allowed &= ~((src == rule.end) & (dst != rule.start) & (dst != rule.end))
    W = np.where(allowed | (src == dst), W, big)
    W[np.arange(n), nxt] = 0
    np.fill_diagonal(W, 0)
    tour = elkai.DistanceMatrix(W.tolist()).solve_tsp(runs=runs)[:-1]
    order = []
    for v in tour:
        if not order or order[-1] != pose[v]:
            order.append(int(pose[v]))
    if len(order) > 1 and order[0] == order[-1]:
        order.pop()
    if sorted(order) != list(range(N + (0 if cycle else 1))):
        return None
    if cycle:
        a0 = rule.end if (rule.start is None and rule.end is not None) else anchor_of(rule, N, cycle)
        i = order.index(a0)
        order = order[i:] + order[:i]
        if rule.start is None and rule.end is not None:
            order = order[1:] + order[:1]
        return order
    i = order.index(N)
    return order[i + 1 :] + order[:i]


def one_tree_bound(D: np.ndarray, cycle: bool, upper: float, iterations: int = ONE_TREE_ITERATIONS) -> float:
    """The Held-Karp (1-tree) lower bound of a tour, or of an open path, over pose costs D [s], shape (N, N).

    The costs are made symmetric with ``min(D_ab, D_ba)`` (a directed tour costs at least that); an
    open path is a tour through a dummy node joined to every pose at no cost. No rule is imposed: the
    bound of the relaxed problem bounds the constrained one.

    Args:
        upper: the cost of a known tour (for the subgradient's step size) [s].
    """
    from .order_kernel import one_tree

    W = np.minimum(D, D.T).astype(float)
    if not cycle:
        n = len(W) + 1
        Wd = np.zeros((n, n))
        Wd[1:, 1:] = W
        W = Wd
    np.fill_diagonal(W, np.inf)
    n = len(W)
    pi = np.zeros(n)
    best = -np.inf
    lam = 2.0
    stale = 0
    for _ in range(iterations):
        value, deg = one_tree(W, pi)
        if not np.isfinite(value):
            return 0.0
        if value > best + 1e-12 * abs(upper):
            best, stale = value, 0
        else:
            stale += 1
            if stale >= 10:
                lam, stale = lam / 2.0, 0
        g = (deg - 2).astype(float)
        norm = float(g @ g)
        if norm == 0.0:  # the 1-tree is a tour: the bound is its cost
            break
        pi = pi + lam * max(upper - value, 1e-9 * upper) / norm * g
    return max(best, 0.0)


def _feasible_order(rule: VisitOrder, n: int, cycle: bool) -> list[int]:
    """An order that keeps the rules: start, the groups and other poses in listed order, end."""
    in_group = {k: g for g, group in enumerate(rule.groups) for k in group}
    pieces, done = [], set()
    for k in range(n):
        if k in done:
            continue
        piece = list(rule.groups[in_group[k]]) if k in in_group else [k]
        done.update(piece)
        pieces.append(piece)
    first = [p for p in pieces if rule.start is not None and rule.start in p]
    last = [p for p in pieces if rule.end is not None and rule.end in p and p not in first]
    middle = [p for p in pieces if p not in first and p not in last]
    order = [k for p in first + middle + last for k in p]
    if cycle and rule.start is None:
        a = anchor_of(rule, n, cycle) if rule.end is None else None
        if a is not None:
            i = order.index(a)
            order = order[i:] + order[:i]
    return order


def _heuristic(cost, usable, rule: VisitOrder, cycle: bool, options: OrderOptions) -> OrderSolution | None:
    """LKH-3 on the poses, alternating with the slots' Viterbi, from several starts, within the time limit.

    The starts: the least cost between two poses over their slots, and each slot index used by every
    pose (for ``mixed``, the slots of one IK branch: a branch kept over the whole task). From each,
    LKH orders the poses with the slots fixed and the Viterbi chooses the slots along that order, until
    neither improves.
    """
    t0 = _time.perf_counter()
    N, S = usable.shape
    idx = np.arange(N)
    # the least cost between two poses over their slots: LKH's first costs and the bound's
    masked = np.where(usable[:, None, :, None] & usable[None, :, None, :], cost, np.inf)
    D_min = masked.min(axis=(2, 3))
    np.fill_diagonal(D_min, 0.0)
    order = _feasible_order(rule, N, cycle)
    best_slots, best = _slots_along(cost, usable, order, cycle)
    best_order = list(order)
    starts = [D_min] + [cost[idx[:, None], idx[None, :], s, s] for s in range(S) if S > 1 and usable[:, s].all()]
    timed_out = False
    if S > 1:  # the whole GTSP at once (Noon-Bean), its order then polished as the other starts
        tour = _gtsp_lkh(cost, usable, rule, cycle, options.lkh_runs)
        if tour is not None and rule.keeps(tour, cycle):
            slots, total = _slots_along(cost, usable, tour, cycle)
            if total < best * (1 - 1e-12):
                best, best_order, best_slots = total, tour, slots
            starts.insert(0, cost[idx[:, None], idx[None, :], slots[:, None], slots[None, :]])
    for D in starts:
        current = np.inf
        for _ in range(8):
            if _time.perf_counter() - t0 > options.time_limit_s:
                timed_out = True
                break
            tour = _lkh(np.where(np.eye(N, dtype=bool), 0.0, D), rule, cycle, options.lkh_runs)
            if tour is None or not rule.keeps(tour, cycle):
                break
            slots, total = _slots_along(cost, usable, tour, cycle)
            if total < best * (1 - 1e-12):
                best, best_order, best_slots = total, tour, slots
            if S == 1 or not total < current * (1 - 1e-12):
                break
            current = total
            # the next round: the pose costs at the slots just chosen
            D = cost[idx[:, None], idx[None, :], slots[:, None], slots[None, :]]
        if timed_out:
            break
    if not np.isfinite(best):
        return None
    bound = min(one_tree_bound(D_min, cycle, best), best)
    gap = (best - bound) / best if best > 0 else 0.0
    return OrderSolution(
        tuple(best_order), tuple(int(s) for s in best_slots), best, bound, "lkh", float(gap), timed_out
    )
