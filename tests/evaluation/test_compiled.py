"""The compiled evaluation core against the numpy path (the reference): the same answers to 1e-12 s.

The reference is ``evaluate_many(..., compiled=False)``, the numpy stages (closed form, FK check of every
solution, wraps, dynamic programmes), computed in the test; the core is the default of ``evaluate_many``.
Compared: reachability, the chosen branch, every pose's branch, the limiting joints, the singular flags
(equal), and the task, move and branch times (to 1e-12 of the largest time). The kernel compiles once per
machine (numba's disk cache); the grids are small.
"""

import dataclasses
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.arrays import argmax_short
from robot_placement.evaluation.compiled import run_kernel, use_compiled
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.evaluation.wraps import along_path, candidates
from robot_placement.paper import task_path
from robot_placement.poses import targets_in_base, vector_from_pose

from .bases import random_bases

FIELDS = ("reachable", "status", "branch", "pose_branches", "limiting_joint", "singular")
TASKS = sorted(p.stem for p in (Path(rp.__file__).parent / "tasks").glob("*.yaml"))
# the shipped tasks the core evaluates (the others: the FANUC filter time model, a 7-axis arm)
GATED = {"abb_irb2400_floor", "planar2_paper", "s800_paper", "ur10_ceiling", "ur5_cycle"}
VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"


def _assert_same(fast, ref):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    scale = max(float(np.max(ref.time[ref.reachable], initial=1.0)), 1.0)
    for name in ("time", "move_times", "branch_times"):
        a, b = getattr(fast, name), getattr(ref, name)
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b), err_msg=name)
        fin = np.isfinite(b)
        assert np.all(np.abs(a[fin] - b[fin]) <= 1e-12 * scale), (name, np.max(np.abs(a[fin] - b[fin]), initial=0))


def _compare(task, X, branch):
    """The compiled core (where the gate holds) against the numpy path; returns the reference."""
    fast = Evaluator(task).evaluate_many(X, branch=branch, compiled=True)
    ref = Evaluator(task).evaluate_many(X, branch=branch, compiled=False)
    _assert_same(fast, ref)
    return ref


@pytest.mark.parametrize("name", sorted(GATED))
def test_every_shipped_task_matches_numpy(name):
    """Auto, two named branches and mixed, open and cyclic, at random bases (reachable, unreachable, at limits)."""
    task = rp.load_task(task_path(name))
    assert use_compiled(Evaluator(task), "auto")
    names = task.robot.branch_names
    reached = unreached = 0
    for cycle in (task.cycle, not task.cycle):
        t = dataclasses.replace(task, cycle=cycle)
        X = random_bases(t, 120, 3 + cycle, span=0.15 if task.planar else 0.4)
        for branch in ("auto", names[0], names[-1], "mixed"):
            assert use_compiled(Evaluator(t), branch) == (branch != "mixed")
            ref = _compare(t, X, branch)
            reached += int(ref.reachable.sum())
            unreached += int((~ref.reachable).sum())
    assert reached > 50 and unreached > 50  # both kinds of cells compared


def _at_configurations(task, qs, base):
    """The task with its poses the tip poses of configurations qs (URDF [rad]) with the robot at ``base``."""
    poses = tuple(base * task.robot.tip_pose(np.asarray(q, dtype=float)) for q in qs)
    return dataclasses.replace(task, poses=poses, base=base)


@pytest.mark.parametrize(
    "name, qs",
    [
        # a wrist singularity (J5 = 0) and J4 at its +-360 deg range's end, 1e-11 rad inside
        ("s800_paper", [[0.3, 0.2, -0.1, 0.0, 0.0, 0.5], [-0.4, 0.1, 0.2, 2 * np.pi - 1e-11, 0.7, -1.0]]),
        # a wrist singularity (J5 = 0, theta6 free) and J1 at its limit
        ("ur5_cycle", [[0.5, -1.2, 1.4, -1.5, 0.0, 0.3], [2 * np.pi - 1e-11, -1.0, 1.2, -1.2, -1.5, 0.2]]),
        # the stretched planar arm (q2 = 0: the reach edge, singular)
        ("planar2_paper", [[0.4, 0.0], [-0.3, 1.0]]),
    ],
)
def test_singular_and_limit_cells_match_numpy(name, qs):
    """Cells at and near a singular pose and a joint at its limit: the core hands them to the numpy path."""
    task = rp.load_task(task_path(name))
    task = _at_configurations(task, qs, task.base)
    x0 = vector_from_pose(task.base)
    steps = np.concatenate([[0.0], np.logspace(-12, -2, 21)])
    rng = np.random.default_rng(9)
    X = np.tile(x0, (len(steps) * 2, 1))
    dirs = rng.normal(size=(len(X), 6))
    if task.planar:
        dirs[:, 2:5] = 0.0
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    X += np.concatenate([steps, steps])[:, None] * dirs
    names = task.robot.branch_names
    assert run_kernel(Evaluator(task), X[:1], names)[-1][0]  # the kernel hands the cell itself back
    for branch in ("auto", names[0]):
        ref = _compare(task, X, branch)
        if branch == "auto":
            assert ref.reachable[0] and ref.singular[0]  # the cell at the configurations itself


