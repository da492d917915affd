"""--robust's polish (the sequential LP over the box points) and the answer's refinement, against brute force."""

from itertools import product

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.optimize.box_minimax import _step, box_minimax
from robot_placement.optimize.problem import Problem
from robot_placement.optimize.robust import box_points
from robot_placement.paper import task_path
from robot_placement.parallel import single_blas_thread
from robot_placement.poses import BASE_DOFS, DEG, vector_from_pose
from robot_placement.robustness import Program, certify_box, default_tolerance, program_time

# near the UR10 ceiling task's robust optimum (x, y [m], r [rad]); branch sp-ep-wp
UR10_NEAR = (0.0, 0.385, 21.5 * DEG)


@pytest.fixture(autouse=True)
def _one_blas_thread():
    with single_blas_thread():
        yield


@pytest.fixture(scope="module")
def ur10():
    task = rp.load_task(task_path("ur10_ceiling"))
    x0 = vector_from_pose(task.base)
    x0[[0, 1, 5]] = UR10_NEAR
    ev0 = Evaluator(task).evaluate(x0, branch="sp-ep-wp")
    delta = default_tolerance(False)
    scale = np.array([delta[BASE_DOFS.index(d)] for d in task.free])
    return task, Problem(task, x0, None), ev0, delta, scale


def _dense(x, delta, levels, n_random, seed=0):
    """The levels^6 grid of the box plus random points, shape (M, 6)."""
    U = np.array(list(product(np.linspace(-1.0, 1.0, levels), repeat=6)))
    U = np.vstack([U, np.random.default_rng(seed).uniform(-1.0, 1.0, (n_random, 6))])
    return x + U * delta


def test_lp_step_is_the_least_of_the_linear_model_over_the_trust_region():
    """The LP's prediction is the least, over the trust region, of max_v sum_j max_i (t + g . dy) (every row, none
    dropped), evaluated by brute force on a 41^2 grid plus the LP's own step; and the model at its step equals it."""
    rng = np.random.default_rng(3)
    nV, nm, nv, nz = 9, 3, 4, 2
    t = rng.uniform(0.1, 1.0, (nV, nm, nv))
    t[:, :, 0] += 0.6  # one joint usually limits, others close: rows both dropped and kept
    g = rng.normal(0.0, 0.05, (nV, nm, nv, nz))
    overhead = 0.2
    dlo, dhi = np.array([-1.0, -0.5]), np.array([0.7, 1.0])

    def model(dy):
        return float(((t + g @ dy).max(axis=-1).sum(axis=1) + overhead).max())

    dy, value = _step(t, g, overhead, dlo, dhi)
    assert np.all(dy >= dlo - 1e-12) and np.all(dy <= dhi + 1e-12)
    assert value == pytest.approx(model(dy), abs=1e-9)
    grid = [np.array(p) for p in product(np.linspace(dlo[0], dhi[0], 41), np.linspace(dlo[1], dhi[1], 41))]
    assert min(model(p) for p in grid) >= value - 1e-9
    assert value <= model(np.zeros(nz)) + 1e-12


def test_polish_is_a_local_minimum_of_the_box_points_maximum_with_three_dofs(ur10):
    """UR10 ceiling (x, y, yaw free): the polish lowers the largest time over the 65 box points (program held), and no
    centre of a 5^3 grid of +-1 tolerance around its answer is lower (brute force)."""
    task, prob, ev0, delta, scale = ur10
    prog = Program(task, ev0)
    V = box_points(delta)

    def worst(z):
        return float(program_time(prog, prog.at(prob.full(z) + V, jacobians=False)).max())

    z0 = np.asarray(ev0.base_vector)[prob.free]
    out = box_minimax(prob, ev0, z0, V, scale, 60)
    assert out.z is not None and out.value == pytest.approx(worst(out.z), rel=1e-12)
    assert out.value < worst(z0) * (1 - 1e-3)
    grid = [out.z + np.array(o) * scale for o in product(np.linspace(-1, 1, 5), repeat=3)]
    assert min(worst(c) for c in grid) >= out.value * (1 - 1e-6)


def test_polish_of_an_unusable_box_says_so():
    """A start whose box leaves the reach (the planar paper task's nominal optimum, 0.005 mm from the edge of reach
    of pose 1) returns no centre, the box points' status decided before any step."""
    task = rp.load_task(task_path("planar2_paper"))
    x0 = vector_from_pose(task.base)
    x0[:2] = (0.18056, -0.06666)
    ev0 = Evaluator(task).evaluate(x0)
    delta = default_tolerance(True)
    prob = Problem(task, x0, None)
    scale = np.array([delta[BASE_DOFS.index(d)] for d in task.free])
    out = box_minimax(prob, ev0, x0[prob.free], box_points(delta), scale, 10)
    assert out.z is None and out.value == np.inf and out.iterations == 0


