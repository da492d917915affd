"""The cell's checks against coal called directly, closed-form capsule distances, and the self pairs."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from robot_placement.collision import CAPSULE_RADIUS_OF_REACH, cell_of
from robot_placement.poses import pose_from_vector
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec

S800 = {
    "robot": "s800",
    "poses": [{"xyz": [1040, 0, 634], "wpr": [160, -90, 19]}, {"xyz": [1616, 0, 789], "wpr": [160, -90, 19]}],
}


@pytest.fixture(scope="module")
def oven():
    return task_from_dict(cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json", {"clearance_mm": 5}))


def _direct(task, x_b, u) -> bool:
    """Coal called pair by pair, placements by Pinocchio's own FK of the robot model (no free flyer, no pool)."""
    cell = cell_of(task)
    robot = task.robot
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, u)
    T_b = pose_from_vector(x_b)
    n_obs = len(task.obstacles)
    req = coal.CollisionRequest()
    req.security_margin = task.collision.clearance
    for a, b in cell.pairs:
        link = cell.geom.geometryObjects[b]
        j = link.parentJoint - 1  # the free flyer is joint 1 of the cell model
        T_link = T_b * data.oMi[j] * link.placement
        obs = task.obstacles[a] if a < n_obs else None
        res = coal.CollisionResult()
        if coal.collide(cell.geom.geometryObjects[a].geometry, obs.placement, link.geometry, T_link, req, res):
            return True
    return False


def test_pose_checks_equal_coal_called_directly(oven):
    rng = np.random.default_rng(3)
    K = 300
    X = np.zeros((K, 6))
    X[:, :3] = rng.uniform([-1.8, 0.0, -0.5], [-0.4, 1.4, 0.9], (K, 3))  # around the boxes' stack
    X[:, 5] = rng.uniform(-np.pi, np.pi, K)
    U = rng.uniform(-np.pi, np.pi, (K, 6))
    got = cell_of(oven).collides(X, U)
    want = np.array([_direct(oven, X[k], U[k]) for k in range(K)])
    assert 10 < want.sum() < K - 10  # both kinds are tested
    np.testing.assert_array_equal(got, want)


def test_s800_capsules_and_their_closed_form_distance():
    spec = {**S800, "obstacles": [{"name": "ball", "sphere": {"radius": 100, "xyz": [0, 0, 3000]}}]}
    task = task_from_dict(spec)
    cell = cell_of(task)
    assert "capsules of radius" in cell.note and "\n" not in cell.note
    r_cap = CAPSULE_RADIUS_OF_REACH * task.robot.chain.reach
    u = np.zeros(task.robot.nv)
    c = cell.clearance(np.zeros(6), u)
    # closed form: the least distance of the ball's centre to each capsule's segment, minus both radii
    f = task.robot.chain.frames(u)
    pts = list(f.p) + [f.tip_p]
    centre = np.array([0.0, 0.0, 3.0])

    def seg(a, b):
        d = b - a
        s = 0.0 if d @ d < 1e-18 else np.clip((centre - a) @ d / (d @ d), 0, 1)
        return np.linalg.norm(a + s * d - centre)

    want = min(seg(pts[j], pts[j + 1]) for j in range(len(pts) - 1)) - r_cap - 0.1
    assert c.distance == pytest.approx(want, abs=1e-6 * task.robot.chain.reach)
    assert c.pair[1] == "ball"


def test_clearance_is_a_collision_below_it():
    far = {**S800, "obstacles": [{"name": "ball", "sphere": {"radius": 100, "xyz": [0, 0, 3000]}}]}
    d = cell_of(task_from_dict(far)).clearance(np.zeros(6), np.zeros(6)).distance
    for margin, hit in ((d * 1000 - 1, False), (d * 1000 + 1, True)):
        task = task_from_dict({**far, "collision": {"clearance_mm": max(margin, 0)}})
        assert cell_of(task).collides(np.zeros(6), np.zeros((1, 6)))[0] == hit


def test_self_pairs_leave_out_adjacent_links_and_contacts_at_home(oven):
    spec = cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json", {"self": True})
    task = task_from_dict(spec)
    cell = cell_of(task)
    n_obs = len(task.obstacles)
    self_pairs = [(a, b) for a, b in cell.pairs if a >= n_obs]
    assert self_pairs
    for a, b in self_pairs:
        assert abs(cell.joint_of[a] - cell.joint_of[b]) > 1
    home = np.zeros((1, 6))
    assert not cell.collides(np.zeros(6), home)[0]
    # the forearm folded back onto the upper arm: a self collision
    folded = np.array([[0.0, -math.pi / 2, 3.0, 0.0, 0.0, 0.0]])
    assert cell.collides(np.array([0, 0, 5.0, 0, 0, 0]), folded)[0]


