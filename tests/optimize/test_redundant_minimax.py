"""Minimax over the base and the arm angles of a redundant arm (optimize/redundant.py, evaluation/active_set.py).

References: central differences of the closed forms for every Jacobian; a grid over the base whose cells are the
evaluator's optimum over q7, spot-checked by a brute force over every pose's family and q7 (as
tests/evaluation/test_redundancy_panda.py) for the shipped Panda task's optimum.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation import targets_in_base
from robot_placement.ik.panda import solve_panda_at
from robot_placement.optimize import redundant
from robot_placement.optimize.problem import Problem
from robot_placement.poses import pose_from_vector, vector_from_pose
from robot_placement.task import load_task

from ..evaluation.test_redundancy import _free_cycle
from ..evaluation.test_redundancy_panda import _states, _time

TASKS = Path(rp.__file__).resolve().parent / "tasks"


@pytest.fixture(scope="module")
def panda_task():
    return load_task(TASKS / "panda_floor.yaml")


def _check_piece_jacobians(task, z: np.ndarray, branch: str):
    """Every column of a joint piece's d q_c / d (z, psi) against central differences of the piece itself."""
    prob = Problem(task, vector_from_pose(task.base), None)
    assert redundant.applies(prob)
    ev = prob.evaluate(z, branch, gradient=True)
    assert ev is not None
    piece = redundant.JointPiece(prob, ev)
    v = np.concatenate([z, piece.psi0])
    at = piece.evaluate(v)
    # at the reference's own arm angles the piece is the evaluation's configuration and time
    assert at.time == pytest.approx(ev.time, rel=1e-9)
    N = len(task.poses)
    S = at.joint_jacobians[:, :, np.concatenate([prob.free, 6 + np.arange(N)])]
    h = 1e-6
    for j in range(v.size):
        e = np.zeros(v.size)
        e[j] = h
        fd = (piece.evaluate(v + e).q_controller - piece.evaluate(v - e).q_controller) / (2 * h)
        scale = max(1.0, float(np.abs(fd).max()))
        assert np.abs(fd - S[:, :, j]).max() <= 1e-6 * scale, j


def test_panda_piece_jacobians_match_central_differences(panda_task):
    _check_piece_jacobians(panda_task, np.array([-0.03, 0.01, -0.2]), "auto")


@pytest.mark.parametrize("name", ["kuka_lbr_iiwa_14_r820"])
def test_srs_piece_jacobians_match_central_differences(name):
    """The arm angle's row (ik.srs.arm_angle_rows) on a near-SRS arm (Newton on the real chain)."""
    _check_piece_jacobians(_free_cycle(name), np.array([0.01, -0.02, 0.1]), "auto")


def _branch_brute_force(robot, R, p, label: int) -> float:
    """The least time of the open 3-pose task with every pose on branch ``label``, over every family and q7 [s]:
    a 1-degree grid of q7 per pose, then product grids of 21 values per pose zoomed 10x four times around the best
    sequences (tests/evaluation/test_redundancy_panda.py's brute force, one branch)."""
    lo, hi = robot.urdf_lower[6], robot.urdf_upper[6]
    grid = np.linspace(lo, hi, int(np.ceil(np.rad2deg(hi - lo))) + 1)
    S = []
    for k in range(3):
        u, g, f = _states(robot, R[k], p[k], grid)
        keep = robot.branch_index(u) == label
        S.append((u[keep], g[keep], f[keep]))
    if any(not len(s[0]) for s in S):
        return np.inf
    C1, C2 = _time(S[0][0][:, None], S[1][0][None]), _time(S[1][0][:, None], S[2][0][None])
    through = C1.min(axis=0) + C2.min(axis=1)
    best = np.inf
    for s2 in np.argsort(through)[:6]:
        s1, s3 = int(np.argmin(C1[:, s2])), int(np.argmin(C2[s2]))
        psi = np.array([grid[S[0][1][s1]], grid[S[1][1][s2]], grid[S[2][1][s3]]])
        fam = np.array([S[0][2][s1], S[1][2][s2], S[2][2][s3]])
        h = 0.1
        for _ in range(5):
            trial = np.clip(psi[:, None] + np.linspace(-h, h, 21)[None, :], lo, hi)
            u, ok = solve_panda_at(robot.ik.params, R[:, None], p[:, None], trial, fam[:, None])  # (3, 21, 7)
            ok &= np.all((u >= robot.urdf_lower) & (u <= robot.urdf_upper), axis=-1)
            ok &= robot.branch_index(u) == label
            t = _time(u[0][:, None, None], u[1][None, :, None]) + _time(u[1][None, :, None], u[2][None, None, :])
            t = np.where(ok[0][:, None, None] & ok[1][None, :, None] & ok[2][None, None, :], t, np.inf)
            i, j, k = np.unravel_index(np.argmin(t), t.shape)
            if np.isfinite(t[i, j, k]):
                psi = np.array([trial[0, i], trial[1, j], trial[2, k]])
                best = min(best, float(t[i, j, k]))
            h /= 10.0
    return best


def test_auto_reaches_the_best_grid_cell_of_the_panda(panda_task):
    """``auto`` on the shipped Panda task: not above the best cell of a grid over the base (each cell the evaluator's
    optimum over q7 and families on the fastest branch), and its time is the brute force over q7 at its base."""
    res = rp.optimize(panda_task)
    gx, gr = np.linspace(-0.1, 0.1, 5), np.deg2rad(np.linspace(-30.0, 30.0, 3))
    X = np.zeros((len(gx) ** 2 * len(gr), 6))
    X[:, 0] = np.repeat(gx, len(gx) * len(gr))
    X[:, 1] = np.tile(np.repeat(gx, len(gr)), len(gx))
    X[:, 5] = np.tile(gr, len(gx) ** 2)
    grid = rp.evaluate_many(panda_task, X)
    assert res.optimal.time <= np.min(grid.time) * (1 + 1e-9)
    robot = panda_task.robot
    for x in (X[int(np.argmin(grid.time))], res.optimal.base_vector):
        ev = rp.evaluate(panda_task, pose_from_vector(x))
        R, p = targets_in_base(panda_task, x[None])
        ref = min(_branch_brute_force(robot, R[0], p[0], b) for b in range(len(robot.branch_names)))
        assert ev.time <= ref * (1 + 1e-6)
        assert ev.time >= ref * (1 - 1e-3)  # the brute force is a grid in q7: an upper bound
    # the optimum found before the joint minimax (1.9629402 s at the last stop) is not better
    assert res.optimal.time <= 1.9629402 * (1 + 1e-9)
