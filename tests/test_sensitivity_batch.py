"""``joint_sensitivities`` (every pose at once) against ``joint_sensitivity`` (one pose), bit for bit.

The batched form is what ``Evaluator.evaluate`` computes the gradient with; the per-pose function is eq. 12-14
written out for one tip pose (itself checked against finite differences in tests/test_sensitivity.py and
through the gradient in tests/evaluation/test_single_fast.py). Regular, singular and redundant arms.
"""

from __future__ import annotations

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.paper import task_path
from robot_placement.poses import pose_from_vector, vector_from_pose
from robot_placement.sensitivity import SINGULAR_RATIO, joint_sensitivities, joint_sensitivity, manipulability_index


def _per_pose(robot, u, tips, x_b):
    return np.array([joint_sensitivity(robot, u[k], tips[k], x_b) for k in range(len(u))])


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "planar2_paper", "ur10_ceiling", "abb_irb2400_floor"])
def test_equal_to_per_pose(name):
    task = rp.load_task(task_path(name))
    robot = task.robot
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = vector_from_pose(task.base) + rng.normal(scale=0.05, size=6) * (task.robot.task_space != "planar")
        T_b = pose_from_vector(x)
        u = rng.uniform(robot.urdf_lower, robot.urdf_upper, size=(int(rng.integers(1, 7)), robot.nv))
        tips = [T_b.actInv(robot.tip_pose(uk)) for uk in u]
        got = joint_sensitivities(robot, u, tips, x)
        assert got.shape == (len(u), robot.nv, 6)
        np.testing.assert_array_equal(got, _per_pose(robot, u, tips, x))


def test_singular_pose_takes_the_pseudo_inverse():
    """Wrist singularities (J5 = 0 on the S-800) beside a regular pose: those poses take pinv, as per pose."""
    task = rp.load_task(task_path("s800_paper"))
    robot = task.robot
    x = vector_from_pose(task.base)
    u = np.array([[0.1, 0.2, -0.3, 0.4, 0.5, 0.6], [0.1, 0.2, -0.3, 0.4, 0.0, 0.6], [-0.2, 0.1, 0.2, 0.3, 0.0, 0.1]])
    singular = [manipulability_index(robot, uk) < SINGULAR_RATIO * robot.reference_manipulability for uk in u]
    assert singular == [False, True, True]  # J5 = 0 in the last two
    tips = [pose_from_vector(x).actInv(robot.tip_pose(uk)) for uk in u]
    got = joint_sensitivities(robot, u, tips, x)
    np.testing.assert_array_equal(got, _per_pose(robot, u, tips, x))
    assert np.all(np.isfinite(got))


def test_redundant_arm():
    """A 7-joint arm (more joints than task rows): the minimum-norm motion of every pose, as per pose."""
    robot = rp.load_task(task_path("panda_floor")).robot
    assert robot.nv == 7
    rng = np.random.default_rng(3)
    x = np.array([0.1, -0.2, 0.05, 0.01, -0.02, 0.3])
    u = rng.uniform(robot.urdf_lower, robot.urdf_upper, size=(3, robot.nv))
    tips = [pose_from_vector(x).actInv(robot.tip_pose(uk)) for uk in u]
    np.testing.assert_array_equal(joint_sensitivities(robot, u, tips, x), _per_pose(robot, u, tips, x))
