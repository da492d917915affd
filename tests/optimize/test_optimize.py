"""Optimizers against the paper, brute-force grids and finite differences."""

import dataclasses

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.objective import Evaluator
from robot_placement.optimize import optimize
from robot_placement.paper import task_path
from robot_placement.robot.robot import Robot
from robot_placement.sensitivity import manipulability_gradient

from ..conftest import central_differences


def planar_task(accel=(100, 100)):
    task = rp.load_task(task_path("planar2_paper"))
    return dataclasses.replace(task, time_model=rp.PaperTimeModel(np.deg2rad(accel)))


def test_planar_paper_method_stalls_on_the_kink():
    r = optimize(planar_task(), "paper")
    dq = np.abs(np.rad2deg(r.optimal.moves[0].dq))
    assert abs(dq[0] - dq[1]) < 0.5
    assert r.optimal.time == pytest.approx(1.0804, rel=0.015)
    assert r.iterations < 100
    np.testing.assert_allclose(r.history[0], np.zeros(6))
    assert r.history_times[-1] == pytest.approx(r.optimal.time)
    assert np.all(np.diff(r.history_times) < 0)  # every accepted step lowers the time


@pytest.mark.parametrize("accel, bound", [((100, 100), 0.745), ((50, 100), 0.910)])
def test_planar_minimax_beats_the_paper(accel, bound):
    r = optimize(planar_task(accel), "minimax")
    assert r.optimal.time <= bound
    assert r.improvement_pct > 30
    # an independent check of the reported time: the closed-form IK of the planar arm
    base = r.base.translation[:2]
    dq = []
    for p in r.optimal.q:
        assert p[1] > 0  # stayed on the task's branch (elbow down)
    poses = rp.load_task(task_path("planar2_paper")).poses
    for pose, q in zip(poses, r.optimal.q, strict=True):
        x, y = pose.translation[:2] - base
        c2 = (x * x + y * y - 0.02) / 0.02
        q2 = np.arccos(c2)
        q1 = np.arctan2(y, x) - np.arctan2(0.1 * np.sin(q2), 0.1 + 0.1 * np.cos(q2))
        dq.append((q1, q2))
        np.testing.assert_allclose(np.angle(np.exp(1j * (q - [q1, q2]))), 0, atol=1e-8)
    d = np.abs(np.array(dq[1]) - dq[0])
    t = 2 * np.sqrt(d / np.deg2rad(accel)).max()
    assert t == pytest.approx(r.optimal.time, abs=1e-9)


def test_planar_global_beats_the_paper():
    r = optimize(planar_task(), "global")
    assert r.optimal.time <= 0.745
    assert [e.time for e in r.local_optima] == sorted(e.time for e in r.local_optima)


def test_singularity_margin_is_respected():
    margin = 0.1 * 0.1 * np.sin(np.deg2rad(20))  # w = l1 l2 |sin q2|: |q2| >= 20 deg
    free = optimize(planar_task(), "minimax")
    r = optimize(planar_task(), "minimax", min_manipulability=margin)
    for q in r.optimal.q:
        assert 0.01 * abs(np.sin(q[1])) >= margin * (1 - 1e-6)
    assert r.optimal.time > free.optimal.time
    assert r.optimal.time < r.initial.time


def test_s800_paper_method_stalls_on_a_kink():
    r = optimize(rp.load_task(task_path("s800_paper")), "paper")
    t = np.sort(r.optimal.moves[0].joint_times)[::-1]
    assert 1.08 <= r.optimal.time <= 1.16
    assert t[1] >= t[0] * (1 - 0.005)


def test_s800_global_in_the_box():
    task = rp.load_task(task_path("s800_paper"))
    r = optimize(task, "global")
    assert r.optimal.time <= 0.990
    assert r.optimal.time <= r.initial.time
    for u in r.optimal.q:
        assert task.robot.within_limits(u)
    lo, hi = np.array([-1, -1, 0]), np.array([1, 1, 1])
    assert np.all(r.base.translation >= lo - 1e-9) and np.all(r.base.translation <= hi + 1e-9)
    again = rp.evaluate(rp.load_task(task_path("s800_paper")), r.base)  # a fresh task, a fresh IK
    assert again.time == pytest.approx(r.optimal.time, abs=1e-9)


def test_base_yaw_does_not_confuse_the_optimizer():
    task = rp.load_task(task_path("s800_paper"))
    xyz = optimize(task, "minimax")
    with_yaw = optimize(dataclasses.replace(task, free=("x", "y", "z", "r")), "minimax")
    assert with_yaw.optimal.time <= xyz.optimal.time + 1e-6
    only_yaw = optimize(dataclasses.replace(task, free=("r",)), "minimax")
    assert only_yaw.optimal.time == pytest.approx(only_yaw.initial.time, abs=1e-9)


def test_never_worse_than_the_initial_base():
    task = rp.load_task(task_path("s800_paper"))
    best = optimize(task, "minimax")
    for method in ("paper", "minimax"):
        r = optimize(task, method, base=best.base)
        assert r.optimal.time <= r.initial.time + 1e-12


