"""The optimization problem: the free base DOFs, their bounds, the guard, the result type."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..evaluation import Evaluation, Evaluator
from ..exceptions import TaskError, UnreachableError
from ..poses import BASE_DOFS, DEG, MM, vector_from_pose
from ..sensitivity import manipulability_index, reference_manipulability
from ..task import Task

METHODS = ("paper", "minimax", "global", "auto")
UNIT = np.array([MM] * 3 + [DEG] * 3)  # [m/mm, rad/deg]
GUARD = 1e-2


@dataclass(frozen=True)
class OptimizationResult:
    """Outcome of :func:`optimize`.

    Attributes:
        method: the method run: ``paper``, ``minimax`` or ``global`` (``auto`` runs one of the last two).
        initial: the task evaluated at the initial base; None when it reaches no pose set
            (possible for ``global`` only).
        optimal: the task evaluated at the optimal base (never slower than ``initial``
            when ``initial`` keeps the constraints).
        base: the optimal base pose in the world frame.
        improvement_pct: 100 (t_initial - t_optimal) / t_initial; 0.0 when the task takes
            0 s at the initial base (all poses identical: nothing to gain); None without ``initial``.
        branch: IK branch of the optimum.
        iterations: accepted steps (paper) or SLSQP iterations (summed over polishes for global).
        evaluations: objective evaluations (each one IK of every pose).
        gradient_evaluations: evaluations that also computed the gradient.
        wall_time_s: wall-clock time of the run [s].
        history: base vectors (x, y, z, w, p, r) [m, rad] of the iterates, shape (K, 6).
        history_times: task time at each iterate [s], shape (K,).
        local_optima: distinct optima found (global), best first; ``(optimal,)`` otherwise.
        message: how the run ended.
        task: the task optimized (so that a view or a report needs only the result).
        notes: what the user should know about the optimum, as sentences (a faster branch, a DOF
            the time does not depend on, a bound reached; :mod:`.auto`).
        requested_method: the method asked for (``auto``, or the same as ``method``).
        convergence: the global method's best time against evaluations, shape (K, 2): (evaluations
            so far, best time so far [s]) after the seeds and after each polish; None for the local methods.
        robustness: the optimum's robustness over the installation tolerance
            (:class:`robot_placement.robustness.Robustness`), or None.
    """

    method: str
    initial: Evaluation | None
    optimal: Evaluation
    base: pin.SE3
    improvement_pct: float | None
    branch: str
    iterations: int
    evaluations: int
    gradient_evaluations: int
    wall_time_s: float
    history: np.ndarray
    history_times: np.ndarray
    local_optima: tuple[Evaluation, ...]
    message: str
    task: Task | None = None
    notes: tuple[str, ...] = ()
    requested_method: str | None = None
    convergence: np.ndarray | None = None
    robustness: object = None


def improvement_pct(initial: Evaluation | None, optimal: Evaluation) -> float | None:
    """100 (t_initial - t_optimal) / t_initial; 0 for a task of 0 s (identical poses), None without initial."""
    if initial is None:
        return None
    if initial.time <= 0.0:
        return 0.0
    return 100.0 * (initial.time - optimal.time) / initial.time


class Problem:
    """A task restricted to its free DOFs, with memoized evaluations (cached state)."""

    def __init__(self, task: Task, x0: np.ndarray, min_manipulability: float | None):
        self.task = task
        self.free = np.array([BASE_DOFS.index(d) for d in task.free], dtype=int)
        if self.free.size == 0:
            raise TaskError("base.free is empty: name the DOFs the optimizer may move (x y z w p r)")
        self.x0 = np.asarray(x0, dtype=float)
        lo = np.full(6, -np.inf)
        hi = np.full(6, np.inf)
        for dof, (a, b) in task.bounds.items():
            lo[BASE_DOFS.index(dof)], hi[BASE_DOFS.index(dof)] = a, b
        self.lo, self.hi = lo[self.free], hi[self.free]
        z0 = self.x0[self.free]
        outside = [i for i in range(z0.size) if not self.lo[i] - 1e-12 <= z0[i] <= self.hi[i] + 1e-12]
        if outside:
            # x0 is task.base unless optimize() was given a base (the command line's --base)
            given = not np.array_equal(self.x0, vector_from_pose(task.base))
            source = "--base (optimize's base argument)" if given else "base.initial of the task"
            i = outside[0]
            dof = task.free[i]
            unit, name = (MM, "mm") if dof in "xyz" else (DEG, "deg")
            raise TaskError(
                f"the initial base from {source} has {dof} = {z0[i] / unit:g} {name}, outside "
                f"base.bounds.{dof} [{self.lo[i] / unit:g}, {self.hi[i] / unit:g}] {name}; "
                f"{'give a --base' if given else 'move base.initial'} inside the bounds"
            )
        self.min_manipulability = min_manipulability
        # The optimum may lie on the workspace edge, where the arm is singular
        # and dq/dx_b unbounded (eq. 12). SLSQP's manipulability constraint uses
        # at least a guard of 1e-2 of the largest manipulability over the IK
        # seeds, which keeps the constraint Jacobians finite (planar arm:
        # |q2| >= 0.6 deg); a user margin above the guard replaces it.
        self.guard = max(min_manipulability or 0.0, GUARD * reference_manipulability(task.robot))
        self.evaluator = Evaluator(task)
        # (evaluations so far, best time so far [s]) after each stage of a run (the global method's seeds
        # and polishes), for the convergence plot; a stage appends with :meth:`mark`
        self.trace: list[tuple[int, float]] = []
        self._cache: dict[tuple[bytes, str, bool], Evaluation | None] = {}

    def mark(self, time: float) -> None:
        """Append (evaluations so far, the least of ``time`` [s] and the best so far) to :attr:`trace`."""
        best = min(time, self.trace[-1][1]) if self.trace else time
        self.trace.append((self.evaluator.evaluations, float(best)))

    def full(self, z: np.ndarray) -> np.ndarray:
        x = self.x0.copy()
        x[self.free] = z
        return x

    def evaluate(self, z: np.ndarray, branch: str, gradient: bool = False) -> Evaluation | None:
        """The task at free coordinates z on ``branch``; None when unreachable within the joint limits."""
        zb = np.asarray(z, float).tobytes()
        if (zb, branch, True) in self._cache:  # an evaluation with gradient serves both
            return self._cache[(zb, branch, True)]
        if (zb, branch, False) in self._cache and (not gradient or self._cache[(zb, branch, False)] is None):
            return self._cache[(zb, branch, False)]
        key = (zb, branch, gradient)
        try:
            ev = self.evaluator.evaluate(self.full(z), gradient=gradient, branch=branch)
        except UnreachableError:
            ev = None
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = ev
        return ev


def respects_margin(prob: Problem, ev: Evaluation | None, level: float | None = None) -> bool:
    """True when ev exists and keeps the singularity margin at every pose (if one is set).

    Args:
        level: the least manipulability to keep instead of ``min_manipulability`` (minimax's guard), or None.
    """
    m = prob.min_manipulability if level is None else level
    if ev is None:
        return False
    return m is None or min(manipulability_index(prob.task.robot, u) for u in ev.q) >= m * (1 - 1e-6)
