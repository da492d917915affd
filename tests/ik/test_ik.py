"""Inverse kinematics: round trips, an independent closed form, unreachable poses."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement import ik


def wrapped_equal(a, b, atol=1e-7):
    d = np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))
    return np.all(np.abs(d) < atol)


@pytest.mark.parametrize("name", ["s800", "planar2", "ur5"])
def test_round_trip(name):
    """FK of a random in-limit configuration, then IK on its branch, reaches the pose and finds the configuration."""
    robot = rp.load_robot(name)
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    checked = 0
    while checked < 30:
        u = rng.uniform(lo, hi)
        if not robot.within_limits(u):
            continue
        target = robot.tip_pose(u)
        branch = robot.branch_of(u)
        sols = ik.solve_branches(robot, target, wanted=(branch,))
        assert branch in sols, f"{name}: no solution on branch {branch} for u = {u}"
        for sol in sols.values():  # every returned solution reaches the pose
            dp, dR = ik.pose_errors(robot, robot.tip_pose(sol), target)
            assert dp <= 1e-9 and dR <= 1e-9
        if name != "ur5":  # one solution per branch (modulo 2 pi) for the paper's robots
            assert wrapped_equal(sols[branch], u) or name == "planar2" and wrapped_equal(sols[branch], u, 1e-6)
        checked += 1


def test_planar_damped_ik_agrees_with_closed_form(planar2):
    """The package's planar 2R closed form (robot.ik) and the damped IK find the same two elbows."""
    assert planar2.ik_name == "planar2r"
    rng = np.random.default_rng(4)
    r, phi = rng.uniform(0.01, 0.199, 100), rng.uniform(-np.pi, np.pi, 100)
    p = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(100)], axis=1)
    closed = planar2.ik.solve_many(np.broadcast_to(np.eye(3), (100, 3, 3)), p)
    assert closed.valid.all()
    for i in range(100):
        sols = ik.solve_branches(planar2, pin.SE3(np.eye(3), p[i]))
        for s in range(2):
            branch = planar2.branch_names[closed.branch[i, s]]
            assert wrapped_equal(sols[branch], closed.u[i, s], 1e-8), (branch, sols[branch], closed.u[i, s])


def test_warm_start_keeps_branch(s800):
    target = rp.pose_from_mm_deg([1040, 0, 634], [160, -90, 19])
    first = ik.solve_branches(s800, target)
    moved = pin.SE3(np.eye(3), np.array([0.001, -0.002, 0.001])).actInv(target)
    again = ik.solve_branches(s800, moved, warm=first)
    for b, u in again.items():
        assert s800.branch_of(u) == b
        assert np.linalg.norm(u - first[b]) < 0.05


def test_unconverged_result_is_flagged(s800):
    far = rp.pose_from_mm_deg([3000, 0, 0], [0, 0, 0])
    res = ik.solve_ik(s800, far, np.zeros(6))
    assert not res.converged and res.position_error > 0.5
    assert ik.solve_branches(s800, far) == {}


def test_out_of_reach_is_reported(s800_task):
    poses = (s800_task.poses[0], rp.pose_from_mm_deg([3000, 0, 634], [160, -90, 19]))
    with pytest.raises(rp.UnreachableError, match="pose 2 is out of reach") as e:
        rp.evaluate(dataclasses.replace(s800_task, poses=poses))
    assert e.value.pose_index == 1 and e.value.reason == "out of reach"


def test_outside_joint_limits_is_reported(s800, s800_task):
    # J2 = -80 deg is beyond the -60 deg limit, and no other branch reaches this pose within limits
    pose = s800.tip_pose(s800.from_controller(np.deg2rad([0, -80, 0, 0, 40, 0])))
    with pytest.raises(rp.UnreachableError, match="only outside the joint limits") as e:
        rp.evaluate(dataclasses.replace(s800_task, poses=(s800_task.poses[0], pose)))
    assert e.value.reason == "outside joint limits"


def test_returned_configurations_are_within_limits(s800_task):
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(10):
        base = rp.pose_from_mm_deg(rng.uniform(-300, 300, 3), rng.uniform(-10, 10, 3))
        try:
            ev = rp.evaluate(s800_task, base)
        except rp.UnreachableError:
            continue
        checked += 1
        lo, hi = np.rad2deg(s800_task.robot.lower), np.rad2deg(s800_task.robot.upper)
        for q_c in np.rad2deg(ev.q_controller):  # against the controller limits
            assert np.all(q_c >= [-180, -60, -132, -360, -125, -360]) and np.all(q_c <= [180, 75, 180, 360, 125, 360])
            assert np.all(q_c >= lo - 1e-9) and np.all(q_c <= hi + 1e-9)
    assert checked >= 5


def s800_task_of(poses, branch="auto"):
    return rp.Task(
        robot=rp.load_robot("s800"), poses=tuple(poses), time_model=rp.PaperTimeModel(np.full(6, np.deg2rad(80.0))),
        branch=branch,
    )  # fmt: skip


def test_singular_pose_takes_the_natural_motion(s800):
    """Pose 2 is the home pose (J5 = 0: J4 and J6 turn the same axis); the motion from pose 1 is dq = q_a."""
    q_a = np.array([0.0, -29.05, -16.42, 0.0, 16.42, 0.0])
    poses = [s800.tip_pose(s800.from_controller(np.deg2rad(q_a))), s800.tip_pose(np.zeros(6))]
    ev = rp.evaluate(s800_task_of(poses))
    assert ev.time == pytest.approx(2 * np.sqrt(29.05 / 80), abs=1e-6)
    assert ev.singular_poses == (1,) and any("singularity" in n for n in ev.notes)


def test_planar_pose_at_the_base(planar2):
    """A pose on the base axis (q2 = pi, q1 free): q1 can follow the other pose, so only q2 limits the move."""
    task = rp.Task(
        robot=planar2, poses=(rp.pose_from_mm_deg([0, 0, 0]), rp.pose_from_mm_deg([20, 50, 0])),
        time_model=rp.PaperTimeModel(np.deg2rad([100, 100])), branch="down",
    )  # fmt: skip
    r = np.hypot(0.02, 0.05)
    q2 = np.arccos((r * r - 0.02) / 0.02)  # closed form, elbow down
    ev = rp.evaluate(task)
    assert ev.time == pytest.approx(2 * np.sqrt(abs(np.pi - q2) / np.deg2rad(100)), abs=1e-6)
    assert ev.singular_poses == (0,)


def test_mixed_branches_when_one_branch_would_swing_j1(s800):
    """Two close configurations on either side of the shoulder test (wrist centre near the J1 axis)."""
    q = np.array([172.98, 0.551, -123.349, 10.827, 23.411, 69.42])
    poses = [s800.tip_pose(s800.from_controller(np.deg2rad(c))) for c in (q, q + [0, 1, 1, 0, 0, 0])]
    assert s800.branch_of(s800.from_controller(np.deg2rad(q))) != s800.branch_of(
        s800.from_controller(np.deg2rad(q + [0, 1, 1, 0, 0, 0]))
    )
    auto = rp.evaluate(s800_task_of(poses))
    mixed = rp.evaluate(s800_task_of(poses, "mixed"))
    assert mixed.time == pytest.approx(2 * np.sqrt(1 / 80), abs=1e-6)  # J2 and J3 turn by 1 deg
    assert auto.time > 1.0 and any("mixed" in n for n in auto.notes)
    assert len(set(mixed.pose_branches)) == 2
