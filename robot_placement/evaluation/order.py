"""The evaluator's free-order stage: the fastest visiting order at each base (``order: free``).

At one base, every pose's IK solutions (slots) and their wraps are built as for a fixed order
(:mod:`.wraps`). The move time between two slots of two poses is taken at the lanes' least
motion over their 2-pi shifts (:func:`~.wraps.move_bound`, the bound the fixed-order selection
starts from); :func:`robot_placement.order.solve_order` finds the order (and, for ``mixed``, the
slots) of least time under those costs. The order found is then evaluated exactly as a task
with that fixed order (every slot sequence for ``mixed``, every wrap, the singular poses settled:
:class:`~.evaluator.Evaluator`), so the time reported is always the true time of the order reported.

Where the wraps differ from the fixed-order case: the order is chosen on the least-motion costs,
which equal the true move times unless a joint that winds (range above 360 deg) cannot take its
least motion in every move of the order (it would leave its range). The least over every order of
the least-motion costs is a lower bound of the true free-order time, so

    gap = (t(order found) - bound) / t(order found)

is reported; gap 0 proves the order optimal over every order, slot and wrap (the Held-Karp case
when no lane winds past its range). For ``auto``, each branch gets its own order and the fastest
branch is kept; the bound is the least over the branches.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from ..exceptions import TaskError, UnreachableError
from ..order import OrderOptions, OrderSolution, solve_nodes, solve_order
from ..poses import targets_in_base
from .results import MIXED, Evaluation, Evaluations, Move
from .wraps import Candidates, candidates

MAX_FIXED_EVALUATORS = 256  # evaluators of fixed orders kept by one FreeOrder (one per order seen)
GAP_ROUNDING = 1e-9  # a relative gap below this is the rounding of two sums of the same moves
PAIR_VALUES = 1 << 22
# Held-Karp over every wrap of every solution (each node a full configuration: exact over the wraps)
# while it relaxes at most this many arcs (2^N V^2, ~0.2 s compiled) on at most WRAP_NODES nodes
WRAP_WORK = 2e8
WRAP_NODES = 1200  # joint values of one block of the pairwise costs (32 MB a float array)


def fixed_task(task, order):
    """The task with its poses in ``order`` (0-based) and that order fixed."""
    return dataclasses.replace(task, poses=tuple(task.poses[k] for k in order), visit_order=None)


def pair_costs(c: Candidates, m: int, time_model) -> np.ndarray:
    """Move time between every two slots of every two poses at base m, at the lanes' least motion [s].

    Returns:
        shape (N, N, S, S): ``[a, b, s, s']`` is pose a slot s -> pose b slot s'; inf where a slot is
        unusable or a lane has no pair of valid shifts; the move overhead included.
    """
    Q, ok = c.Q[m], c.ok[m]  # (N, S, nv), (N, S)
    N, S, nv = Q.shape
    lanes = c.lanes
    V, V_ok = c.V[m], c.V_ok[m]  # (N, S, L, K)
    L, K = V.shape[2], V.shape[3]
    out = np.empty((N, N, S, S))
    rows = max(1, PAIR_VALUES // max(1, N * S * S * max(nv, L * K * K)))
    for a0 in range(0, N, rows):
        a = slice(a0, min(N, a0 + rows))
        d = np.abs(Q[None, :, None, :, :] - Q[a, None, :, None, :])  # (A, N, S, S, nv)
        if L:
            D = np.abs(V[None, :, None, :, :, None, :] - V[a, None, :, None, :, :, None])  # (A, N, S, S, L, K, K)
            okk = V_ok[a, None, :, None, :, :, None] & V_ok[None, :, None, :, :, None, :]
            d[..., lanes.ctrl] = np.where(okk, D, np.inf).min(axis=(-1, -2))
        t = time_model.joint_times(d).max(axis=-1) + time_model.move_overhead_s
        both = ok[a, None, :, None] & ok[None, :, None, :]
        out[a] = np.where(both, t, np.inf)
    return out


def wrap_counts(c: Candidates, m: int, usable: np.ndarray) -> np.ndarray:
    """The number of in-limit wrap combinations of each usable slot at base m, shape (N, S) (0 where unusable)."""
    n = np.where(usable, 1, 0)
    if c.lanes.k.shape[0]:
        n = n * np.prod(c.V_ok[m].sum(axis=-1), axis=-1)
    return n


def configurations(c: Candidates, m: int, usable: np.ndarray):
    """Every in-limit wrap of every usable slot at base m: pose (V,), slot (V,), controller angles (V, nv) [rad]."""
    pose, slot, q = [], [], []
    ctrl = c.lanes.ctrl
    for k, s in zip(*np.nonzero(usable), strict=True):
        shifts = [np.nonzero(c.V_ok[m, k, s, lane])[0] for lane in range(len(ctrl))]
        for combo in itertools.product(*shifts):
            qc = c.Q[m, k, s].copy()
            for lane, a in enumerate(combo):
                qc[ctrl[lane]] = c.V[m, k, s, lane, a]
            pose.append(k)
            slot.append(s)
            q.append(qc)
    return np.array(pose), np.array(slot), np.array(q)


def _exact_over_wraps(c: Candidates, m: int, usable: np.ndarray, rule, cycle: bool, time_model) -> OrderSolution | None:
    """Held-Karp with every wrap of every solution a node (exact over orders, slots and wraps), or None if too big."""
    if not c.lanes.separable:
        return None
    counts = wrap_counts(c, m, usable)
    V, N = int(counts.sum()), usable.shape[0]
    if V > WRAP_NODES or 2.0**N * V * V * (counts[0].sum() if cycle else 1) > WRAP_WORK:
        return None
    pose, slot, q = configurations(c, m, usable)
    C = time_model.move_times(q[None, :, :] - q[:, None, :])
    out = solve_nodes(C, pose, rule, cycle)
    if out is None:
        return None
    order, nodes, best = out
    return OrderSolution(order, tuple(int(slot[v]) for v in nodes), best, best, "held-karp", 0.0)


@dataclasses.dataclass(frozen=True)
class _Choice:
    """One option's order at one base: the solution and the option's branch name (or mixed)."""

    name: str
    solution: OrderSolution


class FreeOrder:
    """The free-order evaluation of one task (cached state: one evaluator per fixed order seen).

    Args:
        evaluator: the task's :class:`~.evaluator.Evaluator` (its solver, lanes and IK are used).
        options: the order solver's settings.
    """

    def __init__(self, evaluator, options: OrderOptions | None = None):
        self.evaluator = evaluator
        self.task = evaluator.task
        self.rule = self.task.visit_order
        self.options = OrderOptions() if options is None else options
        if getattr(evaluator.solver, "redundant", False):
            raise TaskError(
                "order: free is not available for a redundant arm (its arm angle is optimized per pose); "
                "use order: fixed"
            )
        self._fixed: dict[tuple[int, ...], object] = {}

    def fixed(self, order):
        """The evaluator of the task with ``order`` fixed (cached)."""
        key = tuple(int(k) for k in order)
        if key not in self._fixed:
            if len(self._fixed) >= MAX_FIXED_EVALUATORS:
                self._fixed.clear()
            self._fixed[key] = type(self.evaluator)(fixed_task(self.task, key), ik=self.evaluator.solver.name)
        return self._fixed[key]

    def _choices(self, X: np.ndarray, branch: str, wraps: bool = False) -> list[list[_Choice]]:
        """Per base, the order of each option (the branches searched, or mixed); bases (M, 6).

        Args:
            wraps: every wrap a node of the Held-Karp programme where that is small enough (exact over
                the wraps); else the lanes at their least motion (exact where no joint winds).
        """
        ev, task = self.evaluator, self.task
        names = task.robot.branch_names
        R, p = targets_in_base(task, X)
        sols = ev._solve(R, p, None if branch in ("auto", MIXED) else (branch,), checked=True)
        c = candidates(task.robot, ev.lanes, sols.u, sols.valid)
        options = [None] if branch == MIXED else [names.index(b) for b in (names if branch == "auto" else (branch,))]
        out = []
        N = len(task.poses)
        for m in range(len(X)):
            costs = pair_costs(c, m, task.time_model)
            row = []
            for label in options:
                usable = c.ok[m] if label is None else c.ok[m] & (sols.branch[m] == label)
                # a slot never used is dropped, so that a one-branch order is a TSP over the poses
                keep = np.nonzero(usable.any(axis=0))[0]
                if not len(keep) or not usable.any(axis=1).all():
                    continue
                sol = None
                if wraps and N <= self.options.exact_max_poses:
                    sol = _exact_over_wraps(c, m, usable, self.rule, task.cycle, task.time_model)
                if sol is None:  # the lanes at their least motion: the order's gap says what that costs
                    sub = costs[:, :, keep[:, None], keep[None, :]]
                    sol = solve_order(sub, usable[:, keep], self.rule, task.cycle, self.options)
                if sol is not None:
                    row.append(_Choice(MIXED if label is None else names[label], sol))
            out.append(row)
        return out

    def evaluate(self, x_b: np.ndarray, gradient: bool, branch: str) -> Evaluation:
        """The task at base x_b [m, rad] in its fastest order (see the module docstring).

        The orders are first solved on the lanes' least motions (fast); where the order found then
        takes longer than that bound (a joint winds), they are solved again with every wrap a node,
        when that programme is small enough, which is exact.
        """
        ev = self._evaluate(x_b, gradient, branch, wraps=False)
        if ev.order_gap > 0.0 and len(self.task.poses) <= self.options.exact_max_poses:
            again = self._evaluate(x_b, gradient, branch, wraps=True)
            if again.time <= ev.time * (1 + 1e-12) or again.order_gap < ev.order_gap:
                ev = again
        return ev

    def _evaluate(self, x_b: np.ndarray, gradient: bool, branch: str, wraps: bool) -> Evaluation:
        """:meth:`evaluate` with the orders of one kind (see :meth:`_choices`)."""
        choices = self._choices(x_b[None], branch, wraps)[0]
        found = []
        # least bound first; an option whose bound is above the fastest time found cannot win
        for ch in sorted(choices, key=lambda c: c.solution.bound):
            if found and ch.solution.bound > min(e.time for e, _ in found) * (1 + 1e-9):
                break
            try:
                found.append((self.fixed(ch.solution.order).evaluate(x_b, branch=ch.name), ch))
            except UnreachableError:
                continue
        if not found:
            # the listed order's evaluator says which pose is out of reach, and why
            self.fixed(range(len(self.task.poses))).evaluate(x_b, branch=branch)
            raise UnreachableError("no order reaches every pose within the joint limits", reason="outside limits")
        t_min = min(e.time for e, _ in found)
        rank = {c.name: i for i, c in enumerate(choices)}  # branch order: ties go to the first branch
        found.sort(key=lambda f: rank[f[1].name])
        ev, ch = next((e, c) for e, c in found if e.time <= t_min * (1 + 1e-9))
        if gradient:
            ev = self.fixed(ch.solution.order).evaluate(x_b, gradient=True, branch=ch.name)
        bound = min(c.solution.bound for c in choices)
        try:
            listed = self.fixed(range(len(self.task.poses))).evaluate(x_b, branch=branch).time
        except UnreachableError:
            listed = None
        branch_times = {c.name: e.time for e, c in found if c.name != MIXED}
        gap = _gap(ev.time, bound)
        return _in_task_numbers(ev, ch.solution.order, ch.solution.solver, gap, listed, branch_times)

    def evaluate_many(self, X: np.ndarray, branch: str, progress=None) -> Evaluations:
        """The task at bases X (M, 6) [m, rad], each in its fastest order; arrays in pose numbers of the task.

        ``move_times`` and ``limiting_joint`` are in each base's visiting order (``orders``). As
        :meth:`evaluate`: the bases with a gap are solved again with every wrap a node.
        """
        out = self._evaluate_many(X, branch, progress, wraps=False)
        redo = np.nonzero(out.order_gaps > 0.0)[0]
        if len(redo) and len(self.task.poses) <= self.options.exact_max_poses:
            again = self._evaluate_many(X[redo], branch, None, wraps=True)
            better = (again.time <= out.time[redo] * (1 + 1e-12)) | (again.order_gaps < out.order_gaps[redo])
            for name in (
                "time",
                "reachable",
                "branch",
                "pose_branches",
                "limiting_joint",
                "move_times",
                "singular",
                "branch_times",
                "orders",
                "order_solvers",
                "order_gaps",
            ):
                getattr(out, name)[redo[better]] = getattr(again, name)[better]
            self.evaluator.evaluations -= len(redo)  # counted once per base
        return out

    def _evaluate_many(self, X: np.ndarray, branch: str, progress, wraps: bool) -> Evaluations:
        """:meth:`evaluate_many` with the orders of one kind (see :meth:`_choices`)."""
        task = self.task
        names = task.robot.branch_names
        M, N = len(X), len(task.poses)
        nm = N if task.cycle else N - 1
        searched = () if branch == MIXED else (names if branch == "auto" else (branch,))
        time = np.full(M, np.inf)
        chosen = np.full(M, "", dtype=object)
        pose_branches = np.full((M, N), "", dtype=object)
        limiting = np.full((M, nm), -1, dtype=int)
        move_times = np.full((M, nm), np.inf)
        singular = np.zeros(M, dtype=bool)
        branch_times = np.full((M, len(searched)), np.inf)
        orders = np.full((M, N), -1, dtype=int)
        solvers = np.full(M, "", dtype=object)
        gaps = np.full(M, np.nan)
        bounds = np.full(M, np.inf)
        done = 0
        for a in range(0, M, 256):
            Xc = X[a : a + 256]
            per_base = self._choices(Xc, branch, wraps)
            for i, row in enumerate(per_base):
                row.sort(key=lambda ch: ch.solution.bound)
                if row:
                    bounds[a + i] = row[0].solution.bound
            # pass r: each base's r-th option by bound, where that bound is below its fastest time so far;
            # each (order, option) once, over every base that chose it
            found: list[dict[str, tuple[float, tuple[int, ...], object, int]]] = [{} for _ in per_base]
            for r in range(max((len(row) for row in per_base), default=0)):
                jobs: dict[tuple[tuple[int, ...], str], list[int]] = {}
                for i, row in enumerate(per_base):
                    if r < len(row) and row[r].solution.bound <= time[a + i] * (1 + 1e-9):
                        jobs.setdefault((row[r].solution.order, row[r].name), []).append(i)
                for (order, name), members in jobs.items():
                    res = self.fixed(order).evaluate_many(Xc[np.array(members)], branch=name)
                    for j, i in enumerate(members):
                        found[i][name] = (res.time[j], order, res, j)
                        time[a + i] = min(time[a + i], res.time[j])
            for i, row in enumerate(per_base):
                g = a + i
                if not np.isfinite(time[g]):
                    continue
                for name, (t, _, _, _) in found[i].items():
                    if name != MIXED:
                        branch_times[g, searched.index(name)] = t
                # the first option in branch order within 1e-9 of the fastest
                names_in_order = [n for n in (*searched, MIXED) if n in found[i]]
                name = next(n for n in names_in_order if found[i][n][0] <= time[g] * (1 + 1e-9))
                t, order, res, j = found[i][name]
                time[g], chosen[g], singular[g] = t, res.branch[j], res.singular[j]
                pose_branches[g, list(order)] = res.pose_branches[j]
                limiting[g], move_times[g] = res.limiting_joint[j], res.move_times[j]
                orders[g] = order
                solvers[g] = next(c.solution.solver for c in row if c.name == name)
            done += len(Xc)
            if progress is not None:
                progress(done)
        ok = np.isfinite(time)
        gaps[ok] = [_gap(t, b) for t, b in zip(time[ok], bounds[ok], strict=True)]
        orders[~ok] = -1
        self.evaluator.evaluations += M
        return Evaluations(
            X,
            time,
            ok,
            chosen,
            pose_branches,
            limiting,
            move_times,
            singular,
            self.evaluator.solver.name,
            tuple(searched),
            branch_times,
            None,
            orders=orders,
            order_solvers=solvers,
            order_gaps=gaps,
        )


def _gap(time: float, bound: float) -> float:
    """``(time - bound) / time``, 0 within ``GAP_ROUNDING`` (the two sums of one order round differently)."""
    gap = (time - bound) / time if time > 0 else 0.0
    return 0.0 if gap <= GAP_ROUNDING else float(gap)


def _in_task_numbers(ev: Evaluation, order, solver: str, gap: float, listed, branch_times) -> Evaluation:
    """An evaluation of the reordered task, in the pose numbers of the task (0-based), with the order."""
    order = np.asarray(order, dtype=int)

    def by_pose(a):
        if a is None:
            return None
        out = np.empty_like(a)
        out[order] = a
        return out

    moves = tuple(
        Move(int(order[m.start]), int(order[m.end]), m.dq, m.joint_times, m.limiting_joint, m.time) for m in ev.moves
    )
    pose_branches = [""] * len(order)
    for i, b in enumerate(ev.pose_branches):
        pose_branches[order[i]] = b
    return dataclasses.replace(
        ev,
        moves=moves,
        q=by_pose(ev.q),
        q_controller=by_pose(ev.q_controller),
        joint_jacobians=by_pose(ev.joint_jacobians),
        pose_branches=tuple(pose_branches),
        singular_poses=tuple(sorted(int(order[k]) for k in ev.singular_poses)),
        arm_angles=by_pose(ev.arm_angles),
        branch_times=branch_times or ev.branch_times,
        order=tuple(int(k) for k in order),
        order_solver=solver,
        order_gap=float(gap),
        listed_time=listed,
    )
