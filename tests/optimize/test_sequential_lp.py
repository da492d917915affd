"""Minimax for many moves (robot_placement.optimize.sequential_lp) against independent references.

* the batched eq. 12 against the per-pose :func:`joint_sensitivity` (Pinocchio's Jacobians);
* the batched piece against :class:`Continuation` (the per-pose continuation);
* every group's :class:`SparseRows` against its dense rows (whose Jacobians test_constraints.py checks
  against finite differences);
* the reduced trust-region programme (rows dropped, moves substituted) against the full dense one;
* the optimum of 100-pose tasks: no descent direction in finite differences of the evaluated time,
  and no cell of a fine grid of the base around it faster by more than 0.1 %; on a task whose box has one
  basin, at most the best cell of a dense grid of the whole box x 1.001.
"""

import itertools

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog

import robot_placement as rp
from robot_placement.evaluation import Evaluator, targets_in_base
from robot_placement.optimize import GUARD
from robot_placement.optimize.constraints import Layout, groups_of, sparse_of, stack_sparse
from robot_placement.optimize.local import SPARSE_MOVES
from robot_placement.optimize.pieces import TIME_UNIT, Continuation
from robot_placement.optimize.problem import Problem
from robot_placement.optimize.sequential_lp import (
    BatchedContinuation,
    joint_sensitivities,
    trust_region_step,
)
from robot_placement.paper import task_path
from robot_placement.poses import BASE_DOFS, vector_from_pose
from robot_placement.sensitivity import joint_sensitivity, manipulability_index

from .scale_tasks import scale_task


@pytest.fixture(scope="module")
def s800_100():
    return scale_task("s800", 100, False, "single")


@pytest.fixture(scope="module")
def ur10_100_cycle():
    return scale_task("ur10", 100, True, "single")


def _optimize(task, method, **kwargs):
    """:func:`rp.optimize` with the robustness over a zero box (the optimizer is tested here, not the certificate
    of its optimum, whose cells cost seconds at 100 poses)."""
    return rp.optimize(task, method, tolerance=np.zeros(6), **kwargs)


def _problem(task):
    return Problem(task, vector_from_pose(task.base), None)


@pytest.mark.parametrize("name", ["s800", "ur10"])
def test_batched_sensitivity_matches_per_pose(name):
    task = scale_task(name, 12, False, "mixed", seed=3)
    x = vector_from_pose(task.base) + np.array([0.03, -0.02, 0.01, 0.0, 0.0, 0.05])
    ev = Evaluator(task).evaluate(x)
    R, p = targets_in_base(task, x[None])
    S, w = joint_sensitivities(task.robot, ev.q, p[0], x)
    for k in range(len(task.poses)):
        ref = joint_sensitivity(task.robot, ev.q[k], pin.SE3(R[0, k], p[0, k]), x)
        assert np.max(np.abs(S[k] - ref)) <= 1e-10 * np.max(np.abs(ref))
        assert w[k] == pytest.approx(manipulability_index(task.robot, ev.q[k]), rel=1e-10)


def test_batched_piece_matches_the_per_pose_piece(s800_100):
    prob = _problem(s800_100)
    ref = prob.evaluate(prob.x0[prob.free], s800_100.branch, gradient=True)
    z = prob.x0[prob.free] + np.array([0.02, -0.03, 0.01])
    a, b = BatchedContinuation(prob, ref).evaluate(z), Continuation(prob, ref).evaluate(z)
    assert np.array_equal(a.q, b.q)
    assert a.time == pytest.approx(b.time, rel=1e-14)
    assert np.max(np.abs(a.joint_jacobians - b.joint_jacobians)) <= 1e-10 * np.max(np.abs(b.joint_jacobians))


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle"])
def test_sparse_rows_are_the_dense_rows(name):
    task = rp.load_task(task_path(name))
    prob = _problem(task)
    ev = prob.evaluate(prob.x0[prob.free], "auto", gradient=True)
    starts, ends = (np.array(v) for v in zip(*task.moves, strict=True))
    layout = Layout(prob.free, starts, ends, len(task.poses))
    s = np.linspace(0.3, 0.6, layout.n_moves)
    for g in groups_of(layout, task.robot, task.time_model.normalized(), TIME_UNIT * 2.0, 0.5 * prob.guard):
        dense, sparse = g.rows(ev, s), g.sparse_rows(ev, s)
        back = sparse.dense(layout.n_moves)
        assert np.array_equal(back.c, dense.c) and np.array_equal(back.J, dense.J)
        again = sparse_of(dense, layout.k).dense(layout.n_moves)
        assert np.array_equal(again.J, dense.J)


