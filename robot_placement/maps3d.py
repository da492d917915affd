"""3-D maps: the task time over a grid of three base DOFs (e.g. x, y, z), in this process or on Dask.

Slice ``k`` of a :class:`TimeMap3D` (the third DOF at its ``k``-th value) is the 2-D
:func:`robot_placement.maps.time_map` over the first two DOFs with the base's third DOF there,
on the same branch: each slice is evaluated as that map is (one batched evaluation, or on a
``distributed.Client`` in pieces of whole batches), so the numbers are the same.

On disk (:func:`save_npz`) a 3-D map is an ``.npz`` of ``times`` [s] (inf where unreachable),
``reachable``, ``axes``, one array per axis in mm or deg, ``branch`` and ``base`` (x, y, z [mm],
w, p, r [deg]).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .evaluation import Evaluator
from .exceptions import TaskError
from .files import write_durable
from .maps import TimeMap, grid_best, map_branch
from .parallel import evaluate_times, local_client
from .poses import BASE_DOFS, dof_unit, dof_unit_name, pose_from_vector, vector_from_pose, vector_to_mm_deg
from .task import Task

MAX_N_3D = 201  # grid points per axis of a 3-D map: 201^3 = 8.1e6 cells (65 MB of times)


@dataclass(frozen=True)
class TimeMap3D:
    """Task time on a grid of three base DOFs, the others held at ``base``.

    Attributes:
        axes: the three DOF names, e.g. ``("x", "y", "z")``.
        values: grid values of each DOF [m or rad], three arrays of shape (n,).
        times: task time [s], shape (n, n, n) indexed ``[k, j, i]`` (third, second, first DOF); inf
            where unreachable.
        reachable: True where every pose is reached within the joint limits, shape (n, n, n).
        branch: the IK branch used (``"auto"``: the fastest at each point).
        base: the base pose the other DOFs are taken from.
    """

    axes: tuple[str, str, str]
    values: tuple[np.ndarray, np.ndarray, np.ndarray]
    times: np.ndarray
    reachable: np.ndarray
    branch: str
    base: pin.SE3

    @property
    def cells(self) -> int:
        """Number of grid points."""
        return int(self.times.size)

    @property
    def best(self) -> tuple[float, float, float, float]:
        """(time [s], value of each DOF [m or rad]) of the fastest grid point; TaskError if none is reachable."""
        return grid_best(self.times, self.reachable, self.values)

    def slice(self, k: int) -> TimeMap:
        """The 2-D map over the first two DOFs at the third DOF's ``k``-th value."""
        x0 = vector_from_pose(self.base)
        x0[BASE_DOFS.index(self.axes[2])] = self.values[2][k]
        return TimeMap(
            (self.axes[0], self.axes[1]),
            self.values[0],
            self.values[1],
            self.times[k],
            self.reachable[k],
            self.branch,
            pose_from_vector(x0),
        )


def grid_3d(x0: np.ndarray, axes: tuple[str, str, str], values) -> list[np.ndarray]:
    """The base vectors of each slice, as :func:`robot_placement.maps.time_map` builds a 2-D grid.

    Returns:
        one (n0 n1, 6) array per value of the third DOF [m, rad].
    """
    iu, iv, iw = (BASE_DOFS.index(a) for a in axes)
    u, v, w = values
    blocks = []
    for wk in w:
        X = np.tile(x0, (len(u) * len(v), 1))
        X[:, iu] = np.tile(u, len(v))
        X[:, iv] = np.repeat(v, len(u))
        X[:, iw] = wk
        blocks.append(X)
    return blocks


def check_map_3d(task: Task, axes, n: int, limits: dict | None = None) -> dict[str, tuple[float, float]]:
    """The limits [m or rad] of a 3-D map's DOFs (the task's bounds, then ``limits``), or a TaskError.

    Raises:
        TaskError: bad axes (a planar robot: x y r only), n out of range, missing limits.
    """
    if len(axes) != 3 or any(a not in BASE_DOFS for a in axes) or len(set(axes)) != 3:
        raise TaskError(f"a 3-D map needs three different axes from x y z w p r, got {tuple(axes)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= MAX_N_3D:
        raise TaskError(f"a 3-D map needs 2 <= n <= {MAX_N_3D} points per axis, got {n!r}; give a smaller n")
    if task.planar and any(a in ("z", "w", "p") for a in axes):
        raise TaskError(f"a planar robot's base moves in x y r only; a 3-D map of it is over x,y,r, not {tuple(axes)}")
    limits = dict(task.bounds) | dict(limits or {})
    missing = [a for a in axes if a not in limits]
    if missing:
        raise TaskError(f"the map needs limits for {', '.join(missing)}: add base.bounds or pass limits")
    return limits


def time_map_3d(
    task: Task,
    axes: tuple[str, str, str] = ("x", "y", "z"),
    n: int = 41,
    limits: dict[str, tuple[float, float]] | None = None,
    base: pin.SE3 | None = None,
    branch: str | None = None,
    ik: str | None = None,
    client=None,
    progress: bool | None = None,
) -> TimeMap3D:
    """Evaluate the task on an n x n x n grid of three base DOFs.

    Args:
        task: the task.
        axes: three different DOFs of x y z w p r.
        n: grid points per axis (2 ... ``MAX_N_3D``).
        limits: DOF -> (lower, upper) [m or rad]; default the task's bounds.
        base: pose of the DOFs not on the map; default the task's initial base.
        branch: IK branch; default the task's, and for ``auto`` the fastest branch at ``base``
            (one branch keeps the volume continuous; :func:`robot_placement.maps.time_map` draws the task's
            ``auto`` per point); ``"auto"`` for the fastest at every point.
        ik: None for the robot's own IK solver, ``"damped"`` for the generic one.
        client: a ``distributed.Client`` to evaluate the slices on its workers; None: this process.
        progress: a progress bar on stderr (None: on a terminal).

    Raises:
        TaskError: bad axes, missing limits, n out of range.
    """
    limits = check_map_3d(task, axes, n, limits)
    base = task.base if base is None else base
    x0 = vector_from_pose(base)
    ev = Evaluator(task, ik=ik)
    branch = map_branch(ev, x0, branch, per_point=False)
    values = tuple(np.linspace(*limits[a], n) for a in axes)
    blocks = grid_3d(x0, tuple(axes), values)
    if client is not None:
        flat = evaluate_times(client, task, blocks, branch=branch, ik=ik, progress=progress, what="3-D map")
    else:
        show = progress if progress is not None else False
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=len(blocks), desc="3-D map", unit="slice", leave=False)
        flat = []
        for X in blocks:
            flat.append(ev.evaluate_many(X, branch=branch).time)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
    times = np.stack([t.reshape(n, n) for t in flat])
    return TimeMap3D(tuple(axes), values, times, np.isfinite(times), branch, base)