def test_halving_by_spread_partitions_the_cell_along_the_largest_shares():
    """_halve_by along 3 sides: 8 children partitioning the parent, cut where the shares are largest (a side whose
    share stays largest after halving is cut twice)."""
    from robot_placement.robustness import _halve_by

    c = np.array([[0.1, 0.2, 0.3, 0.0, 0.1, -0.1]])
    h = np.array([[5e-3, 5e-3, 5e-3, 0.01, 0.01, 0.01]])
    spread = np.array([[0.0, 8.0, 1.0, 3.0, 0.5, 0.0]])  # y, then y again (4 > 3), then w
    C, H = _halve_by(c, h, spread, 3)
    assert C.shape == (8, 6)
    assert np.allclose(H[:, 1], h[0, 1] / 4) and np.allclose(H[:, 3], h[0, 3] / 2)
    assert np.allclose(H[:, [0, 2, 4, 5]], h[:, [0, 2, 4, 5]])
    assert np.isclose(np.prod(2 * H, axis=1).sum(), np.prod(2 * h))
    P = c + np.random.default_rng(0).uniform(-1, 1, (500, 6)) * h
    inside = np.all(np.abs(P[:, None] - C[None]) <= H[None] * (1 + 1e-12), axis=-1)
    assert np.all(inside.sum(axis=1) == 1)


def test_final_refinement_is_tighter_and_never_below_a_dense_sample(ur10):
    """At the polished UR10 centre: the answer's refinement (along the remainder's shares, to 2e-5) is never below
    the 5^6 grid plus 2000 random points, at most the 16-cell refinement's bound, and within 0.01 % of the sample."""
    from robot_placement.optimize.robust import final_refinement

    task, prob, ev0, delta, scale = ur10
    prog = Program(task, ev0)
    out = box_minimax(prob, ev0, np.asarray(ev0.base_vector)[prob.free], box_points(delta), scale, 60)
    x = prob.full(out.z)
    t = program_time(prog, prog.at(_dense(x, delta, 5, 2000), jacobians=False))
    assert np.all(np.isfinite(t))
    coarse = certify_box(prog, x, delta, prove=False, refine_cells=16)
    fine = certify_box(prog, x, delta, prove=False, **final_refinement(delta))
    assert fine.feasible and fine.worst_time >= t.max()
    assert fine.worst_time <= coarse.worst_time
    assert fine.worst_time <= t.max() * 1.0001


def test_robust_ur10_is_below_the_issues_sobol_figure_and_never_below_brute_force():
    """optimize --robust on the UR10 ceiling task: the certified worst case is below the issue's best of 512 Sobol
    candidates scored by their worst of 65 box points (6.3124 s) and below the nominal optimum's, never below the
    3^6 grid plus 500 random points of its box, and the nominal time stays within 1.5 % of the nominal optimum's."""
    task = rp.load_task(task_path("ur10_ceiling"))
    nominal = rp.optimize(task)
    robust = rp.optimize(task, robust=True)
    rb = robust.robustness
    assert rb.feasible and rb.worst_time < 6.3124 and rb.worst_time < nominal.robustness.worst_time
    assert robust.optimal.time <= nominal.optimal.time * 1.015
    prog = Program(task, robust.optimal)
    t = program_time(prog, prog.at(_dense(rb.base, rb.tolerance, 3, 500), jacobians=False))
    assert rb.worst_time >= t.max()


def test_shared_samples_give_the_same_cell_bounds(ur10):
    """cell_bounds(shared=True) over the 8 children of a 3-way split (about half their samples shared) equals the
    plain evaluation of every sample: the same bounds, statuses, samples and remainder shares."""
    from robot_placement.robustness import _halve_by, cell_bounds

    task, prob, ev0, delta, scale = ur10
    prog = Program(task, ev0)
    dofs = np.arange(6)
    spread = np.array([[1.0, 4.0, 0.5, 3.0, 2.0, 0.1]])
    C, H = _halve_by(prob.full(np.asarray(ev0.base_vector)[prob.free])[None], delta[None], spread, 3)
    plain = cell_bounds(prog, C, H, dofs, vertices=True)
    shared = cell_bounds(prog, C, H, dofs, vertices=True, shared=True)
    assert np.array_equal(plain.status, shared.status) and np.all(plain.status == 0)
    for f in ("worst", "sampled", "margin", "spread"):
        assert np.allclose(getattr(shared, f), getattr(plain, f), rtol=1e-12, atol=1e-15), f