def test_reduced_programme_matches_the_full_programme(s800_100):
    """Dropping the rows that cannot bind and substituting the one-row moves changes nothing."""
    task = s800_100
    prob = _problem(task)
    ev = prob.evaluate(prob.x0[prob.free], task.branch, gradient=True)
    starts, ends = (np.array(v) for v in zip(*task.moves, strict=True))
    layout = Layout(prob.free, starts, ends, len(task.poses))
    unit_model = task.time_model.normalized()
    dq = np.abs(ev.q_controller[ends] - ev.q_controller[starts])
    theta = np.max(unit_model.joint_times(dq), axis=1)
    theta_u = TIME_UNIT * float(np.sum(theta))
    s = theta / theta_u * (1 + 1e-9) + 1e-9
    time_g, *limits = groups_of(layout, task.robot, unit_model, theta_u, prob.guard)[:3]
    time_rows = time_g.sparse_rows(ev, s)
    plain = stack_sparse(limits, ev, s, layout.k)
    k, nm = layout.k, layout.n_moves
    for delta in (0.3, 0.01, 1e-5):
        dlo, dhi = np.full(k, -delta * 0.2), np.full(k, delta * 0.2)
        step = trust_region_step(time_rows, plain, s, dlo, dhi)
        T = time_rows.dense(nm)
        P = plain.dense(nm)
        J = np.concatenate([T.J, P.J])
        c = np.concatenate([T.c, P.c])

        def programme(lo, hi, J=J, c=c):
            bounds = zip(np.concatenate([lo, -s]), np.concatenate([hi, np.full(nm, np.inf)]), strict=True)
            lp = linprog(np.r_[np.zeros(k), np.ones(nm)], A_ub=-J, b_ub=np.maximum(c, 0.0), bounds=list(bounds))
            assert lp.status == 0
            return lp.fun

        reference = programme(np.zeros(k), np.zeros(k)) - programme(dlo, dhi)  # the full programme's decrease
        assert step.decrease == pytest.approx(reference, rel=1e-6, abs=1e-12 * np.sum(s))
        assert step.rows < T.c.size + P.c.size  # rows were dropped


def _guarded_time(evaluator, x):
    """The evaluated time at x, or None where a pose is unreachable or below minimax's guard (not a point of its
    problem: 1e-2 of the arm's reference manipulability, :data:`robot_placement.optimize.GUARD`)."""
    task = evaluator.task
    try:
        ev = evaluator.evaluate(x)
    except rp.UnreachableError:
        return None
    guard = GUARD * task.robot.reference_manipulability
    return ev.time if min(manipulability_index(task.robot, u) for u in ev.q) >= guard * (1 - 1e-6) else None


def _least_manipulability(task, x):
    ev = Evaluator(task).evaluate(x)
    return min(manipulability_index(task.robot, u) for u in ev.q) / task.robot.reference_manipulability


