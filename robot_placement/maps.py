"""Maps: the task time over a grid of base positions (the paper's Fig. 4-6).

Darker is faster in the plots (:mod:`robot_placement.views.plots`); points where the
robot cannot reach every pose within its joint limits are marked unreachable, and in a cell
(docs/collisions.md) points where every pose is reached but every choice of solutions collides
are marked apart, as colliding.
"""

from __future__ import annotations

import contextlib
import sys
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .evaluation import Evaluator
from .evaluation.results import status_labels
from .exceptions import TaskError, UnreachableError
from .parallel import evaluate_times
from .poses import BASE_DOFS, vector_from_pose
from .task import Task

MAX_N = 1001  # grid points per axis: a 1001 x 1001 map holds 1e6 cells (8 MB of times)


@dataclass(frozen=True)
class TimeMap:
    """Task time on a grid of two base DOFs, the others held at ``base``.

    Attributes:
        axes: the two DOF names, e.g. ``("x", "y")``.
        u, v: grid values of the first and second DOF [m or rad], shapes (nu,), (nv,).
        times: task time [s], shape (nv, nu); ``inf`` where unreachable.
        reachable: True where every pose is reached within the joint limits, shape (nv, nu).
        branch: the IK branch used (``"auto"``: the fastest at each point).
        base: the base pose the other DOFs are taken from.
        collides: for a task with obstacles or self-collision on, True where every pose is reached but
            every choice of solutions collides (:attr:`Evaluations.collides`), shape (nv, nu); else None.
    """

    axes: tuple[str, str]
    u: np.ndarray
    v: np.ndarray
    times: np.ndarray
    reachable: np.ndarray
    branch: str
    base: pin.SE3
    collides: np.ndarray | None = None

    @property
    def status(self) -> np.ndarray:
        """``reachable``, ``collides`` or ``unreachable`` at each point, shape (nv, nu)."""
        return status_labels(self.reachable, self.collides)

    @property
    def best(self) -> tuple[float, float, float]:
        """(time [s], u, v) of the fastest grid point; raises TaskError if none is reachable."""
        return grid_best(self.times, self.reachable, (self.u, self.v))


def grid_best(times: np.ndarray, reachable: np.ndarray, grids) -> tuple[float, ...]:
    """(time [s], the value of each DOF [m or rad]) of the fastest point of a 2-D or 3-D map.

    Args:
        times: task times [s], indexed with the last DOF first (``[j, i]`` for (u, v), ``[k, j, i]``).
        reachable: where every pose is reached, the shape of ``times``.
        grids: the values of each DOF, in the map's axis order.

    Raises:
        TaskError: no point of the map is reachable.
    """
    if not reachable.any():
        raise TaskError("no point of the map reaches every pose; widen the map or move the poses")
    idx = np.unravel_index(int(np.argmin(times)), times.shape)
    return (float(times[idx]), *(float(g[i]) for g, i in zip(grids, reversed(idx), strict=True)))


