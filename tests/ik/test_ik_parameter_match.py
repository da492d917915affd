"""The redundant closed forms' verification criterion (ik.solutions.same_at_parameter) and the arm angle's rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.ik.solutions import same_at_parameter
from robot_placement.ik.srs import arm_angle_rows
from robot_placement.kinematics import sample_configurations

VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"


@pytest.fixture(scope="module", params=["kuka_lbr_iiwa_14_r820", "motoman_sia20d"])
def srs_robot(request):
    robot = rp.load_robot(VENDOR / f"{request.param}.urdf")
    assert robot.ik_name == "srs"
    return robot


def test_arm_angle_rows_by_finite_differences(srs_robot):
    """Along the task Jacobian's null direction (the pose, so the wrist point, held) psi changes by rows . du."""
    robot, params = srs_robot, srs_robot.ik.params
    U = sample_configurations(robot.urdf_lower, robot.urdf_upper, 6, 4)
    f = robot.chain.frames(U)
    rows = arm_angle_rows(params, f)[:, 0]
    J = robot.chain.jacobians(f)
    h = 1e-6
    for k in range(len(U)):
        n = np.linalg.svd(J[k])[2][-1]  # the null direction of the 6x7 Jacobian
        fd = (srs_robot.ik.arm_angles(U[k] + h * n) - srs_robot.ik.arm_angles(U[k] - h * n)) / (2 * h)
        assert fd == pytest.approx(float(rows[k] @ n), rel=1e-5, abs=1e-8)


def test_the_criterion_accepts_rounding_and_rejects_a_real_difference(srs_robot):
    """A configuration is its own solution; moved by 1e-6 rad along a direction that moves the tip it is not, and
    along the null direction (the arm angle) it is not either: the arm angle's row sees it."""
    robot = srs_robot
    U = sample_configurations(robot.urdf_lower, robot.urdf_upper, 20, 5)
    f = robot.chain.frames(U)
    rows = arm_angle_rows(robot.ik.params, f)
    J = robot.chain.jacobians(f)
    null = np.linalg.svd(J)[2][:, -1]  # (20, 7)
    tip = np.linalg.svd(J)[2][:, 0]  # the direction that moves the tip most
    cand = np.stack([U + 1e-14, U + 1e-6 * tip, U + 1e-6 * null], axis=1)  # (20, 3, 7)
    same = same_at_parameter(robot, f, U, cand, rows)
    assert same[:, 0].all() and not same[:, 1].any() and not same[:, 2].any()
    # without the arm angle's row the null direction is not seen at all (the reason for the row)
    assert same_at_parameter(robot, f, U, cand, np.zeros_like(rows))[:, 2].all()