def _check_no_descent(task, result, rel_step=1e-4):
    """No direction of the cube's 26 that stays in minimax's problem (the bounds, the guard) lowers the
    evaluated time by more than 1e-9 of it.

    Finite differences of the true time (the evaluator's selection) at steps of ``rel_step`` of each DOF's
    span: a first-order descent of slope g would lower the time by g h, the curvature moves it by O(h^2).
    Returns the number of directions checked.
    """
    x = result.optimal.base_vector
    free = [BASE_DOFS.index(d) for d in task.free]
    span = np.array([task.bounds[d][1] - task.bounds[d][0] for d in task.free])
    lo = np.array([task.bounds[d][0] for d in task.free])
    hi = np.array([task.bounds[d][1] for d in task.free])
    t = result.optimal.time
    checked = 0
    evaluator = Evaluator(task)
    for d in itertools.product((-1, 0, 1), repeat=len(free)):
        if not any(d):
            continue
        z = x[free] + rel_step * span * np.array(d)
        if np.any(z < lo - 1e-15) or np.any(z > hi + 1e-15):
            continue
        xx = x.copy()
        xx[free] = z
        t_d = _guarded_time(evaluator, xx)
        if t_d is not None:
            checked += 1
            assert t_d >= t * (1 - 1e-9), f"descent along {d}"
    return checked


def _local_grid(task, result, n=5, rel=0.02):
    """The best cell of an n^k grid of half-width ``rel`` of each span around the optimum, inside the bounds."""
    x = result.optimal.base_vector
    free = [BASE_DOFS.index(d) for d in task.free]
    axes = []
    for i, dof in zip(free, task.free, strict=True):
        a, b = task.bounds[dof]
        h = rel * (b - a)
        axes.append(np.linspace(max(a, x[i] - h), min(b, x[i] + h), n))
    X = np.tile(x, (n ** len(free), 1))
    X[:, free] = np.array(list(itertools.product(*axes)))
    return float(np.min(Evaluator(task).evaluate_many(X).time))


@pytest.mark.parametrize("which", ["s800_100", "ur10_100_cycle"])
def test_minimax_on_100_poses_is_stationary(which, request):
    task = request.getfixturevalue(which)
    assert len(task.moves) >= SPARSE_MOVES  # the sequential LP runs
    result = _optimize(task, "minimax")
    assert result.optimal.time < result.initial.time
    assert "converged" in result.message
    assert _check_no_descent(task, result) >= 6


def test_minimax_on_100_poses_reaches_the_best_cell_of_a_dense_grid(ur10_100_cycle):
    """The UR10 cycle's box has one basin and its optimum keeps clear of the guard: the local optimum is at most
    the best cell of a dense grid of the whole box, and of a fine grid around it, x 1.001."""
    task = ur10_100_cycle
    result = _optimize(task, "minimax")
    assert _least_manipulability(task, result.optimal.base_vector) > 1.5 * GUARD  # the grids' cells are its problem's
    free = [BASE_DOFS.index(d) for d in task.free]
    axes = [np.linspace(*task.bounds[d], 5) for d in task.free]
    X = np.tile(vector_from_pose(task.base), (5 ** len(free), 1))
    X[:, free] = np.array(list(itertools.product(*axes)))
    best = float(np.min(Evaluator(task).evaluate_many(X).time))
    assert result.optimal.time <= best * 1.001
    assert result.optimal.time <= _local_grid(task, result) * 1.001


def test_minimax_on_100_poses_mixed_is_stationary():
    task = scale_task("s800", 100, False, "mixed")
    result = _optimize(task, "minimax")
    assert result.optimal.time < result.initial.time
    assert _check_no_descent(task, result) >= 6


def _dense_grid_best(task, n=5):
    free = [BASE_DOFS.index(d) for d in task.free]
    X = np.tile(vector_from_pose(task.base), (n ** len(free), 1))
    X[:, free] = np.array(list(itertools.product(*[np.linspace(*task.bounds[d], n) for d in task.free])))
    return float(np.min(Evaluator(task).evaluate_many(X).time))


def test_global_on_100_poses_reaches_the_best_cell_of_a_dense_grid(s800_100):
    """The S-800 box has two basins (minimax from the reference ends in the slower one); global's seeds find the
    other, and its sequential-LP polishes end at most at the best cell of a dense grid of the whole box x 1.001."""
    best = _dense_grid_best(s800_100)
    local = _optimize(s800_100, "minimax").optimal.time
    assert local > best * 1.001  # the task tells a local method from a global one
    assert _optimize(s800_100, "global", n_seeds=32).optimal.time <= best * 1.001
