"""``evaluate(..., compiled=True)`` (evaluation/single_compiled.py) against the numpy path, and its gradient.

The reference is the same evaluator's numpy path (``compiled=False``, the default), computed in the test at
random bases of the shipped S-800, UR5, UR10, IRB 2400 and planar tasks and of a vendor OPW arm (KUKA KR 16):
the same status (error type and text where the numpy path raises), branch, branch times' keys, pose branches,
limiting joints, singular poses and mixed note; the times to 1e-12 of the task time, the motions and the
configurations to 1e-12 rad (the latter up to a whole turn of a lane where two shift sequences have the same
motions and rounding decides between them), the joint Jacobians and the gradient to 1e-12 of their largest
entry. The compiled gradient is
also checked against central differences of the compiled time. The kernel compiles once per machine (numba's
disk cache).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import MIXED_NOTE_GAIN, Evaluator
from robot_placement.evaluation.single_compiled import compiled_single
from robot_placement.evaluation.wraps import lanes_of
from robot_placement.exceptions import RobotPlacementError
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

from ..conftest import assert_jacobian

VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"
REL = 1e-12  # [-] of the problem's scale: the two paths' libm differ by an ulp


def _vendor_task(urdf: str, cycle: bool):
    """Three poses taught inside the middle of the joint ranges of a vendor arm (paper time model)."""
    robot = rp.load_robot(str(VENDOR / urdf))
    rng = np.random.default_rng(4)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    qs = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (3, robot.nv))
    accel = rp.PaperTimeModel(np.full(robot.nv, np.deg2rad(150.0)))
    return rp.Task(robot, tuple(robot.tip_pose(q) for q in qs), accel, cycle=cycle)


def _task(name: str, cycle: bool | None = None):
    task = _vendor_task(name, bool(cycle)) if name.endswith(".urdf") else rp.load_task(task_path(name))
    return task if cycle is None else dataclasses.replace(task, cycle=cycle)


def _bases(task, n: int, seed: int) -> np.ndarray:
    """The task's base and n - 1 random ones about it (a few unreachable, some near limits)."""
    rng = np.random.default_rng(seed)
    x = vector_from_pose(task.base)
    reach = task.robot.chain.reach
    step = np.array([0.15, 0.15, 0.0 if task.planar else 0.15, 0.0, 0.0, 0.0]) * reach
    step[3:5] = 0.0 if task.planar else 0.2
    step[5] = 0.6
    return np.vstack([x, x + rng.uniform(-1, 1, size=(n - 1, 6)) * step])


def _answer(task, x: np.ndarray, branch: str | None, compiled: bool):
    try:
        return Evaluator(task).evaluate(x, gradient=True, branch=branch, compiled=compiled)
    except RobotPlacementError as err:
        return (type(err).__name__, str(err))


def _assert_close(a: np.ndarray, b: np.ndarray, scale: float, what: str) -> None:
    err = float(np.max(np.abs(np.asarray(a) - np.asarray(b)), initial=0.0))
    assert err <= REL * scale, f"{what}: {err:.3g} > {REL:g} x {scale:.3g}"


def _turned(c: np.ndarray, r: np.ndarray, lane_columns: np.ndarray):
    """c with each lane column moved by the whole turn that brings its first row nearest r's (one per column).

    Where the numpy path chooses between two shift sequences of a lane with the same motions by rounding, the
    compiled answer may be the other one: the lane turned by 2 pi at every pose (the motions the same).
    """
    c = np.array(c, dtype=float)
    for j in lane_columns:
        c[:, j] -= 2 * np.pi * np.round((c[0, j] - r[0, j]) / (2 * np.pi))
    return c, r