def test_path_samples_are_within_the_step():
    task = task_from_dict({**S800, "obstacles": [{"name": "b", "sphere": {"radius": 10, "xyz": [0, 3000, 0]}}]})
    cell = cell_of(task)
    ua, ub = np.zeros((2, 6)), np.array([[0.3, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1e-4]])
    s, owner = cell.path_samples(ua, ub)
    n = math.ceil(0.3 / math.radians(1.0))
    assert (owner == 0).sum() == n - 1 and (owner == 1).sum() == 0
    full = np.vstack([ua[0], s[owner == 0], ub[0]])
    assert np.abs(np.diff(full, axis=0)).max() <= math.radians(1.0) + 1e-15


@pytest.mark.parametrize("k", [1])
def test_clearance_gradient_equals_central_differences(k):
    """d distance / d base with the joints following the base through the IK, against central differences."""
    from robot_placement.collision import pose_clearance
    from robot_placement.evaluation import Evaluator

    from ..conftest import central_differences

    spec = {
        **S800,
        "branch": "front-up-noflip",
        "obstacles": [{"name": "crate", "box": {"size": [200, 300, 100], "xyz": [900, 500, 900], "wpr": [10, 20, 30]}}],
    }
    task = task_from_dict(spec)
    cell, ev = cell_of(task), Evaluator(task)

    def clearance(x):
        e = ev.evaluate(x, gradient=True)
        return pose_clearance(cell, x, e.q[k], task.robot.C_inv @ e.joint_jacobians[k])

    x = np.array([0.05, -0.1, 0.02, 0.03, -0.02, 0.1])
    got = clearance(x)
    assert got.pair == ("link4", "crate")
    fd = central_differences(lambda y: np.array([clearance(y).distance]), x)
    np.testing.assert_allclose(got.gradient, fd.reshape(-1), rtol=1e-6, atol=1e-9)
    assert np.linalg.norm(got.gradient) > 0.1  # a real dependence, not two zeros


def test_quaternions_equal_pinocchios():
    from robot_placement.poses import quaternions, rotation_entries

    rng = np.random.default_rng(5)
    X = np.zeros((400, 6))
    X[:, 3:] = rng.uniform(-np.pi, np.pi, (400, 3))
    X[:4, 3:] = [[np.pi, 0, 0], [0, 0, np.pi], [np.pi, 0, np.pi / 2], [0, np.pi / 2 - 1e-9, 0]]  # trace near -1
    q = quaternions(rotation_entries(X))
    for x, qk in zip(X, q, strict=True):
        want = pin.Quaternion(pose_from_vector(x).rotation)
        w = np.array([want.x, want.y, want.z, want.w])
        assert min(np.abs(qk - w).max(), np.abs(qk + w).max()) < 1e-12


def test_paths_checked_coarse_to_fine_equal_every_sample_checked(oven):
    """paths_collide checks a path's samples coarse to fine and stops at a collision: the same answer as every
    sample of path_samples checked (and each of those against coal called directly on a few moves)."""
    cell = cell_of(oven)
    rng = np.random.default_rng(7)
    K = 300
    X = np.zeros((K, 6))
    X[:, :3] = rng.uniform([-1.8, 0.0, -0.5], [-0.4, 1.4, 0.9], (K, 3))
    ua = rng.uniform(-np.pi, np.pi, (K, 6))
    ub = ua + rng.uniform(-1, 1, (K, 6)) * rng.uniform(0, 3, (K, 1))  # from a few samples to a few hundred
    got = cell.paths_collide(X, ua, ub)
    samples, owner = cell.path_samples(ua, ub)
    hit = cell.collides(X[owner], samples)
    want = np.zeros(K, dtype=bool)
    want[owner[hit]] = True
    assert 20 < want.sum() < K - 20  # free and colliding moves both
    np.testing.assert_array_equal(got, want)
    for k in np.nonzero(~want)[0][:2]:
        assert not any(_direct(oven, X[k], u) for u in samples[owner == k])