@pytest.mark.parametrize("urdf", sorted(p.name for p in VENDOR.glob("*.urdf")))
def test_vendor_arms_match_numpy(urdf):
    """Every vendor arm whose closed form the core has: 3 poses, open and cyclic, auto and a named branch."""
    robot = rp.load_robot(str(VENDOR / urdf))
    rng = np.random.default_rng(4)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    qs = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (3, robot.nv))
    accel = rp.PaperTimeModel(np.full(robot.nv, np.deg2rad(150.0)))
    poses = tuple(robot.tip_pose(q) for q in qs)
    task = rp.Task(robot, poses, accel, cycle=False)
    if not use_compiled(Evaluator(task), "auto"):
        assert robot.ik.name not in ("opw", "ur") or robot.ik.label_map is None  # why the numpy path
        return
    reach = robot.chain.reach
    for cycle in (False, True):
        t = dataclasses.replace(task, cycle=cycle)
        X = np.zeros((100, 6))
        X[:, :3] = np.random.default_rng(5 + cycle).uniform(-0.4 * reach, 0.4 * reach, (100, 3))
        X[:, 3:] = np.random.default_rng(6 + cycle).uniform(-0.3, 0.3, (100, 3))
        X[0] = 0.0  # the base the poses were taught at: every pose reachable
        for branch in ("auto", robot.branch_names[1]):
            ref = _compare(t, X, branch)
            if branch == "auto":
                assert ref.reachable[0]


@pytest.mark.parametrize("urdf", ["ur3e.urdf", "ur5e.urdf", "ur10.urdf", "ur16e.urdf"])
def test_official_ur_descriptions_stay_on_the_core(urdf):
    """The official UR descriptions (pi/2 written as 1.570796327, 2e-11 m offsets): their closed-form solutions
    miss the pose by about 1e-10 m, inside the numpy path's 1e-9 m, so the core keeps the bases (it handed every
    one back while it required 1e-12 m) and still equals the numpy path."""
    robot = rp.load_robot(str(VENDOR / urdf))
    rng = np.random.default_rng(11)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    qs = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (3, robot.nv))
    task = rp.Task(robot, tuple(robot.tip_pose(q) for q in qs), rp.PaperTimeModel(np.full(robot.nv, 2.5)), cycle=True)
    assert use_compiled(Evaluator(task), "auto")
    reach = robot.chain.reach
    X = np.zeros((80, 6))
    X[:, :3] = rng.uniform(-0.08 * reach, 0.08 * reach, (80, 3))
    X[:, 3:] = rng.uniform(-0.05, 0.05, (80, 3))
    X[0] = 0.0
    ref = _compare(task, X, "auto")
    flagged = run_kernel(Evaluator(task), X, robot.branch_names)[-1]
    assert ref.reachable.sum() >= 40
    # singular or limit cells may go back; the rest must not
    assert flagged[ref.reachable].mean() <= 0.1, flagged[ref.reachable].mean()


def test_the_status_joint_limit_matches_numpy():
    """The IRB 2400: bases where every pose has an IK solution but none within the joint limits are
    ``joint limit`` on the numpy path; the core must say the same, not ``unreachable``."""
    task = rp.load_task(task_path("abb_irb2400_floor"))
    rng = np.random.default_rng(0)
    X = np.tile(vector_from_pose(task.base), (1500, 1))
    X[:, :2] += rng.uniform(-0.8, 0.8, (1500, 2))
    ref = Evaluator(task).evaluate_many(X, compiled=False)
    assert (ref.status == "joint limit").sum() >= 50
    fast = Evaluator(task).evaluate_many(X, compiled=True)
    np.testing.assert_array_equal(fast.status, ref.status)


@pytest.mark.parametrize(("name", "branch"), [("s800_paper", "back-up-noflip"), ("abb_irb2400_floor", "sp-ep-wp")])
def test_the_status_joint_limit_of_one_branch_matches_numpy(name, branch):
    """One named branch (the numpy path's unchecked fast mode: every closed-form solution on the branch counts):
    the same ``joint limit`` and ``unreachable`` bases as the numpy path, on two robots."""
    task = rp.load_task(task_path(name))
    rng = np.random.default_rng(0)
    X = np.tile(vector_from_pose(task.base), (1500, 1))
    X[:, :2] += rng.uniform(-0.8, 0.8, (1500, 2))
    ref = Evaluator(task).evaluate_many(X, branch=branch, compiled=False)
    assert (ref.status == "joint limit").sum() >= 100
    assert (ref.status == "unreachable").sum() >= 100
    fast = Evaluator(task).evaluate_many(X, branch=branch, compiled=True)
    np.testing.assert_array_equal(fast.status, ref.status)