def _assert_same(c, r, task) -> None:
    """The compiled answer c against the numpy path's r (an Evaluation or an error's type and text) for task."""
    if isinstance(r, tuple):
        assert c == r
        return
    assert not isinstance(c, tuple), c
    assert (c.branch, c.pose_branches, c.singular_poses, c.mixed_time is None, c.ik) == (
        r.branch, r.pose_branches, r.singular_poses, r.mixed_time is None, r.ik,
    )  # fmt: skip
    if r.mixed_time is not None:
        _assert_close(c.mixed_time, r.mixed_time, r.time, "mixed time")
    assert list(c.branch_times) == list(r.branch_times)
    _assert_close(c.time, r.time, r.time, "time")
    _assert_close(list(c.branch_times.values()), list(r.branch_times.values()), r.time, "branch times")
    np.testing.assert_array_equal(c.base_vector, r.base_vector)
    lanes = lanes_of(task.robot)
    _assert_close(*_turned(c.q, r.q, lanes.joint), 1.0, "q [rad]")
    _assert_close(*_turned(c.q_controller, r.q_controller, lanes.ctrl), 1.0, "q_controller [rad]")
    for mc, mr in zip(c.moves, r.moves, strict=True):
        assert (mc.start, mc.end, mc.limiting_joint) == (mr.start, mr.end, mr.limiting_joint)
        _assert_close(mc.dq, mr.dq, 1.0, "dq [rad]")
        _assert_close(mc.joint_times, mr.joint_times, r.time, "joint times")
        _assert_close(mc.time, mr.time, r.time, "move time")
    _assert_close(c.gradient, r.gradient, float(np.abs(r.gradient).max()), "gradient")
    _assert_close(c.joint_jacobians, r.joint_jacobians, float(np.abs(r.joint_jacobians).max()), "joint Jacobians")


CASES = [
    ("s800_paper", None),
    ("s800_paper", True),
    ("ur5_cycle", None),
    ("ur10_ceiling", None),
    ("ur10_ceiling", True),
    ("abb_irb2400_floor", None),
    ("planar2_paper", None),
    ("kuka_kr16_2.urdf", False),
    ("kuka_kr16_2.urdf", True),
]


@pytest.mark.parametrize(("name", "cycle"), CASES)
def test_compiled_matches_numpy_at_random_bases(name, cycle):
    """auto and a named branch at 40 bases: every field as the numpy path's (see the module), most on the kernel."""
    task = _task(name, cycle)
    ev = Evaluator(task)
    taken = reached = 0
    for branch in ("auto", task.robot.branch_names[-1]):
        single = compiled_single(ev, branch, MIXED_NOTE_GAIN)
        assert single.applies
        for x in _bases(task, 40, 7):
            r = _answer(task, x, branch, compiled=False)
            _assert_same(_answer(task, x, branch, compiled=True), r, task)
            reached += not isinstance(r, tuple)
            taken += single.evaluate(x, gradient=True) is not None
    assert reached >= 20  # the bases exercise reachable answers
    assert taken >= reached // 2, (taken, reached)  # most of them on the kernel, not handed back


def test_rp_evaluate_takes_it_and_counts():
    task = rp.load_task(task_path("s800_paper"))
    a, b = rp.evaluate(task, task.base, gradient=True), rp.evaluate(task, task.base, gradient=True, compiled=True)
    _assert_same(b, a, task)
    assert compiled_single(Evaluator(task), "auto", MIXED_NOTE_GAIN).evaluate(vector_from_pose(task.base), True)
    ev = Evaluator(task)
    ev.evaluate(vector_from_pose(task.base), gradient=True, compiled=True)
    assert (ev.evaluations, ev.gradient_evaluations) == (1, 1)
    e = rp.evaluate(task, task.base, compiled=True)
    assert e.gradient is None and e.joint_jacobians is None and e.time == b.time


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "kuka_kr16_2.urdf"])
def test_compiled_gradient_against_finite_differences(name):
    """The kernel's eq. 9-14 against central differences of the kernel's own task time."""
    task = _task(name, None if not name.endswith(".urdf") else False)
    ev = Evaluator(task)
    x = vector_from_pose(task.base) + np.array([0.01, -0.02, 0.015, 0.02, -0.01, 0.05])
    assert compiled_single(ev, "auto", MIXED_NOTE_GAIN).evaluate(x, gradient=True) is not None

    def time_at(y):
        assert compiled_single(ev, "auto", MIXED_NOTE_GAIN).evaluate(y, gradient=False) is not None
        return np.array([ev.evaluate(y, compiled=True).time])

    g = ev.evaluate(x, gradient=True, compiled=True).gradient
    assert np.abs(g).max() > 0
    assert_jacobian(time_at, g[None], x, step=1e-7, rel=1e-5)


