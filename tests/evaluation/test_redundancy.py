"""The optimized redundancy of SRS arms (evaluation.redundancy): continuity in the base, and brute force.

References: a 2 deg grid over every pose's arm angle (each branch, an exact min-plus search written here), and the
time's own steps along a 0.5 mm line of bases.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation import redundancy
from robot_placement.objective import Evaluator
from robot_placement.poses import pose_from_vector, pose_to_mm_deg
from robot_placement.task import task_from_dict

from ..conftest import task_through

VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"
QS = [[0, 40, 0, -70, 0, 50, 0], [50, 30, 10, -90, 20, 40, 30], [-40, 50, -10, -60, -20, 60, -30]]


def _cycle(name):
    return task_through(rp.load_robot(VENDOR / f"{name}.urdf"), np.deg2rad(QS), cycle=True)


@pytest.mark.parametrize("name", ["motoman_sia20d", "kuka_lbr_iiwa_14_r820"])
def test_time_is_continuous_along_a_line_of_bases(name):
    task = _cycle(name)
    X = np.zeros((25, 6))
    X[:, 0] = -0.004 + 0.0005 * np.arange(25)  # 0.5 mm steps
    X[:, 1] = 0.01
    t = rp.evaluate_many(task, X).time
    assert np.isfinite(t).all()
    step = np.abs(np.diff(t))
    # no jump: every step within 1.5x the line's typical step (the slope is ~1.2 ms/mm here)
    assert step.max() <= 1.5 * np.median(step) + 1e-7 * t.max(), np.round(step * 1e3, 4)


def _grid_best(task, x_b, step_deg=2.0):
    """The least cycle time over a grid of every pose's arm angle, each single branch (an independent min-plus)."""
    robot = task.robot
    grid = np.deg2rad(np.arange(-180.0, 180.0, step_deg))
    targets = [pose_from_vector(x_b).actInv(P) for P in task.poses]  # eq. 4-5
    sols = []
    for T in targets:
        R = np.broadcast_to(T.rotation, (len(grid), 3, 3))
        p = np.broadcast_to(T.translation, (len(grid), 3))
        u, ok, _ = robot.ik.solve_at(R, p, grid)  # (G, 8, 7)
        u, ok = u.reshape(-1, 7), ok.reshape(-1)
        ok &= np.array([robot.within_limits(x) if k else False for x, k in zip(u, ok, strict=True)])
        sols.append((np.where(ok[:, None], u, 0.0) @ robot.C.T, ok, robot.branch_index(np.where(ok[:, None], u, 0.0))))
    best = np.inf
    tm = task.time_model
    for label in range(len(robot.branch_names)):
        Q = []
        for q, ok, b in sols:
            keep = ok & (b == label)
            if not keep.any():
                break
            Q.append(q[keep])
        else:
            c01 = tm.joint_times(Q[1][None] - Q[0][:, None]).max(-1)
            c12 = tm.joint_times(Q[2][None] - Q[1][:, None]).max(-1)
            c20 = tm.joint_times(Q[0][None] - Q[2][:, None]).max(-1)
            via = np.min(c01[:, :, None] + c12[None], axis=1)  # (a, c)
            best = min(best, float(np.min(via + c20.T)))
    return best


@pytest.mark.parametrize("name", ["motoman_sia20d", "kuka_lbr_iiwa_14_r820"])
def test_redundancy_matches_a_grid_over_the_arm_angles(name):
    task = _cycle(name)
    x_b = np.array([0.01, -0.005, 0.0, 0.0, 0.0, 0.02])
    ev = rp.evaluate(task, pose_from_vector(x_b))
    best = _grid_best(task, x_b)
    # the continuous optimum is below the 2 deg grid's, and not far from it
    assert ev.time <= best * (1 + 1e-9)
    assert ev.time >= best * (1 - 5e-3)
    assert ev.arm_angles is not None and ev.arm_angles.shape == (3,)


def _free_cycle(name):
    """The 3-pose cycle with x, y and yaw free within +-100 mm, +-30 deg."""
    task = _cycle(name)
    spec = {
        "robot": str(task.robot.urdf_path),
        "poses": [
            {"xyz": [float(v) for v in xyz], "wpr": [float(v) for v in wpr]}
            for xyz, wpr in (pose_to_mm_deg(P) for P in task.poses)
        ],
        "cycle": True,
        "time_model": {"kind": "paper", "accel": [150, 150, 200, 200, 250, 250, 300]},
        "base": {"free": ["x", "y", "r"], "bounds": {"x": [-100, 100], "y": [-100, 100], "r": [-30, 30]}},
    }
    return task_from_dict(spec)


