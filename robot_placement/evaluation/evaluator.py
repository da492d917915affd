"""The evaluator: the stages of :mod:`robot_placement.evaluation` for any number of bases.

Targets in the base frame (eq. 4-5), every IK solution (eq. 3), their wraps, the selection per
option, the fastest option per base, and for one base the gradient (eq. 9, 12).

Above 500 lines on purpose: the stages are methods of one :class:`Evaluator` because they share its
cached state (the solver, the lanes, the damped IK's warm starts); the stages' pure parts live in
the sibling modules.
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from ..exceptions import TaskError, UnreachableError
from ..ik import (
    POSITION_TOL,
    ROTATION_TOL,
    DampedSolver,
    IKSolutions,
    manipulability_of_frames,
    solve_ik,
    solver_named,
)
from ..poses import pose_from_vector, targets_in_base, vector_from_pose
from ..sensitivity import SINGULAR_RATIO, joint_sensitivities
from ..task import Task, check_planar_base
from . import cell as cell_checks
from .arrays import all_short, any_short, argmax_short, at_slots, reduce_short
from .cell_compiled import evaluate_cell_compiled, use_cell_compiled
from .compiled import evaluate_compiled, use_compiled
from .compiled_mixed import evaluate_mixed_compiled, use_compiled_mixed
from .dp import select_wraps
from .long_mixed import LongMixed
from .order import FreeOrder
from .redundancy import select_redundant
from .results import MIXED, OPTION_FIELDS, CollisionSummary, Evaluation, Evaluations, Option, moves_of
from .selection import _rows, best_slots, bound_costs, exact_mixed
from .single import SingleBase
from .single_compiled import compiled_single
from .wraps import Candidates, along_path, candidates, lanes_of, to_controller

COMPILED_ENV = "ROBOT_PLACEMENT_COMPILED"  # "0": evaluate_many takes the numpy path (the reference) by default
# by default the compiled core takes batches of at least this many bases (maps, studies): its first use
# compiles for tens of seconds (once, cached on disk), which a smaller batch (an optimizer's seeds, a
# robustness box) would not repay; below it the numbers are the numpy path's, bit for bit with evaluate
COMPILED_MIN_BASES = 1024
# and a long program's smaller batches from this many base-poses (bases x poses): the 128 seeds of auto's global on a
# 1000-pose program cost seconds on the numpy path and a tenth of that compiled once the core is cached (its load
# from the disk cache: 0.7 s CPU); the shipped tasks (at most 4 poses, 256 seeds) stay below, bit for bit
COMPILED_MIN_BASE_POSES = 1 << 16
# and a long mixed program's (.long_mixed: numba is loaded for its one-base choice anyway) from this many bases: the
# 128 seeds of auto's global on a 100-pose S-800 program take 2.5 s CPU on the numpy path (the FK check of every
# solution), 0.1 s on the core
LONG_MIXED_MIN_BASES = 64
MIXED_NOTE_GAIN = 1e-3  # auto notes a mixed solution faster by more than this fraction
CHUNK = 2048  # bases per batch, at least (bounds the memory of the mixed-branch Viterbi)
# a small task (few poses, branches and joints) takes bigger batches, up to this many joint values
# per pose and branch searched: numpy's cost per call is spread over more bases while the arrays
# stay cache-sized (a batch of 6-joint arms gets slower beyond CHUNK bases)
BATCH_VALUES = 16384
MEMORY_BUDGET = 512 * 2**20  # [bytes] default bound on evaluate_many's arrays (results and batches)
# bytes per IK value (one joint of one slot of one pose of one base) live at the peak of a batch:
# about 34 measured (tracemalloc) with branch auto on 6-joint arms (S-800, UR5, 20 poses), 12 for one
# branch; twice that as margin, since the candidates' lanes and the mixed option's costs add to it
BYTES_PER_IK_VALUE = 64 * 8


def _choose(arrays: list[np.ndarray], first: np.ndarray) -> np.ndarray:
    """Per base m, ``arrays[first[m]][m]``, for arrays of one shape (M, ...) (the first one if it is alone)."""
    out = arrays[0]
    if len(arrays) > 1:
        out = out.copy()
        for b in range(1, len(arrays)):
            sel = first == b
            out[sel] = arrays[b][sel]
    return out


def _scatter(o: Option | None, at: np.ndarray, shape: tuple[int, ...]) -> Option:
    """An option of the bases ``at`` (None: there are none) as one of all, unreachable at the others.

    Args:
        shape: (M, N, S, nv) of all the bases' IK solutions.
    """
    M, N, _, nv = shape
    out = Option(
        np.full(M, np.inf), np.zeros((M, N, nv)), np.full((M, N), -1), np.zeros((M, N), bool), np.zeros(M, bool)
    )
    if o is not None:
        for name in OPTION_FIELDS:
            getattr(out, name)[at] = getattr(o, name)
    return out


def batch_bases(per_base: int, results: int, budget: int, small_task_chunk: int) -> int:
    """Bases per batch so that one batch's arrays and the results fit in ``budget`` [bytes].

    Args:
        per_base: bytes one base's batch arrays take at their peak (:meth:`Evaluator.bytes_per_base`).
        results: bytes of the result arrays of all the bases (kept whatever the batch).
        budget: the bound [bytes].
        small_task_chunk: the batch a small task takes for speed (``CHUNK`` or more); never exceeded.

    Returns:
        At least 1: a single base whose arrays exceed the budget is still evaluated.
    """
    return int(max(1, min(small_task_chunk, (budget - results) // max(per_base, 1))))


def check_bases(X) -> np.ndarray:
    """Base vectors as an (M, 6) array of finite numbers, or a TaskError."""
    if isinstance(X, pin.SE3):
        X = [X]
    if isinstance(X, (list, tuple)) and X and all(isinstance(b, pin.SE3) for b in X):
        X = np.array([vector_from_pose(b) for b in X])
    try:
        X = np.array(X, dtype=float)
    except (TypeError, ValueError):
        raise TaskError("bases must be an array of shape (M, 6) (x, y, z, w, p, r) [m, rad] or a list of SE3") from None
    if X.ndim == 1 and X.shape == (6,):
        X = X[None]
    if X.ndim != 2 or X.shape[1] != 6 or not np.all(np.isfinite(X)):
        raise TaskError(f"the base poses must be finite (x, y, z, w, p, r) rows, shape (M, 6); got shape {X.shape}")
    return X


def default_compiled(n_bases: int, n_poses: int = 0) -> bool:
    """Whether ``evaluate_many`` takes the compiled core by default for a batch of ``n_bases`` bases of ``n_poses``.

    From ``COMPILED_MIN_BASES`` bases, or ``COMPILED_MIN_BASE_POSES`` bases x poses (a long program), unless the
    environment's switch ``ROBOT_PLACEMENT_COMPILED`` is ``0`` (the command line has no option of its own).
    Callers that cut a batch into pieces (Dask) decide once for the whole batch, so that its numbers do not
    depend on the cutting.
    """
    many = n_bases >= COMPILED_MIN_BASES or n_bases * n_poses >= COMPILED_MIN_BASE_POSES
    return os.environ.get(COMPILED_ENV, "1") != "0" and many


class Evaluator:
    """Evaluates one task at many base poses (cached state: IK solver, wrap lanes, damped warm starts).

    Args:
        task: the task.
        ik: None for the robot's own solver, ``"damped"`` to force the generic path.

    Not thread safe: the damped IK uses the robot's Pinocchio data.
    """

    def __init__(self, task: Task, ik: str | None = None):
        self.task = task
        robot = task.robot
        self.solver = solver_named(robot, ik)
        self.lanes = lanes_of(robot)
        # a redundant arm's IK has a continuum of solutions: warm starts would make
        # the result depend on the history, so it is always solved from the fixed seeds
        self._use_warm = robot.nv <= robot.task_dim and not self.solver.batched
        self._warm: list[dict[str, np.ndarray]] = [{} for _ in task.poses]
        self._w_singular = SINGULAR_RATIO * robot.reference_manipulability
        self.evaluations = 0
        self.gradient_evaluations = 0
        from ..collision import cell_of  # None for a task without obstacles and self-collision (nothing checked)

        self.cell = cell_of(task)
        self.verdict: cell_checks.CellVerdict | None = None  # the last _options' collision checks
        self.ik_reach: np.ndarray | None = None  # the last _options' bases whose poses all have an IK solution
        self._unmasked: IKSolutions | None = None
        # order: free: each evaluation also chooses the visiting order (.order)
        self.free_order = FreeOrder(self) if task.visit_order is not None else None
        self._single: SingleBase | None = None  # evaluate()'s fast one-base auto path (.single), built on first use
        self._long: LongMixed | None = None  # evaluate()'s long mixed programs (.long_mixed), built on first use

    def slots(self) -> int:
        """Solution slots S per target of the solver (a closed form's family size, a branch each for the damped IK)."""
        if isinstance(self.solver, DampedSolver):
            return len(self.task.robot.branch_names)
        if hasattr(self.solver, "n_psi"):  # SRS: 8 solutions at each sampled arm angle
            return 8 * self.solver.n_psi
        s = self.solver.solve_many(np.eye(3)[None], np.zeros((1, 3)), checked=False)
        return s.valid.shape[1]

    def bytes_per_base(self) -> int:
        """Bytes [B] of one base's arrays at a batch's peak: poses x slots x joints x ``BYTES_PER_IK_VALUE``."""
        return len(self.task.poses) * self.slots() * self.task.robot.nv * BYTES_PER_IK_VALUE

    # -- stages -------------------------------------------------------------

    def targets(self, x_b: np.ndarray) -> list[pin.SE3]:
        """Tip poses in the base frame, eq. 4-5: ``bT = (wT_b)^-1 wT``."""
        T_b = pose_from_vector(x_b)
        return [T_b.actInv(P) for P in self.task.poses]

    def _solve(self, R: np.ndarray, p: np.ndarray, wanted, checked: bool = True) -> IKSolutions:
        """Stage 2: every IK solution, shapes (M, N, S, ...)."""
        M, N = p.shape[:2]
        if self.solver.batched:
            s = self.solver.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3), checked=checked)
            S = s.valid.shape[1]
            w = None if s.manipulability is None else s.manipulability.reshape(M, N, S)
            u, valid, branch = s.u.reshape(M, N, S, -1), s.valid.reshape(M, N, S), s.branch.reshape(M, N, S)
            return IKSolutions(u, valid, branch, w, s.checked)
        rows = []
        for m in range(M):
            warm = self._warm if self._use_warm else None
            s = self.solver.solve_many(R[m], p[m], warm=warm, wanted=wanted)
            if self._use_warm:
                names = self.task.robot.branch_names
                for k in range(N):
                    self._warm[k].update({names[b]: s.u[k, i] for i, b in enumerate(s.branch[k]) if b >= 0})
            rows.append(s)
        u, valid, branch = (np.stack([getattr(s, f) for s in rows]) for f in ("u", "valid", "branch"))
        return IKSolutions(u, valid, branch, manipulability_of_frames(self.task.robot, self.task.robot.chain.frames(u)))

    def _singular(self, q: np.ndarray) -> np.ndarray:
        """Manipulability below 1e-6 of the arm's reference, shape (M, N) for q (M, N, nv)."""
        return manipulability_of_frames(self.task.robot, self.task.robot.chain.frames(q)) < self._w_singular

    def _fallback(self, c: Candidates, m: int, allowed: np.ndarray, extra=None):
        """The full dynamic programme of one base over every allowed slot and wrap (exact, slower).

        Args:
            allowed: slots each pose may use, shape (N, S).
            extra: per pose, further URDF solutions to consider (singular poses), or None.

        Returns:
            (time [s], q (N, nv) URDF [rad]) or None when a pose has no candidate.
        """
        robot, task = self.task.robot, self.task
        cands = []
        for k in range(len(task.poses)):
            rows = [robot.wrap_candidates(c.u[m, k, s]) for s in np.nonzero(allowed[k] & c.ok[m, k])[0]]
            if extra is not None and extra[k]:
                rows += [robot.wrap_candidates(u) for u in extra[k]]
            rows = [r for r in rows if len(r)]
            if not rows:
                return None
            cands.append(np.vstack(rows))
        path, total = select_wraps(task.time_model, task.cycle, [robot.to_controller(x) for x in cands])
        return total, np.array([x[i] for x, i in zip(cands, path, strict=True)])

    def _settle(self, q: np.ndarray, flagged: np.ndarray, c: Candidates, m: int, allowed, label: int | None, targets):
        """At a singular pose the IK's solution is one of a continuum: take the one next to its neighbours.

        The damped IK started from a neighbouring pose's solution ends on a
        point of the singular set near it; those solutions join the pose's
        candidates and the dynamic programme chooses again, for the least time.

        Args:
            q: the configurations chosen at base m, shape (N, nv).
            flagged: which of them are singular, shape (N,).

        Returns:
            (time [s], q (N, nv), singular (N,)) for base m; a pose singular before settling stays flagged.
        """
        robot, task = self.task.robot, self.task
        singular = np.nonzero(flagged)[0]
        neighbours = {k: set() for k in singular}
        for i, j in task.moves:
            if i in neighbours:
                neighbours[i].add(j)
            if j in neighbours:
                neighbours[j].add(i)
        extra = [[] for _ in task.poses]
        for k in singular:
            for n in sorted(neighbours[k]):
                res = solve_ik(robot, targets[k], q[n])
                if res.converged and (label is None or robot.branch_index(res.u) == label):
                    extra[k].append(res.u)
        total, q = self._fallback(c, m, allowed, extra)
        # a pose stays flagged: the settled solution lies within the IK's tolerance of the
        # singular set (at full stretch that is |q2| ~ 1e-5 rad, manipulability above the test),
        # and the gradient there is not meaningful either
        return total, q, self._singular(q[None])[0] | flagged

    def _option(self, c: Candidates, sols: IKSolutions, label, R, p, kernel: bool = False) -> Option:
        """Stage 4 for one option: ``label`` a branch index, or None for mixed.

        ``label`` may also be one branch index per base, shape (M,) (:meth:`_stacked`: the single-branch
        options of one base as the rows of one batch; every stage is row by row, so the same floats).
        ``kernel``: the mixed option of a long program takes the compiled kernel's choice on these candidates where
        it can (:mod:`.long_mixed`; the numpy path's answer, bit for bit in its configurations).
        """
        task = self.task
        M, N, S = c.ok.shape
        if kernel and label is None and self._long_mixed().applies:
            opt, done = self._long_mixed().options(sols, c)
            if not done.all():  # the numpy path's own selection for the other bases
                rest = np.nonzero(~done)[0]
                w = None if sols.manipulability is None else sols.manipulability[rest]
                part = IKSolutions(sols.u[rest], sols.valid[rest], sols.branch[rest], w, sols.checked)
                o = self._option(_rows(c, rest), part, None, R[rest], p[rest])
                for name in OPTION_FIELDS:
                    getattr(opt, name)[rest] = getattr(o, name)
            return opt
        labels = sols.branch
        per_row = label is not None and np.ndim(label) == 1
        allowed = c.ok if label is None else c.ok & (labels == (label[:, None, None] if per_row else label))
        if label is None:
            costs = bound_costs(c, task.time_model, task.moves, allowed)
            slots = best_slots(costs, task.moves, allowed, labels)
            inexact = np.zeros(M, dtype=bool)
        else:
            slots = argmax_short(allowed, 2)
            # two solutions on one branch (at a singularity)
            inexact = any_short(allowed.sum(axis=2) > 1, 1) if S > 1 else np.zeros(M, dtype=bool)
        sel = along_path(c, task.time_model, task.moves, slots)
        if label is None:
            sel = exact_mixed(c, task.time_model, task.moves, allowed, labels, costs, sel)
            slots = sel.slots
        time, q = sel.time.copy(), sel.q
        reach = all_short(any_short(allowed, 2), 1)
        redo = reach & (inexact | ~sel.exact)
        for m in np.nonzero(redo)[0]:
            out = self._fallback(c, m, allowed[m])
            time[m], q[m] = out if out is not None else (np.inf, q[m])
        time[~reach] = np.inf
        if sols.checked:
            # manipulability does not change with 2-pi wraps: read it from the slots, except where re-chosen
            singular = at_slots(sols.manipulability, slots) < self._w_singular
            if redo.any():
                singular[redo] = self._singular(q[redo])
            suspect = np.zeros(M, dtype=bool)
        else:
            singular, suspect = self._check(q, label, R, p)
        singular[~np.isfinite(time)] = False
        suspect &= np.isfinite(time)
        singular[suspect] = False
        settled = any_short(singular, 1)
        for m in np.nonzero(settled)[0]:
            targets = [pin.SE3(R[m, k], p[m, k]) for k in range(N)]
            lab = int(label[m]) if per_row else label
            time[m], q[m], singular[m] = self._settle(q[m], singular[m], c, m, allowed[m], lab, targets)
        if per_row:
            pose_labels = np.repeat(np.asarray(label)[:, None], N, axis=1)
        elif label is not None:
            pose_labels = np.full((M, N), label)
        else:  # each pose's slot, except where the fallback or the settling chose other solutions
            pose_labels = at_slots(labels, slots)
            again = redo | settled
            if again.any():
                pose_labels[again] = self.task.robot.branch_index(q[again])
        return Option(time, q, pose_labels, singular, suspect)

    def _check(self, q: np.ndarray, label: int | None, R, p) -> tuple[np.ndarray, np.ndarray]:
        """For unchecked (fast-mode) solutions: FK of the configurations used, (M, N, nv).

        Returns:
            singular (M, N), and suspect (M,): a configuration off its target by more than 1e-9 m /
            1e-9 rad, on another branch than its slot's map says, or singular (branch labels are
            conventions there): such bases are evaluated again with every solution checked.
        """
        robot = self.task.robot
        f = robot.chain.frames(q)
        singular = manipulability_of_frames(robot, f) < self._w_singular
        dp, dR = robot.space.frame_errors(f, R, p)
        suspect = any_short((dp > POSITION_TOL) | (dR > ROTATION_TOL) | singular, 1)
        if label is not None and robot.branch_tests:
            suspect |= any_short(robot.branch_index(q, f) != label, 1)
        return singular, suspect

    def _options(
        self, X: np.ndarray, branch: str, compare_mixed: bool, allow_fast: bool = True, every: bool = False,
        kernel: bool = False,
    ):  # fmt: skip
        """Stages 1-4 for bases X (M, 6): the options by name, and the branches searched (``kernel``: _option)."""
        robot = self.task.robot
        names = robot.branch_names
        if branch in ("auto", MIXED):
            wanted = names
        else:
            wanted = (branch,)
        R, p = targets_in_base(self.task, X)
        # one branch: the closed form's fast mode (no FK of the slots not used), checked afterwards
        fast = (
            len(wanted) == 1 and branch != MIXED and getattr(self.solver, "label_map", None) is not None and allow_fast
        )
        redundant = getattr(self.solver, "redundant", False)  # its grid: checked where used (redundancy.py)
        sols = self._solve(R, p, None if branch in ("auto", MIXED) else wanted, checked=not (fast or redundant))
        if fast:
            # the slot map names the one slot of this branch: the others need no wrap candidates
            keep = np.nonzero(self.solver.label_map == names.index(wanted[0]))[0]
            sols = IKSolutions(sols.u[:, :, keep], sols.valid[:, :, keep], sols.branch[:, :, keep], None, False)
        on_branch = sols.valid if len(wanted) > 1 else sols.valid & (sols.branch == names.index(wanted[0]))
        ik_reach = on_branch.any(axis=2).all(axis=1)  # every pose solved on a branch searched, joint limits aside
        labels = [names.index(b) for b in wanted] if branch != MIXED else []
        if branch == MIXED or (compare_mixed and len(wanted) > 1):
            labels.append(None)
        # mixed, and a redundant arm on any branch: the colliding slots removed before selecting, so that
        # collisions enter the choice (of each pose's solution; of the arm angle on the redundancy grid)
        masked = self.cell is not None and (None in labels or redundant)
        if self.cell is not None:
            reach = cell_checks.reach_of(sols)
            hit = np.zeros(sols.valid.shape[:2], dtype=int)
            if masked:
                self._unmasked = sols if len(X) == 1 else None  # to name the pair if every slot collides
                sols, hit = cell_checks.free_slots(self.cell, X, sols)
        # stages 3-4 for the bases where every pose has a solution (in a map, often half of them)
        live = all_short(any_short(sols.valid, 2), 1)
        if live.all():
            found = self._select(sols, labels, R, p, kernel)
        else:
            at = np.nonzero(live)[0]
            w = None if sols.manipulability is None else sols.manipulability[at]
            part = IKSolutions(sols.u[at], sols.valid[at], sols.branch[at], w, sols.checked)
            found = self._select(part, labels, R[at], p[at], kernel) if len(at) else [None] * len(labels)
            found = [_scatter(o, at, sols.u.shape) for o in found]
        options = {MIXED if label is None else names[label]: o for label, o in zip(labels, found, strict=True)}
        redo = np.zeros(len(X), dtype=bool)
        for o in options.values():
            redo |= o.suspect
        if redo.any():
            idx = np.nonzero(redo)[0]
            again, _ = self._options(X[idx], branch, compare_mixed, allow_fast=False)  # every solution checked
            for b, o in options.items():
                for name in OPTION_FIELDS:
                    getattr(o, name)[idx] = getattr(again[b], name)
        if self.cell is not None:  # a colliding option is no option (evaluation/cell.py)
            repair = self._mixed_repair(X, sols, options) if masked and self.cell.options.paths else None
            check_all = every or len(X) == 1
            # a redundant arm's arm angles are polished off the grid: its chosen configurations are checked again
            self.verdict = cell_checks.check_options(
                self.cell, self.task, X, options, self._pick, branch, masked and not redundant, check_all, hit, reach,
                repair,
            )  # fmt: skip
        self.ik_reach = ik_reach  # set last: the suspect rows' _options above set it for their rows only
        return options, sols

    def _mixed_repair(self, X: np.ndarray, sols: IKSolutions, options: dict[str, Option]):
        """For ``mixed`` with paths checked: ``rows -> fixed``, the rows' choice made again with the moves checked.

        Every free solution slot of each pose (``sols`` after :func:`cell_checks.free_slots`) with each of its wraps
        inside the limits is a candidate; :func:`cell_checks.free_sequence` picks the fastest sequence whose moves
        are free, exactly. The mixed option's rows are replaced in place.
        """
        robot = self.task.robot

        def repair(rows: np.ndarray) -> np.ndarray:
            o = options[MIXED]
            fixed = np.zeros(len(rows), dtype=bool)
            for j, m in enumerate(rows):
                cands = []
                for k in range(sols.u.shape[1]):
                    reps = [robot.wrap_candidates(sols.u[m, k, s]) for s in np.nonzero(sols.valid[m, k])[0]]
                    reps = [r for r in reps if len(r)]
                    cands.append(np.vstack(reps) if reps else np.zeros((0, robot.nv)))
                out = cell_checks.free_sequence(self.cell, self.task, X[m], cands)
                if out is None:
                    continue
                o.time[m], o.q[m] = out
                o.labels[m] = robot.branch_index(o.q[m][None])[0]
                o.singular[m] = self._singular(o.q[m][None])[0]
                fixed[j] = True
            return fixed

        return repair

    def _select(self, sols: IKSolutions, labels: list[int | None], R, p, kernel: bool = False) -> list[Option]:
        """Stages 3-4: wrap candidates, then each option (a branch index, or None for mixed; ``kernel``: _option)."""
        if getattr(self.solver, "redundant", False):  # the arm angle of each pose is optimized too
            return select_redundant(self, sols, labels, R, p)
        c = candidates(self.task.robot, self.lanes, sols.u, sols.valid)
        singles = [label for label in labels if label is not None]
        if len(sols.u) == 1 and len(singles) > 1 and sols.checked:
            return self._stacked(c, sols, labels, singles, R, p, kernel)
        return [self._option(c, sols, label, R, p, kernel) for label in labels]

    def _stacked(
        self, c: Candidates, sols: IKSolutions, labels, singles: list[int], R, p, kernel: bool = False
    ) -> list[Option]:
        """One base's single-branch options as the B rows of one batch (B = len(singles)), then split.

        The numpy stages' cost at one base is their per-call overhead, paid once per option; every
        stage works row by row (the candidates' lanes were chosen from this base alone), so row b equals
        the option of ``singles[b]`` evaluated alone, bit for bit (tests/evaluation/test_single_base.py).
        """
        B = len(singles)
        rep = np.zeros(B, dtype=int)  # every row is base 0
        cb = Candidates(c.u[rep], c.Q[rep], c.V[rep], c.V_ok[rep], c.ok[rep], c.C, c.lanes)
        w = None if sols.manipulability is None else sols.manipulability[rep]
        sb = IKSolutions(sols.u[rep], sols.valid[rep], sols.branch[rep], w, sols.checked)
        both = self._option(cb, sb, np.array(singles), R[rep], p[rep])
        rows = iter(range(B))
        out = []
        for label in labels:
            if label is None:
                out.append(self._option(c, sols, None, R, p, kernel))
                continue
            b = next(rows)
            out.append(Option(*(getattr(both, name)[b : b + 1].copy() for name in OPTION_FIELDS)))
        return out

    @staticmethod
    def _pick(options: dict[str, Option], branch: str) -> tuple[np.ndarray, list[str]]:
        """Stage 5: per base, the option used; the first branch (in branch order) within 1e-9 of the fastest.

        Exact ties (the two wrist branches of a spherical wrist) must not be decided by rounding.
        """
        if branch == MIXED:
            return options[MIXED].time, [MIXED]
        singles = [b for b in options if b != MIXED]
        T = np.array([options[b].time for b in singles])  # (B, M)
        t_min = T.min(axis=0)
        first = np.argmax(T <= t_min * (1 + 1e-9), axis=0)
        return first, singles

    # -- entry points --------------------------------------------------------

    def evaluate_many(
        self,
        X,
        branch: str | None = None,
        chunk: int | None = None,
        progress=None,
        every_branch: bool = False,
        memory_budget: int | None = None,
        compiled: bool | None = None,
    ) -> Evaluations:
        """The task at base vectors X (x, y, z, w, p, r) [m, rad], shape (M, 6).

        Args:
            branch: overrides the task's branch (``"auto"`` tries all, ``"mixed"``).
            chunk: bases per batch; None for ``CHUNK``, or more for a small task (``BATCH_VALUES`` joint
                values per pose and branch searched), or fewer so that the batches and the results fit in
                ``memory_budget``. The numbers do not depend on it.
            progress: a callable taking the number of bases done so far (e.g. a tqdm update), or None.
            every_branch: with collisions checked (docs/collisions.md), check every branch's choice, so that
                ``branch_times`` are all collision-free; by default only the fastest free one is found.
            memory_budget: bound [bytes] on the arrays of the evaluation (results plus one batch); None for
                ``MEMORY_BUDGET`` (512 MiB). A batch is never smaller than one base.
            compiled: True for the compiled core where :func:`.compiled.use_compiled` says it applies (the
                numpy path's answers to 1e-12 s, the same statuses; not always bit for bit), False to force
                the numpy path (the reference); None (default): True for batches of at least
                ``COMPILED_MIN_BASES`` bases or ``COMPILED_MIN_BASE_POSES`` bases x poses
                (:func:`default_compiled`), or ``LONG_MIXED_MIN_BASES`` bases of a long ``mixed`` program
                (:mod:`.long_mixed`), unless the environment variable ``ROBOT_PLACEMENT_COMPILED`` is ``0``. On the
                numpy path a long ``mixed`` program takes the kernel's choice on the numpy path's own candidates
                (:mod:`.long_mixed`: the same configurations); the pure numpy reference is
                ``ROBOT_PLACEMENT_COMPILED=0``.
        """
        X = check_bases(X)
        task, robot, tm = self.task, self.task.robot, self.task.time_model
        branch = task.branch if branch is None else branch
        if self.free_order is not None:
            return self.free_order.evaluate_many(X, branch, progress)
        if memory_budget is not None and int(memory_budget) <= 0:
            raise TaskError(f"memory_budget must be a positive number of bytes, got {memory_budget!r}")
        if compiled is None:
            compiled = default_compiled(len(X), len(task.poses)) or (
                branch == MIXED and len(X) >= LONG_MIXED_MIN_BASES and self._long_mixed().applies
            )
        if compiled and use_compiled(self, branch):
            return evaluate_compiled(self, X, branch, progress, memory_budget)
        if compiled and branch == MIXED and use_compiled_mixed(self):
            return evaluate_mixed_compiled(self, X, progress, memory_budget)
        if compiled and not every_branch and use_cell_compiled(self, branch):  # a cell: the kernel's options, checked
            return evaluate_cell_compiled(self, X, branch, progress, memory_budget)
        M, N = len(X), len(task.poses)
        nm = len(task.moves)
        names = robot.branch_names
        # branches as integer codes into (*names, mixed, "") while filling, as text once at the end
        mixed_code, none_code = len(names), -1
        time = np.full(M, np.inf)
        chosen = np.full(M, none_code)
        pose_branches = np.full((M, N), none_code, dtype=np.int16)  # codes; text (M, N) at the end
        limiting = np.full((M, nm), -1, dtype=int)
        move_times = np.full((M, nm), np.inf)
        singular = np.zeros(M, dtype=bool)
        searched = () if branch == MIXED else (names if branch == "auto" else (branch,))
        branch_times = np.full((M, len(searched)), np.inf)
        if chunk is None:
            branches = len(names) if branch in ("auto", MIXED) else 1
            chunk = max(CHUNK, BATCH_VALUES // (N * branches * robot.nv))
            budget = MEMORY_BUDGET if memory_budget is None else int(memory_budget)
            if budget <= 0:
                raise TaskError(f"memory_budget must be a positive number of bytes, got {memory_budget!r}")
            # results: times, codes, the (M, N) text, the (M, moves) limits and times, the branch times
            results = M * (8 * 3 + 8 * len(searched) + N * (2 + 8) + nm * 16)
            chunk = batch_bases(self.bytes_per_base(), results, budget, chunk)
        starts = np.array([i for i, _ in task.moves])
        ends = np.array([j for _, j in task.moves])
        angles = np.full((M, N), np.nan) if hasattr(self.solver, "arm_angles") else None
        collides = None if self.cell is None else np.zeros(M, dtype=bool)
        limited = np.zeros(M, dtype=bool)
        for a in range(0, M, chunk):
            Xc = X[a : a + chunk]
            self.evaluations += len(Xc)
            options, _ = self._options(Xc, branch, compare_mixed=False, every=every_branch, kernel=True)
            if collides is not None:
                collides[a : a + len(Xc)] = self.verdict.collides
            if branch == MIXED:
                opt = options[MIXED]
                t, q, lab, sing = opt.time, opt.q, opt.labels, opt.singular
                br = mixed_code
            else:
                first, singles = self._pick(options, branch)
                stack = [options[b] for b in singles]
                t, q, lab, sing = (_choose([getattr(o, f) for o in stack], first) for f in OPTION_FIELDS[:4])
                br = np.array([names.index(b) for b in singles])[first]
            ok = np.isfinite(t)
            sl = slice(a, a + len(Xc))
            limited[sl] = self.ik_reach & ~ok & (True if collides is None else ~collides[sl])
            for col, b in enumerate(searched):
                branch_times[sl, col] = options[b].time
            time[sl] = t
            chosen[sl] = np.where(ok, br, none_code)
            pose_branches[sl] = np.where(ok[:, None], lab, none_code)
            qc = to_controller(q, robot.C)
            jt = tm.joint_times(qc[:, ends] - qc[:, starts])  # (m, moves, nv)
            limiting[sl] = np.where(ok[:, None], argmax_short(jt, 2), -1)
            move_times[sl] = np.where(ok[:, None], reduce_short(np.maximum, jt, 2) + tm.move_overhead_s, np.inf)
            singular[sl] = any_short(sing, 1) & ok
            if angles is not None and ok.any():
                angles[sl][ok] = self.solver.arm_angles(q[ok])
            if progress is not None:
                progress(min(a + chunk, M))
        text = np.array([*names, MIXED, ""], dtype=object)  # code -1 is ""
        chosen, pose_branches = text[chosen], text[pose_branches]
        return Evaluations(
            X,
            time,
            np.isfinite(time),
            chosen,
            pose_branches,
            limiting,
            move_times,
            singular,
            self.solver.name,
            tuple(searched),
            branch_times,
            angles,
            collides,
            limited=limited,
        )

    single_fast = True  # evaluate() takes the fast one-base path (.single) where it applies; False: the reference
    # True: a redundant arm's arm angles polished in the coarse round only, without the exact finish (the times are
    # upper bounds); set only while ``auto``'s global method ranks its seeds (optimize/global_.py, screen_seeds)
    redundancy_screen = False

    def _long_mixed(self) -> LongMixed:
        """A long mixed program's one-base kernel choice (:class:`.long_mixed.LongMixed`; ``applies`` False: never)."""
        if self._long is None:
            self._long = LongMixed(self, COMPILED_ENV)
        return self._long

    def _single_base(self) -> SingleBase:
        """The fast one-base path's cached arrays (:class:`.single.SingleBase`; ``applies`` False: never taken)."""
        if self._single is None:
            self._single = SingleBase(self, MIXED_NOTE_GAIN)
        return self._single

    def evaluate(
        self, x_b: np.ndarray, gradient: bool = False, branch: str | None = None, compiled: bool = False
    ) -> Evaluation:
        """The task at base pose x_b = (x, y, z, w, p, r) [m, rad].

        Args:
            branch: overrides the task's branch (``"auto"`` tries all).
            compiled: True for the compiled one-base kernel where it applies (:mod:`.single_compiled`: the
                numpy path's answer to 1e-12 s; numba loads on the first call); False (default): the numpy path.

        Raises:
            UnreachableError: no branch reaches every pose within the joint limits.
        """
        task, robot = self.task, self.task.robot
        x_b = np.asarray(x_b, dtype=float)
        if x_b.shape != (6,) or not np.all(np.isfinite(x_b)):
            raise TaskError(f"the base pose must be 6 finite numbers (x, y, z, w, p, r), got {x_b!r}")
        self.evaluations += 1
        branch = task.branch if branch is None else branch
        if self.free_order is not None:
            self.gradient_evaluations += int(gradient)
            return self.free_order.evaluate(x_b, gradient, branch)
        if compiled and branch != MIXED:
            done = compiled_single(self, branch, MIXED_NOTE_GAIN).evaluate(x_b, gradient)
            if done is not None:  # else handed back: the numpy path below answers
                self.gradient_evaluations += int(gradient)
                return done
        fast = self._single_base().options(x_b) if branch == "auto" and self.single_fast else None
        if fast is None:
            options, sols = self._options(x_b[None], branch, compare_mixed=branch == "auto", kernel=True)
        else:
            options, sols = fast
        branch_times = {b: float(o.time[0]) for b, o in options.items() if b != MIXED and np.isfinite(o.time[0])}
        if branch == MIXED:
            pick = MIXED if np.isfinite(options[MIXED].time[0]) else None
        else:
            first, singles = self._pick(options, branch)
            pick = singles[int(first[0])] if np.isfinite(options[singles[int(first[0])]].time[0]) else None
        if pick is None:
            if self.cell is not None and self.verdict.collides[0]:
                raise self._collides(x_b, options, branch)
            raise self._unreachable(sols, branch, x_b)
        opt = options[pick]
        q, total = opt.q[0], float(opt.time[0])
        mixed_time = None
        if branch == "auto" and MIXED in options:
            t_mixed = float(options[MIXED].time[0])
            if t_mixed < total * (1 - MIXED_NOTE_GAIN):
                mixed_time = t_mixed
        q_c = robot.to_controller(q)
        # every move's motion and joint times at once (elementwise: the floats of TimeModel.move_time per move)
        tm, pairs = task.time_model, task.moves
        starts, ends = [i for i, _ in pairs], [j for _, j in pairs]
        dQ = q_c[ends] - q_c[starts]
        T = tm.joint_times(dQ)
        limits = np.argmax(T, axis=1).tolist()
        moves = moves_of(pairs, dQ, T, limits, tm.move_overhead_s)
        grad = S = None
        if gradient:
            self.gradient_evaluations += 1
            S = joint_sensitivities(robot, q, self.targets(x_b), x_b)
            slopes = tm.joint_time_slopes(dQ)  # eq. 9 of every move, as move_time_gradient reads them
            grad = np.zeros(6)
            for m, (i, j) in enumerate(pairs):
                lim = limits[m]
                grad += slopes[m, lim] * (S[j, lim] - S[i, lim])
        names = robot.branch_names
        return Evaluation(
            time=total,
            branch=pick,
            base=pose_from_vector(x_b),
            base_vector=x_b.copy(),
            moves=moves,
            q=q,
            q_controller=q_c,
            gradient=grad,
            joint_jacobians=S,
            branch_times=branch_times,
            pose_branches=tuple(names[b] for b in opt.labels[0]),
            singular_poses=tuple(int(k) for k in np.nonzero(opt.singular[0])[0]),
            mixed_time=mixed_time,
            ik=self.solver.name,
            time_model=task.time_model,
            arm_angles=self.solver.arm_angles(q) if hasattr(self.solver, "arm_angles") else None,
            collision=None if self.cell is None else self._collision_summary(x_b, q),
        )

    def _collision_summary(self, x_b: np.ndarray, q: np.ndarray) -> CollisionSummary:
        """The clearance of the chosen configurations q (N, nv) [rad] at base x_b, and along the moves with paths."""
        cell = self.cell
        per_pose = [cell.clearance(x_b, q[k]) for k in range(len(q))]
        best = min(per_pose, key=lambda c: c.distance)
        if cell.options.paths:
            for i, j in self.task.moves:
                samples, _ = cell.path_samples(q[i], q[j])
                if len(samples):
                    c = cell.clearance(x_b, samples)
                    best = c if c.distance < best.distance else best
        return CollisionSummary(
            free=bool(best.distance >= cell.options.clearance),
            min_clearance=float(best.distance),
            closest=best.pair,
            checked="paths" if cell.options.paths else "poses",
            pose_clearance=tuple(float(c.distance) for c in per_pose),
            clearance=cell.options.clearance,
            note=cell.note,
        )

    def _collides(self, x_b: np.ndarray, options: dict[str, Option], branch: str):
        """The error of a base where every choice collides: the fastest one's first colliding pose or move."""
        from ..collision import CollisionError

        before = self.verdict.before
        where = f"with the base at {np.round(x_b[:3] * 1000, 3).tolist()} mm"
        order = sorted(
            (float(t[0]), b) for b, t in before.items() if np.isfinite(t[0]) and (b != MIXED or branch == MIXED)
        )
        for _, b in order:
            q = options[b].q[0]
            for k in range(len(q)):
                pair = self.cell.colliding_pair(x_b, q[k])
                if pair is not None:
                    return CollisionError(
                        f"every solution collides {where}: pose {k + 1} of the fastest ({b}) hits {pair[1]!r} with "
                        f"{pair[0]!r}; move the base or the obstacle",
                        pair=pair,
                        pose_index=k,
                    )
            for i, j in self.task.moves if self.cell.options.paths else ():
                pair, s = self.cell.path_hit(x_b, q[i], q[j])
                if pair is not None:
                    return CollisionError(
                        f"every solution collides {where}: the move {i + 1}->{j + 1} of the fastest ({b}) hits "
                        f"{pair[1]!r} with {pair[0]!r} at {s:.0%} of the way; add a via point or move the obstacle",
                        pair=pair,
                        move=(i, j),
                    )
        sols, names = self._unmasked, self.task.robot.branch_names
        mixed = options.get(MIXED)
        hint = (
            f"; branch: mixed has a collision-free choice ({float(mixed.time[0]):.4f} s)"
            if branch != MIXED and mixed is not None and np.isfinite(mixed.time[0])
            else "; move the base or the obstacle"
        )
        for k in range(sols.valid.shape[1]):  # the first pose with a colliding slot, of the first branch wanted
            for s in np.nonzero(sols.valid[0, k])[0]:
                b = names[sols.branch[0, k, s]] if sols.branch[0, k, s] >= 0 else "?"
                if branch not in ("auto", MIXED) and b != branch:
                    continue
                pair = self.cell.colliding_pair(x_b, sols.u[0, k, s])
                if pair is not None:
                    return CollisionError(
                        f"every choice of solutions collides {where}: e.g. pose {k + 1} on branch {b} hits "
                        f"{pair[1]!r} with {pair[0]!r}{hint}",
                        pair=pair,
                        pose_index=k,
                    )
        return CollisionError(f"every choice of solutions collides {where}{hint}")

    def _unreachable(self, sols: IKSolutions, branch: str, x_b) -> UnreachableError:
        robot = self.task.robot
        single = branch not in ("auto", MIXED)
        on = f" on branch {branch}" if single else ""
        where = f"with the base at {np.round(x_b[:3] * 1000, 3).tolist()} mm"
        valid, labels = sols.valid[0], sols.branch[0]
        if single:
            valid = valid & (labels == robot.branch_names.index(branch))
        for k in range(valid.shape[0]):
            if not valid[k].any():
                from ..units import distance_text  # the pose and its distance from the shoulder, against the reach

                far = distance_text(robot, self.task.poses[k], pose_from_vector(x_b))
                return UnreachableError(
                    f"pose {k + 1} is out of reach{on} {where} (it is {far}); move the base closer or drop the pose",
                    pose_index=k,
                    reason="out of reach",
                )
        for k in range(valid.shape[0]):
            if not any(len(robot.wrap_candidates(sols.u[0, k, s])) for s in np.nonzero(valid[k])[0]):
                return UnreachableError(
                    f"pose {k + 1} is reachable{on} only outside the joint limits {where}; "
                    "move the base or choose another branch",
                    pose_index=k,
                    reason="outside joint limits",
                )
        return UnreachableError(
            f"no single branch{on} reaches every pose within the joint limits {where}; "
            "move the base or choose another branch",
            reason="outside joint limits",
        )


def evaluate(
    task: Task, base: pin.SE3 | None = None, gradient: bool = False, ik: str | None = None, compiled: bool = False
) -> Evaluation:
    """Move time of a task with the robot's base at ``base``.

    Long on purpose: one base through the same stages as :meth:`evaluate_many`, then its moves and gradient.

    Args:
        task: the task (see :func:`robot_placement.load_task`).
        base: base pose in the world frame; None for the task's initial base.
        gradient: also compute d time / d (x, y, z, w, p, r) (eq. 9-14).
        ik: None for the robot's own IK solver, ``"damped"`` to force the generic one.
        compiled: True for the compiled one-base kernel where it applies (OPW, UR and planar 2R closed forms,
            paper time model, ``auto`` or one branch, no collisions; :mod:`.single_compiled`): tens of
            microseconds per call after the first, which loads numba (0.6 s CPU), the numpy path's answer to
            1e-12 s; for a program that evaluates one task at many bases. False (default): the numpy path.

    Returns:
        An :class:`Evaluation` (SI units).

    Raises:
        UnreachableError: a pose cannot be reached within the joint limits.
        TaskError: a non-planar base for a planar robot.
    """
    base = task.base if base is None else base
    if not isinstance(base, pin.SE3):
        raise TaskError(f"base must be a pinocchio.SE3, got {type(base).__name__}")
    if task.planar:
        check_planar_base(base)
    return Evaluator(task, ik=ik).evaluate(vector_from_pose(base), gradient=gradient, compiled=compiled)


def evaluate_many(
    task: Task,
    bases,
    *,
    branch: str | None = None,
    ik: str | None = None,
    progress=None,
    memory_budget: int | None = None,
    compiled: bool | None = None,
) -> Evaluations:
    """The task at many base poses at once (the batched form of :func:`evaluate`, same rules and numbers).

    Long on purpose: the batches' results are written into the preallocated output arrays in one loop.

    Args:
        task: the task.
        bases: base vectors (x, y, z, w, p, r) [m, rad], shape (M, 6), or a list of ``pin.SE3``.
        branch: overrides the task's branch (``"auto"``, ``"mixed"`` or a branch name).
        ik: None for the robot's own IK solver, ``"damped"`` to force the generic one.
        progress: a callable taking the number of bases done, or None.
        memory_budget: bound [bytes] on the evaluation's arrays; None for 512 MiB (the bases are taken in
            batches that fit; the numbers do not depend on it).
        compiled: True for the compiled core where it applies (OPW, UR and planar 2R closed forms, paper
            time model, one branch or ``auto``, no collisions; the numpy path's answers to 1e-12 s), False to
            force the numpy path (the reference); None (default): True for at least 1024 bases unless
            ``ROBOT_PLACEMENT_COMPILED=0``.

    Returns:
        :class:`Evaluations` (arrays; time inf where unreachable).
    """
    X = check_bases(bases)
    if task.planar and np.any(np.abs(X[:, 2:5]) > 1e-12):
        raise TaskError("a planar robot's base must have z = 0 and W = P = 0; give only x, y (and r)")
    return Evaluator(task, ik=ik).evaluate_many(
        X, branch=branch, progress=progress, memory_budget=memory_budget, compiled=compiled
    )
