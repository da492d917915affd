"""The refined validated estimate, the proof's give-up, and the robust search's minimax polish, against brute force."""

from itertools import product

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.paper import task_path
from robot_placement.parallel import single_blas_thread
from robot_placement.poses import BASE_DOFS, vector_from_pose
from robot_placement.robustness import (
    REFINE_CELLS,
    Program,
    certify_box,
    default_tolerance,
    program_time,
    prove_box,
    tolerance_vector,
)


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """Batched 3x3 products on one BLAS thread (as optimize runs): many threads on a busy machine cost 10x."""
    with single_blas_thread():
        yield


# near the UR5 cycle's robust optimum (branch sn-en-wn): every base of the default box reaches every pose
UR5_ROBUST = (-20.26e-3, 231.11e-3)


def _ur5_program():
    task = rp.load_task(task_path("ur5_cycle"))
    x = vector_from_pose(task.base)
    x[:2] = UR5_ROBUST
    return task, x, Program(task, Evaluator(task).evaluate(x, branch="sn-en-wn"))


def _dense(x, delta, levels=5, n_random=1000, seed=0):
    """The levels^k grid of the box plus random points (k: the DOFs it spans), shape (M, 6)."""
    dofs = np.nonzero(delta > 0)[0]
    U = np.array(list(product(np.linspace(-1.0, 1.0, levels), repeat=dofs.size)))
    U = np.vstack([U, np.random.default_rng(seed).uniform(-1.0, 1.0, (n_random, dofs.size))])
    X = np.tile(x, (len(U), 1))
    X[:, dofs] += U * delta[dofs]
    return X


def test_halving_partitions_the_cell():
    """_halve along 3 sides: 8 children inside the parent, of equal volume summing to it, no two overlapping."""
    from robot_placement.robustness import _halve

    delta = np.array([5e-3, 5e-3, 5e-3, 0.01, 0.01, 0.01])
    c = np.array([[0.1, 0.2, 0.3, 0.0, 0.1, -0.1]])
    h = delta[None] * np.array([[1.0, 0.5, 1.0, 1.0, 0.25, 1.0]])
    C, H = _halve(c, h, delta, ways=3)
    assert C.shape == (8, 6)
    assert np.all(C - H >= c - h - 1e-15) and np.all(C + H <= c + h + 1e-15)
    assert np.isclose(np.prod(2 * H, axis=1).sum(), np.prod(2 * h))
    # the widest relative sides (x, z, w) were halved; y and p kept
    assert np.allclose(H[:, [0, 2, 3]], h[:, [0, 2, 3]] / 2) and np.allclose(H[:, [1, 4]], h[:, [1, 4]])
    # every random point of the parent lies in exactly one child (up to the shared faces)
    P = c + np.random.default_rng(0).uniform(-1, 1, (500, 6)) * h
    inside = np.all(np.abs(P[:, None] - C[None]) <= H[None] * (1 + 1e-12), axis=-1)
    assert np.all(inside.sum(axis=1) == 1)


def test_refined_estimate_is_tighter_and_never_below_a_dense_sample():
    """UR5 at +-5 mm / +-0.5 deg (6 DOFs): the 4^6 grid plus 1000 random points never exceeds the refined bound,
    which is at most the unrefined one and within 0.1 % of the dense sample's maximum (4^6: the grid's corners are
    the box's, where the maximum lies)."""
    task, x, prog = _ur5_program()
    delta = default_tolerance(False)
    plain = certify_box(prog, x, delta, prove=False, refine_cells=0)
    refined = certify_box(prog, x, delta, prove=False, refine_cells=REFINE_CELLS)
    t = program_time(prog, prog.at(_dense(x, delta, levels=4), jacobians=False))
    assert np.all(np.isfinite(t))
    assert refined.feasible and refined.worst_time >= t.max()
    assert refined.worst_time <= plain.worst_time and refined.cells > plain.cells
    assert refined.worst_time <= t.max() * 1.001
    assert plain.worst_time > t.max() * 1.001  # the unrefined bound is the looser (the refinement is needed)


