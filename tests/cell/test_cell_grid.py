"""Global against a brute-force grid over the base on every CoBRA task (issue 17's correctness check).

The reference is built without the collision code of the evaluation (evaluation/cell.py): the task evaluated
without obstacles on each named branch at every base of the grid, and each branch's configurations checked with
coal called pair by pair (the boxes, the links' shapes at Pinocchio's own FK, the self pairs chosen in the test
by the documented rule: links more than one joint apart and apart at home). The best collision-free cell is found
lazily: the (base, branch) pairs in order of their obstacle-free time (a lower bound of the time with the cell),
the first free one is the best. Then fine grids (a quarter of the coarse spacing) the same way, around the best
coarse cell and around global's optimum.

Asserted: global's optimum is collision-free (coal directly) and at or below the best free grid cell (within
0.2 %) wherever the grid finds one, and global says "no collision-free base" only where the grid finds none.
"""

from __future__ import annotations

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest

from robot_placement import optimize
from robot_placement.collision import cell_of
from robot_placement.evaluation import Evaluator
from robot_placement.exceptions import InfeasibleError
from robot_placement.poses import pose_from_vector
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec

COARSE = 9  # grid points per axis over the base region (250 mm apart over 2 m)
FINE = 5  # points per axis of the fine grid, a quarter of the coarse spacing apart, centred on the best cell
TOLERANCE = 2e-3  # global within 0.2 % of the best free grid cell (issue 17)


class Direct:
    """Coal called pair by pair on a task's robot and obstacles, independent of the cell's pool and pair list."""

    def __init__(self, task):
        self.task, robot = task, task.robot
        cell = cell_of(task)  # only its shapes: the links' convex hulls made from the URDF
        n_obs = len(task.obstacles)
        self.obstacles = [(cell.geom.geometryObjects[i].geometry, o.placement) for i, o in enumerate(task.obstacles)]
        self.links = [
            (g.geometry, g.parentJoint - 1, g.placement)  # joint 1 of the cell model is its free flyer
            for g in cell.geom.geometryObjects[n_obs:]
        ]
        self.model, self.data = robot.model, robot.model.createData()
        self.margin = task.collision.clearance
        self.self_pairs = []
        if task.collision.self_collision:
            home = np.clip(np.zeros(robot.nv), robot.urdf_lower, robot.urdf_upper)
            placed = self._placed(np.zeros(6), home)
            n = len(self.links)
            for a in range(n):
                for b in range(a + 1, n):
                    if abs(self.links[a][1] - self.links[b][1]) > 1 and not self._hit(placed[a], placed[b], 0.0):
                        self.self_pairs.append((a, b))

    def _placed(self, x_b: np.ndarray, u: np.ndarray) -> list[tuple]:
        pin.forwardKinematics(self.model, self.data, u)
        T_b = pose_from_vector(x_b)
        return [(g, T_b * self.data.oMi[j] * M) for g, j, M in self.links]

    @staticmethod
    def _hit(a, b, margin: float) -> bool:
        req, res = coal.CollisionRequest(), coal.CollisionResult()
        req.security_margin = margin
        return coal.collide(a[0], a[1], b[0], b[1], req, res)

    def collides(self, x_b: np.ndarray, u: np.ndarray) -> bool:
        placed = self._placed(x_b, u)
        if any(self._hit(o, link, self.margin) for o in self.obstacles for link in placed):
            return True
        return any(self._hit(placed[a], placed[b], self.margin) for a, b in self.self_pairs)


def best_free_cell(task, X: np.ndarray) -> tuple[float, np.ndarray | None]:
    """The least time over the bases X (M, 6) and the named branches of a collision-free choice, and its base.

    Returns:
        (time [s], base) or (inf, None) when every reachable (base, branch) collides.
    """
    bare = dataclasses.replace(task, obstacles=(), collision=dataclasses.replace(task.collision, self_collision=False))
    ev = Evaluator(bare)
    assert ev.cell is None  # the reference does not go through evaluation/cell.py
    res = ev.evaluate_many(X, branch="auto")
    direct = Direct(task)
    m, col = np.nonzero(np.isfinite(res.branch_times))
    for k in np.argsort(res.branch_times[m, col], kind="stable"):
        e = ev.evaluate(X[m[k]], branch=res.branch_names[col[k]])
        if not any(direct.collides(X[m[k]], q) for q in e.q):
            return e.time, X[m[k]]
    return np.inf, None


def _grid(lo: np.ndarray, hi: np.ndarray, n: int) -> np.ndarray:
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    X = np.zeros((n**3, 6))
    X[:, :3] = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return X


def _fine(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``FINE``^3 bases within half a coarse step of x [m] (clipped to the bounds)."""
    half = (hi - lo) / (COARSE - 1) / 2
    return _grid(np.maximum(x[:3] - half, lo), np.minimum(x[:3] + half, hi), FINE)


@pytest.mark.parametrize("name", [p.stem for p in sorted(COBRA.glob("*.json"))])
def test_global_is_at_or_below_the_best_free_grid_cell(name):
    """The fine grids: around the best coarse cell, and around global's optimum (a free cell there faster than
    global would show a local optimum missed)."""
    task = task_from_dict(cobra_spec(COBRA / f"{name}.json", {"self": True}, drop_missing_meshes=True))
    lo = np.array([task.bounds[d][0] for d in "xyz"])
    hi = np.array([task.bounds[d][1] for d in "xyz"])
    best, x_best = best_free_cell(task, _grid(lo, hi, COARSE))
    if x_best is not None:
        best = min(best, best_free_cell(task, _fine(x_best, lo, hi))[0])
    try:
        r = optimize(task, method="global")
    except InfeasibleError as e:
        assert "no collision-free base" in str(e)
        assert x_best is None, f"global found no collision-free base; the grid has one at {best:.4f} s"
        return
    opt = r.optimal
    direct = Direct(task)
    assert opt.collision.free and not any(direct.collides(opt.base_vector, q) for q in opt.q)
    best = min(best, best_free_cell(task, _fine(opt.base_vector, lo, hi))[0])
    assert np.isfinite(best)  # the fine grid around global's optimum has a free cell
    assert opt.time <= best * (1 + TOLERANCE), (opt.time, best)
