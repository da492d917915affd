"""Minimax on smooth pieces: global against a dense grid on a FANUC M-10iA, and minimax's stopping point.

The M-10iA is ROS-Industrial's (tests/data/vendor/fanuc_m10ia.urdf, mesh-free), with the J2/J3
interaction of a FANUC controller (docs/robots.md). References are independent of the optimizer:
a dense grid evaluated by ``evaluate_many`` (a brute force), central finite differences, and
random probing around the optimum.
"""

import warnings
from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation import Evaluator
from robot_placement.optimize import GUARD, optimize
from robot_placement.optimize.pieces import Continuation
from robot_placement.optimize.problem import Problem
from robot_placement.paper import task_path
from robot_placement.poses import BASE_DOFS, vector_from_pose
from robot_placement.sensitivity import manipulability_index

from ..conftest import central_differences

URDF = Path(__file__).resolve().parents[1] / "data" / "vendor" / "fanuc_m10ia.urdf"
# joint configurations [deg] whose tool0 poses make the cycles; on the first, an IK branch that reaches
# every pose only in a 40 mm corner of the box holds the optimum (no Sobol seed falls there)
CYCLES = {
    "corner": [[-130.2, 61.0, -52.0, -46.7, -13.9, 167.8], [18.7, -8.9, -31.0, 116.4, -54.8, -135.2],
               [-63.5, 30.3, 6.5, 92.9, 12.1, -76.2]],
    "wide": [[86.1, -11.3, 45.2, -132.4, -32.8, -125.9], [-14.9, 55.6, -32.3, -134.4, -19.1, -108.5],
             [-122.8, 29.6, -24.2, 51.6, -60.1, 159.2]],
}  # fmt: skip


@pytest.fixture(scope="module")
def m10ia():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its meshes are not shipped
        return rp.load_robot(URDF, controller={"j2_j3_interaction": True})


def m10ia_task(robot, name: str) -> rp.Task:
    poses = tuple(robot.tip_pose(np.deg2rad(c)) for c in CYCLES[name])
    return rp.Task(
        robot=robot,
        poses=poses,
        time_model=rp.PaperTimeModel(np.deg2rad([120, 120, 150, 200, 200, 250])),
        cycle=True,
        free=("x", "y", "r"),
        bounds={"x": (-0.3, 0.3), "y": (-0.3, 0.3), "r": (-np.pi / 2, np.pi / 2)},
    )


def grid_best(task: rp.Task) -> float:
    """The least time of a 20 mm x 20 mm x 30 deg grid over the bounds, every branch (evaluate_many).

    (A 10 mm x 5 deg grid, 137,641 bases, takes about 70 s here; global was below its best too.)
    """
    xs = np.linspace(-0.3, 0.3, 31)
    rs = np.deg2rad(np.arange(-90, 91, 30))
    X, Y, R = np.meshgrid(xs, xs, rs, indexing="ij")
    bases = np.zeros((X.size, 6))
    bases[:, 0], bases[:, 1], bases[:, 5] = X.ravel(), Y.ravel(), R.ravel()
    return float(np.min(rp.evaluate_many(task, bases, branch="auto").time))


@pytest.mark.parametrize("name", list(CYCLES))
def test_m10ia_global_reaches_the_best_cell_of_a_dense_grid(m10ia, name):
    task = m10ia_task(m10ia, name)
    r = optimize(task, "global")
    best = grid_best(task)
    assert np.isfinite(best)
    assert r.optimal.time <= best * (1 + 0.002)
    again = Evaluator(task).evaluate(r.optimal.base_vector, branch=r.branch)  # a fresh evaluation
    assert again.time == pytest.approx(r.optimal.time, rel=1e-12)


def largest_decrease_nearby(task: rp.Task, r, steps=(1e-5, 1e-4, 1e-3), directions: int = 60) -> float:
    """The largest relative decrease of the time on r's branch over random steps (fractions of the bounds).

    Points where a pose falls below minimax's guard (1e-2 of the arm's reference manipulability, a
    constraint of the problem it solves) are skipped.
    """
    ev = Evaluator(task)
    free = [BASE_DOFS.index(d) for d in task.free]
    lo = np.array([task.bounds[d][0] for d in task.free])
    hi = np.array([task.bounds[d][1] for d in task.free])
    guard = GUARD * task.robot.reference_manipulability
    x = r.optimal.base_vector
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(directions):
        d = rng.normal(size=len(free))
        d /= np.linalg.norm(d)
        for h in steps:
            y = x.copy()
            y[free] = np.clip(x[free] + h * d * (hi - lo), lo, hi)
            try:
                e = ev.evaluate(y, branch=r.branch)
            except rp.UnreachableError:
                continue
            if min(manipulability_index(task.robot, u) for u in e.q) >= guard:
                worst = max(worst, (r.optimal.time - e.time) / r.optimal.time)
    return worst


@pytest.mark.parametrize("name", ["corner", "wide", "ur5_cycle", "abb_irb2400_floor"])
def test_minimax_ends_where_its_piece_has_no_descent(m10ia, name):
    """minimax ends at a stationary point of its piece (no decrease on random steps around it).

    "wide" from the origin: 6.4976 -> 5.4750 s in 162 iterations, a local optimum of another basin than the global
    5.3454 s (it used to spend its 200 iterations, SLSQP restarted after each descent step wandering over the box,
    and return 5.5842 s, an earlier iterate with a descent direction)."""
    task = m10ia_task(m10ia, name) if name in CYCLES else rp.load_task(task_path(name))
    r = optimize(task, "minimax")
    assert r.optimal.time <= r.initial.time
    assert largest_decrease_nearby(task, r) <= 1e-9


def test_a_piece_is_the_exact_time_and_gradient_of_its_selection(m10ia):
    task = m10ia_task(m10ia, "corner")
    x0 = vector_from_pose(task.base)
    prob = Problem(task, x0, None)
    z = np.array([0.29, 0.28, -0.2])
    ev = prob.evaluate(z, "auto", gradient=True)
    piece = Continuation(prob, ev)
    at = piece.evaluate(z)
    assert at.time == pytest.approx(ev.time, rel=1e-12)  # the evaluator's own selection, continued
    np.testing.assert_allclose(at.joint_jacobians, ev.joint_jacobians, rtol=1e-9, atol=1e-12)
    fd = central_differences(lambda zz: piece.evaluate(zz).q_controller, z, 1e-6)  # (n * nv, k)
    for i, dof in enumerate(prob.free):
        np.testing.assert_allclose(at.joint_jacobians[:, :, dof].ravel(), fd[:, i], rtol=1e-6, atol=1e-6)