def test_no_feasible_base_is_an_error():
    task = dataclasses.replace(
        rp.load_task(task_path("s800_paper")),
        base=rp.pose_from_mm_deg([5500, 5500, 0]),
        free=("x", "y"),
        bounds={"x": (5.0, 6.0), "y": (5.0, 6.0)},
    )
    with pytest.raises(rp.InfeasibleError, match="no base pose"):
        optimize(task, "global")
    with pytest.raises(rp.InfeasibleError, match="initial base"):
        optimize(task, "minimax")
    with pytest.raises(rp.TaskError, match="unknown method"):
        optimize(task, "simplex")


def test_ur5_cycle_against_a_brute_force_grid():
    """A closed 4-pose cycle (robot_placement/tasks/ur5_cycle.yaml) over x, y in [-300, 300] mm."""
    task = rp.load_task(task_path("ur5_cycle"))
    r = optimize(task, "global")
    assert r.optimal.time < r.initial.time
    ev = Evaluator(task)
    xs = np.linspace(-0.3, 0.3, 13)  # 50 mm
    grid_best = np.inf
    for b in ev.evaluate(np.zeros(6)).branch_times:
        for iy, y in enumerate(xs):
            for x in xs if iy % 2 == 0 else xs[::-1]:  # serpentine: IK warm starts carry over
                try:
                    grid_best = min(grid_best, ev.evaluate(np.array([x, y, 0, 0, 0, 0]), branch=b).time)
                except rp.UnreachableError:
                    pass
    assert np.isfinite(grid_best)
    assert r.optimal.time <= grid_best + 1e-9
    # and no point of a fine grid around the optimum is better
    x0 = r.base.translation
    for dx in np.linspace(-0.002, 0.002, 5):
        for dy in np.linspace(-0.002, 0.002, 5):
            x = np.array([x0[0] + dx, x0[1] + dy, 0, 0, 0, 0])
            if np.all(np.abs(x[:2]) <= 0.3):
                assert ev.evaluate(x, branch=r.branch).time >= r.optimal.time - 1e-9


def test_joint_jacobians_against_finite_differences(s800_task):
    ev = Evaluator(s800_task)
    x = np.array([0.1, -0.2, 0.3, 0.05, -0.05, 0.2])
    e = ev.evaluate(x, gradient=True)
    fd = central_differences(lambda y: ev.evaluate(y, branch=e.branch).q_controller, x, 1e-6)  # (n * nv, 6)
    np.testing.assert_allclose(e.joint_jacobians.reshape(-1, 6), fd, atol=1e-6)


@pytest.mark.parametrize("name", ["s800", "planar2"])
def test_manipulability_gradient_against_finite_differences(name):
    robot = rp.load_robot(name)
    rng = np.random.default_rng(7)
    for _ in range(10):
        u = rng.uniform(-2, 2, robot.nv)
        w, g = manipulability_gradient(robot, u)
        fd = central_differences(lambda v: manipulability_gradient(robot, v)[0], u, 1e-6)[0]
        np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7)
        if name == "planar2":
            assert w == pytest.approx(0.01 * abs(np.sin(u[1])), rel=1e-12)


def test_global_from_an_unreachable_initial_base():
    task = rp.load_task(task_path("s800_paper"))
    far = rp.pose_from_mm_deg([-1000, -1000, 0])  # inside the box, out of reach of the far pose
    with pytest.raises(rp.UnreachableError):
        rp.evaluate(task, far)
    r = optimize(task, "global", base=far)
    assert r.initial is None and r.improvement_pct is None
    assert r.optimal.time <= 0.990


def test_paper_method_keeps_the_margin():
    margin = 0.01 * np.sin(np.deg2rad(28))
    r = optimize(planar_task(), "paper", min_manipulability=margin)
    assert all(0.01 * abs(np.sin(q[1])) >= margin * (1 - 1e-6) for q in r.optimal.q)
    with pytest.raises(rp.InfeasibleError, match="violates the singularity margin"):
        optimize(planar_task(), "paper", min_manipulability=0.01 * np.sin(np.deg2rad(80)))


def test_global_is_deterministic_for_a_seed():
    task = rp.load_task(task_path("s800_paper"))
    a, b = optimize(task, "global", seed=3), optimize(rp.load_task(task_path("s800_paper")), "global", seed=3)
    np.testing.assert_array_equal(a.base.homogeneous, b.base.homogeneous)
    assert a.evaluations == b.evaluations
    with pytest.raises(rp.TaskError, match="non-negative"):
        optimize(task, "global", seed=-1)


def test_mixed_branch_with_global_and_on_a_one_branch_robot():
    r = optimize(dataclasses.replace(planar_task(), branch="mixed"), "global")
    assert r.optimal.time <= 0.745 and r.branch == "mixed"
    loaded = rp.load_robot("panda")  # without its branch tests: a one-branch robot (its q7 still optimized)
    panda = Robot(loaded.name, loaded.model, loaded.tip, branch_tests=())
    u0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    poses = (panda.tip_pose(u0), panda.tip_pose(u0 + 0.2))
    task = rp.Task(robot=panda, poses=poses, time_model=rp.PaperTimeModel(np.full(7, 3.0)), branch="mixed")
    assert rp.evaluate(task).pose_branches == ("any", "any")