def test_winding_lanes_are_chosen_in_the_kernel():
    """The IRB 2400 cycle: J4/J6 wind over the cycle at many cells (the true-cost programme), none handed back."""
    task = rp.load_task(task_path("abb_irb2400_floor"))
    ev = Evaluator(task)
    X = random_bases(task, 300, 7, 0.4)
    # the numpy path's own count of cells with a winding lane (wraps.along_path's ``failed``)
    R, p = targets_in_base(task, X)
    sols = ev._solve(R, p, None)
    c = candidates(task.robot, ev.lanes, sols.u, sols.valid)
    winding = np.zeros(len(X), dtype=bool)
    for label in range(len(task.robot.branch_names)):
        allowed = c.ok & (sols.branch == label)
        sel = along_path(c, task.time_model, task.moves, argmax_short(allowed, 2))
        winding |= allowed.any(axis=2).all(axis=1) & sel.failed.any(axis=1)
    assert winding.sum() >= 10
    flagged = run_kernel(ev, X, task.robot.branch_names)[-1]
    assert not flagged[winding].any()
    _compare(task, X, "auto")


def _many_poses(task, n: int, cycle: bool, seed: int = 5):
    q0 = rp.evaluate(task).q[0]
    rng = np.random.default_rng(seed)
    robot = task.robot
    poses = [task.base * robot.tip_pose(q0 + rng.uniform(-0.6, 0.6, robot.nv)) for _ in range(n)]
    return dataclasses.replace(task, poses=tuple(poses), cycle=cycle)


@pytest.mark.parametrize("cycle", [False, True])
def test_many_pose_task_matches_numpy(cycle):
    """Eight poses (open and cyclic): the lanes' wraps chosen over several moves."""
    task = _many_poses(rp.load_task(task_path("s800_paper")), 8, cycle)
    X = random_bases(task, 200, 2, span=0.05)
    ref = _compare(task, X, "auto")
    assert ref.reachable.sum() > 50


def test_the_gate_and_the_default():
    s800 = Evaluator(rp.load_task(task_path("s800_paper")))
    assert use_compiled(s800, "auto") and use_compiled(s800, "front-up-flip")
    assert not use_compiled(s800, "mixed")
    assert GATED < set(TASKS)
    assert not use_compiled(Evaluator(rp.load_task(task_path("s800_fanuc"))), "auto")  # its time model
    assert use_compiled(Evaluator(rp.load_task(task_path("ur5_cycle"))), "auto")
    # the default takes the core for a map-sized batch (numba loaded), the numpy path for an optimizer's
    # few bases and with compiled=False (numba not even imported), and so with ROBOT_PLACEMENT_COMPILED=0,
    # the switch for the command line
    path = str(task_path("s800_paper"))
    code = "import robot_placement as rp, sys, numpy as np\n"
    code += "from robot_placement.evaluation.evaluator import COMPILED_MIN_BASES as n\n"
    code += f"task = rp.load_task({path!r})\n"
    code += "rp.evaluate_many(task, np.zeros((n, 6)), compiled=False)\n"
    code += "rp.evaluate_many(task, np.zeros((n - 1, 6)))\n"
    code += "print('numba' in sys.modules)\n"
    code += "rp.evaluate_many(task, np.zeros((n, 6)))\n"
    code += "print('numba' in sys.modules)"
    for env, loaded in (("1", ["False", "True"]), ("0", ["False", "False"])):
        environ = {**os.environ, "ROBOT_PLACEMENT_COMPILED": env}
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=environ)
        assert out.stdout.split() == loaded
    # a long program's smaller batch from COMPILED_MIN_BASE_POSES bases x poses; the shipped tasks stay below
    from robot_placement.evaluation.evaluator import COMPILED_MIN_BASE_POSES, default_compiled

    assert default_compiled(128, COMPILED_MIN_BASE_POSES // 128) and not default_compiled(128, 4)
    assert not default_compiled(255, COMPILED_MIN_BASE_POSES // 256)
    assert max(len(rp.load_task(task_path(name)).poses) for name in TASKS) * 256 < COMPILED_MIN_BASE_POSES


def test_concurrent_callers_get_their_own_answers():
    task = rp.load_task(task_path("s800_paper"))
    Xs = [random_bases(task, 400, s, 0.4) for s in (11, 12, 13)]
    serial = [Evaluator(task).evaluate_many(X).time for X in Xs]
    got = [None] * len(Xs)

    def run(i):
        got[i] = Evaluator(task).evaluate_many(Xs[i]).time

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(Xs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(got, serial, strict=True):
        np.testing.assert_array_equal(a, b)