def test_interval_proof_gives_up_at_once_on_a_wide_6_axis_box_and_taylor_models_prove_it():
    """UR5 at the default box: the interval kinematics alone (``affine=False``) gives up at once (beta^6 exceeds the
    budget: no cell split), and at +-0.2 mm / +-0.02 deg it closes, never below the 3^6 grid plus random points;
    the Taylor models of the closed form prove the default box, and the report says proven."""
    from robot_placement.robustness import robustness

    task, x, prog = _ur5_program()
    delta = default_tolerance(False)
    pb = prove_box(prog, x, delta, affine=False)
    assert not pb.proven and pb.cells == 1
    small = tolerance_vector([0.2] * 3, [0.02] * 3, False)
    pb = prove_box(prog, x, small, affine=False)
    assert pb.proven
    t = program_time(prog, prog.at(_dense(x, small, levels=3), jacobians=False))
    assert pb.worst_time >= t.max() and pb.worst_time <= t.max() * 1.005
    t = program_time(prog, prog.at(_dense(x, delta, levels=3), jacobians=False))
    pb = prove_box(prog, x, delta)
    assert pb.proven and pb.worst_time >= t.max()
    ev = Evaluator(task).evaluate(x, branch="sn-en-wn")
    rb = robustness(task, ev, delta)
    assert rb.certificate.proven and rb.to_dict()["proven"] is True
    assert rb.worst_time >= t.max()
    assert "proven" in rb.text().split("\n")[0] and "validated estimate" not in rb.text()


def test_regularity_excess_bounds_the_sampled_jacobian_deviation():
    """beta = || |J(c)^-1| J_rad || of the a priori joint box is at least || J(c)^-1 (J(u) - J(c)) || at joints
    sampled in that box (the interval forward kinematics encloses the chain's own Jacobians)."""
    from robot_placement.validated import GROWTH, regularity_excess

    task, x, prog = _ur5_program()
    robot = task.robot
    h = default_tolerance(False) * 0.1
    P = prog.at(x[None])
    du = np.einsum("ab,mnbk->mnak", robot.C_inv, P.S)
    beta = regularity_excess(robot, P.q, du, x[None], h[None])[0]
    rng = np.random.default_rng(2)
    for n in range(len(task.poses)):
        u = P.q[0, n]
        rho = GROWTH * np.abs(du[0, n]) @ h + 1e-12 * (1 + np.abs(u))
        Jc = robot.chain.jacobians(robot.chain.frames(u[None]))[0]
        Y = np.linalg.inv(Jc)
        U = u + rng.uniform(-1, 1, (200, u.size)) * rho
        J = robot.chain.jacobians(robot.chain.frames(U))
        dev = np.abs(Y[None] @ (J - Jc[None])).sum(axis=-1).max(axis=-1)
        assert np.all(dev <= beta[n] * (1 + 1e-9))


def test_minimax_polish_is_a_local_minimum_of_the_box_points_maximum():
    """UR5 cycle from its nominal optimum: the polish lowers the largest time over the 65 box points (program held),
    and no centre of a 7 x 7 grid of +-1 tolerance around its answer is lower (brute force)."""
    from robot_placement.optimize.problem import Problem
    from robot_placement.optimize.robust import _minimax_polish, box_points

    task = rp.load_task(task_path("ur5_cycle"))
    delta = default_tolerance(False)
    ev = Evaluator(task)
    x0 = vector_from_pose(task.base)
    x0[:2] = (-0.025, 0.226)
    ev0 = ev.evaluate(x0, branch="sn-en-wn")
    prob = Problem(task, x0, None)
    scale = np.array([delta[BASE_DOFS.index(d)] for d in task.free])
    prog = Program(task, ev0)
    V = box_points(delta)
    assert V.shape == (65, 6) and np.allclose(np.abs(V[1:]), delta) and len({tuple(v) for v in V}) == 65

    def worst(z):
        return float(program_time(prog, prog.at(prob.full(z) + V, jacobians=False)).max())

    z, _ = _minimax_polish(prob, ev0, x0[:2], delta, scale)
    assert worst(z) < worst(x0[:2])
    grid = [z + np.array(o) * scale for o in product(np.linspace(-1, 1, 7), repeat=2)]
    assert min(worst(g) for g in grid) >= worst(z) * (1 - 1e-5)