@pytest.mark.parametrize("name", ["motoman_sia20d", "kuka_lbr_iiwa_14_r820"])
def test_global_matches_a_grid_over_base_and_redundancy(name):
    task = _free_cycle(name)
    res = rp.optimize(task, "global", n_seeds=16)
    assert res.optimal.arm_angles is not None
    # the grid over the base (5 x 5 x 3 over the bounds: 50 mm, 30 deg), each cell with its optimized redundancy
    # (global is 0.6-0.8 % below a 7 x 7 x 5 one on both arms, with 16 seeds as with 32)
    gx, gr = np.linspace(-0.1, 0.1, 5), np.deg2rad(np.linspace(-30.0, 30.0, 3))
    X = np.zeros((len(gx) ** 2 * len(gr), 6))
    X[:, 0] = np.repeat(gx, len(gx) * len(gr))
    X[:, 1] = np.tile(np.repeat(gx, len(gr)), len(gx))
    X[:, 5] = np.tile(gr, len(gx) ** 2)
    grid = rp.evaluate_many(task, X)
    assert res.optimal.time <= np.min(grid.time) * (1 + 2e-3)
    # the grid's cells are optima over the redundancy: spot-checked by brute force over the arm angles
    for i in (int(np.argmin(grid.time)), 0, len(X) // 2):
        best = _grid_best(task, X[i])
        assert grid.time[i] <= best * (1 + 1e-9)
        assert grid.time[i] >= best * (1 - 5e-3)


@pytest.mark.parametrize("name", ["motoman_sia20d", "kuka_lbr_iiwa_14_r820"])
def test_map_has_no_jumps_and_does_not_depend_on_the_call(name):
    task = _cycle(name)
    g = 0.001 * np.arange(-3, 4)  # a 7 x 7 map at 1 mm
    X = np.zeros((49, 6))
    X[:, 0], X[:, 1] = np.repeat(g, 7), np.tile(g, 7)
    t = rp.evaluate_many(task, X).time.reshape(7, 7)
    assert np.isfinite(t).all()
    for axis in (0, 1):
        step = np.abs(np.diff(t, axis=axis))
        # no jump: every step within 2x the map's typical step in that direction (a wrong basin costs ~1 %)
        assert step.max() <= 2.0 * np.median(step) + 1e-7 * t.max(), (axis, np.round(step * 1e3, 4))
    # the same numbers one base at a time, and in another order
    ev = Evaluator(task)
    for i in (0, 24, 48):
        assert ev.evaluate(X[i]).time == t.ravel()[i]
    assert np.array_equal(rp.evaluate_many(task, X[::-1]).time, t.ravel()[::-1])


def _random_cycle(name, n_poses, seed):
    """A cycle through the tips of random configurations within 70 % of the joint ranges."""
    robot = rp.load_robot(VENDOR / f"{name}.urdf")
    rng = np.random.default_rng(seed)
    qs = [rng.uniform(0.7 * robot.urdf_lower, 0.7 * robot.urdf_upper) for _ in range(n_poses)]
    return task_through(robot, qs, cycle=True)


@pytest.mark.parametrize("name", ["motoman_sia20d", "kuka_lbr_iiwa_14_r820"])
def test_pruning_does_not_change_the_chosen_time(name, monkeypatch):
    """Candidates left unpolished by the bounds GRID_GAIN and FINE_GAIN: the chosen time is that of polishing all."""
    rng = np.random.default_rng(3)
    X = np.zeros((12, 6))
    X[:, :2] = rng.uniform(-0.1, 0.1, (12, 2))
    X[:, 5] = rng.uniform(-np.pi / 6, np.pi / 6, 12)
    pruned = 0
    for task in (_cycle(name), _random_cycle(name, 4, 11)):
        ev = Evaluator(task)
        res = ev.evaluate_many(X, chunk=len(X))
        pruned += int(np.sum(ev.last_levels < 2))
        with monkeypatch.context() as m:
            m.setattr(redundancy, "GRID_GAIN", 1.0)
            m.setattr(redundancy, "FINE_GAIN", 1.0)
            m.setattr(redundancy, "MIXED_BB_MARGIN", np.inf)
            ref = Evaluator(task).evaluate_many(X, chunk=len(X))
        assert np.array_equal(np.isfinite(res.time), np.isfinite(ref.time))
        ok = np.isfinite(ref.time)
        assert ok.sum() >= 6
        np.testing.assert_allclose(res.time[ok], ref.time[ok], rtol=1e-9, atol=0)
        # an option left coarse or on the grid has an upper bound as its time, never below the chosen one
        assert np.all(res.branch_times[ok] >= res.time[ok, None] * (1 - 1e-9))
    assert pruned > 0  # the bounds did leave candidates out