def time_map(
    task: Task,
    axes: tuple[str, str] = ("x", "y"),
    n: int = 41,
    limits: dict[str, tuple[float, float]] | None = None,
    base: pin.SE3 | None = None,
    branch: str | None = None,
    ik: str | None = None,
    progress: bool | None = None,
    client=None,
) -> TimeMap:
    """Evaluate the task on an n x n grid of two base DOFs (one batched :func:`evaluate_many`).

    Args:
        axes: two of x y z w p r.
        n: grid points per axis (2 ... ``MAX_N``).
        limits: DOF -> (lower, upper) [m or rad]; default the task's bounds.
        base: pose of the DOFs not on the map; default the task's initial base.
        branch: IK branch (``auto``, ``mixed`` or a name of the robot's); default the task's,
            as ``robot-placement map`` draws it: for ``auto`` the fastest branch at every point.
            Pass the branch of one base (e.g. ``evaluate(task, base).branch``) for a map on one
            branch, continuous where it reaches.
        ik: None for the robot's own IK solver, ``"damped"`` to force the generic one.
        progress: show a progress bar (tqdm on stderr); None shows one when the map is
            estimated to take more than 2 s.
        client: a ``distributed.Client``: the grid is evaluated on its workers in pieces of
            whole batches (:func:`robot_placement.parallel.evaluate_times`); the times equal the
            single-process map's exactly (closed-form IK). None: in this process.

    Raises:
        TaskError: unknown axes, missing limits, n out of range.
    """
    if len(axes) != 2 or any(a not in BASE_DOFS for a in axes) or axes[0] == axes[1]:
        raise TaskError(f"a map needs two different axes from x y z w p r, got {axes}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_N:
        raise TaskError(f"a map needs 2 <= n <= {MAX_N} points per axis, got {n!r}")
    limits = dict(task.bounds) | dict(limits or {})
    missing = [a for a in axes if a not in limits]
    if missing:
        raise TaskError(f"the map needs limits for {', '.join(missing)}: add base.bounds or pass limits")
    base = task.base if base is None else base
    x0 = vector_from_pose(base)
    ev = Evaluator(task, ik=ik)
    branch = map_branch(ev, x0, branch)
    iu, iv = BASE_DOFS.index(axes[0]), BASE_DOFS.index(axes[1])
    u = np.linspace(*limits[axes[0]], n)
    v = np.linspace(*limits[axes[1]], n)
    X = np.tile(x0, (n * n, 1))
    X[:, iu] = np.tile(u, n)
    X[:, iv] = np.repeat(v, n)
    collides = None
    if client is not None:
        [flat] = evaluate_times(client, task, [X], branch=branch, ik=ik, progress=progress)
        times = flat.reshape(n, n)
    else:
        with progress_bar(ev, X, progress, "map") as update:
            result = ev.evaluate_many(X, branch=branch, progress=update)
        times = result.time.reshape(n, n)
        if result.collides is not None:
            collides = result.collides.reshape(n, n)
    return TimeMap(tuple(axes), u, v, times, np.isfinite(times), branch, base, collides)


def map_branch(ev: Evaluator, x0: np.ndarray, branch: str | None, per_point: bool = True) -> str:
    """The branch a map is drawn on: ``branch``, else the task's (``auto``: the fastest at each point).

    With ``per_point=False`` the task's ``auto`` becomes the fastest branch at x0 (one branch keeps
    a map continuous; :func:`robot_placement.maps3d.time_map_3d` draws that), or ``auto`` where x0
    reaches nothing.
    """
    if branch is not None:
        return branch
    branch = ev.task.branch
    if branch == "auto" and not per_point:
        try:
            return ev.evaluate(x0).branch
        except UnreachableError:
            return "auto"
    return branch


def map_branch_option(task: Task, branch: str | None) -> str:
    """The branch of ``map --branch``: the one given (auto, mixed or a name of the robot's), else the task's.

    Raises:
        TaskError: an unknown branch name, with the closest names of the robot's.
    """
    branch = task.branch if branch is None else branch.strip()
    names = task.robot.branch_names
    if branch not in ("auto", "mixed", *names):
        import difflib

        close = difflib.get_close_matches(branch, names, n=3, cutoff=0.5)
        hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
        raise TaskError(
            f"--branch {branch!r} is not a branch of {task.robot.name}; {hint}use auto, mixed or one of "
            f"{', '.join(names)}"
        )
    return branch


def branch_label(branch: str) -> str:
    """A map's branch in words, for its legend and the command line's line: ``auto`` says what it means."""
    if branch == "auto":
        return "auto (the fastest at each point)"
    if branch == "mixed":
        return "mixed (each pose on its fastest branch)"
    return branch


@contextlib.contextmanager
def progress_bar(ev: Evaluator, X: np.ndarray, show: bool | None, what: str):
    """A tqdm bar over the bases of X when ``show`` (None: on a terminal, when the run is estimated above 2 s).

    The estimate times a small first batch; the bar then counts the bases done.
    """
    if show is None:
        show = sys.stderr.isatty() and len(X) > 1024
        if show:  # time a first batch: small runs stay quiet
            probe = X[:1024]
            t0 = time.perf_counter()
            ev.evaluate_many(probe)
            ev.evaluations -= len(probe)
            show = (time.perf_counter() - t0) / len(probe) * len(X) > 2.0
    if not show:
        yield None
        return
    from tqdm import tqdm

    with tqdm(total=len(X), desc=what, unit="base", leave=False) as bar:

        def update(done: int) -> None:
            bar.update(done - bar.n)

        yield update
