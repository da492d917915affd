"""Property tests: random robots, random reachable tasks, random bases (hypothesis, bounded to stay fast).

Tasks are made by forward kinematics of random joint values with the base at the origin, so
that they are reachable there; bases are drawn near the origin. Each property is checked
against an independent reference: central differences, eq. 1-2 recomputed from the joint
motions, a second evaluation, the scaled problem, a second process.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import robot_placement as rp
from robot_placement.objective import Evaluator

from .conftest import central_differences

ROBOTS = ("planar2", "s800", "ur5", "panda")
SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)


@pytest.fixture(scope="module")
def robots():
    return {name: rp.load_robot(name) for name in ROBOTS}


def random_task(robot, seed: int, n_poses: int, cycle: bool) -> rp.Task:
    """A task through the FK of random in-limit joint values (reachable with the base at the origin)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.urdf_lower, -np.pi)
    hi = np.minimum(robot.urdf_upper, np.pi)
    poses = []
    while len(poses) < n_poses:
        u = rng.uniform(lo, hi)
        if robot.within_limits(u):
            poses.append(robot.tip_pose(u))
    accel = np.deg2rad(rng.uniform(50, 250, robot.nv))
    free = ("x", "y") if robot.task_space == "planar" else ("x", "y", "z")
    reach = robot.chain.reach
    bounds = {d: (-0.1 * reach, 0.1 * reach) for d in free}
    return rp.Task(robot=robot, poses=tuple(poses), time_model=rp.PaperTimeModel(accel), cycle=cycle, free=free,
                   bounds=bounds)  # fmt: skip


def random_base(robot, rng: np.random.Generator) -> np.ndarray:
    x = np.zeros(6)
    if robot.task_space == "planar":
        x[:2] = rng.uniform(-0.05, 0.05, 2) * robot.chain.reach
        x[5] = rng.uniform(-0.3, 0.3)
    else:
        x[:3] = rng.uniform(-0.05, 0.05, 3) * robot.chain.reach
        x[3:] = rng.uniform(-0.1, 0.1, 3)
    return x


task_args = st.tuples(st.sampled_from(ROBOTS), st.integers(0, 10_000), st.integers(2, 6), st.booleans())


@SETTINGS
@given(task_args)
def test_time_is_the_sum_of_the_slowest_joints(robots, args):
    name, seed, n, cycle = args
    task = random_task(robots[name], seed, n, cycle)
    rng = np.random.default_rng(seed)
    x = random_base(task.robot, rng)
    try:
        ev = Evaluator(task).evaluate(x)
    except rp.UnreachableError:
        assume(False)
    q_c = ev.q_controller
    expected = 0.0
    for i, j in task.moves:  # eq. 1-2 recomputed from the configurations
        expected += float(np.max(2 * np.sqrt(np.abs(q_c[j] - q_c[i]) / task.time_model.accel)))
    assert np.isfinite(ev.time) and ev.time >= 0
    assert ev.time == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert ev.time == pytest.approx(sum(m.time for m in ev.moves), rel=1e-12, abs=1e-15)
    for u in ev.q:  # every configuration reaches its pose and keeps the limits
        assert task.robot.within_limits(u)
    targets = Evaluator(task).targets(x)
    for u, target in zip(ev.q, targets, strict=True):
        dp, dr = rp.ik.pose_errors(task.robot, task.robot.tip_pose(u), target)
        assert dp <= 1e-9 and dr <= 1e-9


@SETTINGS
@given(task_args)
def test_gradient_matches_central_differences(robots, args):
    name, seed, n, cycle = args
    assume(name != "panda")  # a redundant arm's gradient is the minimum-norm one, which its IK does not follow
    task = random_task(robots[name], seed, n, cycle)
    ev = Evaluator(task)
    x = random_base(task.robot, np.random.default_rng(seed))
    try:
        e = ev.evaluate(x, gradient=True)
    except rp.UnreachableError:
        assume(False)
    assume(not e.singular_poses)
    lim = [m.limiting_joint for m in e.moves]
    dofs = [0, 1, 5] if task.planar else list(range(6))

    def time(y):
        z = x.copy()
        z[dofs] = y
        out = ev.evaluate(z, branch=e.branch)
        # a kink (another limiting joint) or a jump of branch or wrap inside the step: not differentiable
        if [m.limiting_joint for m in out.moves] != lim or abs(out.time - e.time) >= 1e-3 * max(e.time, 1e-9):
            raise ArithmeticError
        return out.time

    try:
        fd = np.zeros(6)
        fd[dofs] = central_differences(time, x[dofs], 1e-6)[0]
    except (ArithmeticError, rp.UnreachableError):
        assume(False)
    scale = max(np.max(np.abs(fd)), 1e-9)
    np.testing.assert_allclose(e.gradient[dofs], fd[dofs], rtol=0, atol=1e-4 * scale)


method_args = st.tuples(st.sampled_from(("planar2", "s800", "ur5")), st.integers(0, 10_000), st.integers(2, 4))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(method_args, st.sampled_from(("minimax", "global")))
def test_optimizers_never_end_above_the_start_and_report_true_times(robots, args, method):
    name, seed, n = args
    task = random_task(robots[name], seed, n, cycle=False)
    kw = {"n_seeds": 32} if method == "global" else {}
    try:
        r = rp.optimize(task, method, **kw)
    except rp.InfeasibleError:
        assume(False)
    assert r.optimal.time <= r.initial.time * (1 + 1e-12)
    again = rp.evaluate(task, r.base)  # a fresh evaluator: no cached state
    assert again.time == pytest.approx(r.optimal.time, rel=1e-9)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(method_args, st.sampled_from((1 / 16, 4.0, 1024.0)), st.sampled_from(("paper", "minimax", "global")))
def test_scaling_the_accelerations_scales_the_times_and_keeps_the_base(robots, args, k, method):
    """Exact invariance: with k a power of 4, a k and sqrt(k) are exact, so the normalized problem is the same bits.

    For other k the scaled problem equals the original up to the rounding of a k; a local solver in a
    landscape of many kinks can then take another path (a 1e-13 m change of the start does that too),
    which this test does not hide behind a tolerance. The catalogue checks k = 1e-2, 12.5, 1e4 on the
    paper's S-800 task.
    """
    name, seed, n = args
    task = random_task(robots[name], seed, n, cycle=False)
    scaled = dataclasses.replace(task, time_model=rp.PaperTimeModel(task.time_model.accel * k))
    kw = {"n_seeds": 32} if method == "global" else {}
    try:
        a = rp.optimize(task, method, **kw)
    except rp.InfeasibleError:
        assume(False)
    b = rp.optimize(scaled, method, **kw)
    assert b.optimal.time * np.sqrt(k) == pytest.approx(a.optimal.time, rel=1e-9)
    np.testing.assert_allclose(b.base.translation, a.base.translation, atol=1e-9 * task.robot.chain.reach)


def test_same_seed_same_result_in_one_process_and_across_processes():
    path = str(rp.paper.task_path("ur5_cycle"))
    task = rp.load_task(path)
    a, b = rp.optimize(task, "global", seed=3), rp.optimize(rp.load_task(path), "global", seed=3)
    assert a.optimal.time == b.optimal.time and np.array_equal(a.base.translation, b.base.translation)
    out = subprocess.run(
        [sys.executable, "-m", "robot_placement.cli", "optimize", path, "--method", "global", "--seed", "3", "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    d = json.loads(out.stdout)
    assert d["optimal"]["time"] == round(a.optimal.time, 9)
    np.testing.assert_allclose(d["optimal"]["base"]["xyz"], a.base.translation * 1000, atol=1e-6)