def save_npz(tmap: TimeMap3D, path: str | Path) -> Path:
    """Write a 3-D map as ``.npz``: ``times`` [s], ``reachable``, ``axes``, one array per axis [mm or deg],
    ``branch``, ``base`` (x, y, z [mm], w, p, r [deg]). Returns the path written."""
    path = Path(path)
    arrays = {a: v / dof_unit(a) for a, v in zip(tmap.axes, tmap.values, strict=True)}
    with open(path, "wb") as f:
        np.savez(
            f,
            times=tmap.times,
            reachable=tmap.reachable,
            axes=np.array(tmap.axes),
            branch=np.array(tmap.branch),
            base=vector_to_mm_deg(vector_from_pose(tmap.base)),
            **arrays,
        )
        f.flush()
    return path


def plot_time_map_3d(tmap: TimeMap3D, slices: int = 6):
    """Filled contours of ``slices`` slices of a 3-D map, evenly spaced along its third DOF, on one colour scale.

    Returns:
        the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    from .views.plots import plot_time_map

    n3 = len(tmap.values[2])
    ks = np.unique(np.linspace(0, n3 - 1, min(slices, n3)).round().astype(int))
    cols = min(3, len(ks))
    rows = -(-len(ks) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.2 * rows), squeeze=False)
    c = tmap.axes[2]
    finite = tmap.times[tmap.reachable]
    levels = 30  # one colour scale for every slice, when they have a range
    if finite.size and finite.max() > finite.min():
        levels = np.linspace(finite.min(), finite.max(), 31)
    for ax, k in zip(axs.flat, ks, strict=False):
        plot_time_map(tmap.slice(int(k)), ax=ax, levels=levels)
        ax.set_title(
            f"{c} = {tmap.values[2][k] / dof_unit(c):.1f} {dof_unit_name(c)}, branch {tmap.branch}", fontsize=9
        )
    for ax in list(axs.flat)[len(ks) :]:
        ax.set_visible(False)
    fig.suptitle(f"task time over the base {'-'.join(tmap.axes[:2])}, slices along {c} (dark red: unreachable)")
    fig.tight_layout()
    return fig


def cli_map_3d(task: Task, axes, n: int, base, ik, workers: int | None, out: str, fmt: str) -> int:
    """``robot-placement map TASK --axes x,y,z``: the map's ``.npz`` beside the image of its slices.

    Args:
        task: the task.
        axes: three DOF names.
        n: grid points per axis.
        base: pose of the DOFs not on the map, or None.
        ik: None or ``"damped"``.
        workers: evaluate on a local Dask cluster of that many processes; None: in this process.
        out: the image file, checked by the command line; the ``.npz`` takes its stem.
        fmt: the image format.
    """
    import io
    import os

    check_map_3d(task, axes, n)  # before a cluster starts
    with local_client(workers) as client:
        tmap = time_map_3d(task, tuple(axes), n=n, base=base, ik=ik, client=client)
    npz = Path(os.path.splitext(out)[0] + ".npz") if os.path.isfile(out) or not os.path.exists(out) else None
    fig = plot_time_map_3d(tmap)
    image = io.BytesIO()
    fig.savefig(image, format=fmt, dpi=90, bbox_inches="tight")
    try:
        write_durable(out, image.getvalue())
        if npz is not None:
            save_npz(tmap, npz)
    except OSError as e:
        raise TaskError(f"cannot write {out}: {e.strerror or e}; give a writable --out path") from None
    wrote = f"{out} and {npz}" if npz is not None else out
    if tmap.reachable.any():
        t, *vals = tmap.best
        at = ", ".join(f"{a} = {v / dof_unit(a):.1f}" for a, v in zip(tmap.axes, vals, strict=True))
        best = f"best grid point {t:.4f} s at {at}"
    else:
        best = "no grid point reaches every pose"
    print(
        f"wrote {wrote}: {n}x{n}x{n} grid over {'-'.join(tmap.axes)}, branch {tmap.branch}, "
        f"{100 * tmap.reachable.mean():.0f} % reachable, {best}"
    )
    return 0