def test_mixed_note_from_the_mixed_kernel():
    """At the UR10 ceiling task's base mixed is faster than every branch: the note, to 1e-12 of the time."""
    task = rp.load_task(task_path("ur10_ceiling"))
    x = vector_from_pose(task.base)
    assert compiled_single(Evaluator(task), "auto", MIXED_NOTE_GAIN).evaluate(x, gradient=True) is not None
    a, b = _answer(task, x, None, compiled=True), _answer(task, x, None, compiled=False)
    assert a.mixed_time is not None and a.mixed_time < a.time * (1 - MIXED_NOTE_GAIN)
    _assert_same(a, b, task)


def test_unreachable_base_same_error():
    task = rp.load_task(task_path("s800_paper"))
    x = vector_from_pose(task.base) + np.array([5.0, 0, 0, 0, 0, 0])
    assert compiled_single(Evaluator(task), "auto", MIXED_NOTE_GAIN).evaluate(x, gradient=True) is None
    a = _answer(task, x, None, compiled=True)
    assert a[0] == "UnreachableError" and a == _answer(task, x, None, compiled=False)


def test_not_applied_outside_the_core():
    """mixed, the damped solver and the filter time model (s800_fanuc) stay on the numpy path."""
    task = rp.load_task(task_path("s800_paper"))
    assert not compiled_single(Evaluator(task), "mixed", MIXED_NOTE_GAIN).applies
    assert not compiled_single(Evaluator(task, ik="damped"), "auto", MIXED_NOTE_GAIN).applies
    fanuc = rp.load_task(task_path("s800_fanuc"))
    assert not compiled_single(Evaluator(fanuc), "auto", MIXED_NOTE_GAIN).applies
    a = rp.evaluate(fanuc, fanuc.base, gradient=True, compiled=True)
    b = rp.evaluate(fanuc, fanuc.base, gradient=True)
    assert a.time == b.time and np.array_equal(a.gradient, b.gradient)


UR5_TIE = [-0.018955929208, -0.125447259799, -0.177038266321, 0.198334991678, -0.16379564552, 0.46393151779]
UR10_TIE = [0.081341268913, 0.044037241044, 1.851673058466, 3.109403523373, -0.104929837546, 0.44159677256]


# bases where a lane's whole shift sequence turned by 2 pi has the same motions, with a least motion under 3e-3
# rad in a move (the UR5 task's own base: a joint kept between two taught poses): which of the two the
# programme's 1e-12 cap admits first is decided by rounding, on the kernel's side of it here (q 2 pi apart)
TIES = [("ur5_cycle", "auto", UR5_TIE), ("ur10_ceiling", "sp-ep-wp", UR10_TIE), ("ur5_cycle", "auto", None)]


@pytest.mark.parametrize(("name", "branch", "x"), TIES)
def test_ties_of_a_turned_lane_answer_as_numpy(name, branch, x):
    """On the kernel (not handed back), the numpy path's answer but for that whole turn of the lane."""
    task = rp.load_task(task_path(name))
    x = vector_from_pose(task.base) if x is None else np.array(x)
    assert compiled_single(Evaluator(task), branch, MIXED_NOTE_GAIN).evaluate(x, gradient=True) is not None
    _assert_same(_answer(task, x, branch, compiled=True), _answer(task, x, branch, compiled=False), task)
