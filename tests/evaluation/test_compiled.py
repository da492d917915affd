"""The compiled evaluation core against the numpy path (the reference): the same answers to 1e-12 s."""

import dataclasses
import subprocess
import sys
import threading

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.compiled import use_compiled
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.paper import task_path

FIELDS = ("reachable", "branch", "pose_branches", "limiting_joint", "singular")


def _bases(task, M: int, seed: int) -> np.ndarray:
    """M random base vectors inside the task's bounds (x, y, z free; a small random rotation)."""
    rng = np.random.default_rng(seed)
    X = np.zeros((M, 6))
    for j, dof in enumerate("xyz"):
        lo, hi = task.bounds.get(dof, (-0.5, 0.5))
        X[:, j] = rng.uniform(lo, hi, M)
    X[:, 3:] = rng.uniform(-0.2, 0.2, (M, 3))
    return X


def _assert_same(fast, ref, scale: float):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    for name in ("time", "move_times", "branch_times"):
        a, b = getattr(fast, name), getattr(ref, name)
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b), err_msg=name)
        fin = np.isfinite(b)
        assert np.all(np.abs(a[fin] - b[fin]) <= 1e-12 * max(scale, 1.0)), name


def _many_poses(task, n: int, cycle: bool, seed: int = 5):
    q0 = rp.evaluate(task).q[0]
    rng = np.random.default_rng(seed)
    robot = task.robot
    poses = [task.base * robot.tip_pose(q0 + rng.uniform(-0.6, 0.6, robot.nv)) for _ in range(n)]
    return dataclasses.replace(task, poses=tuple(poses), cycle=cycle)


@pytest.mark.parametrize("branch", ["auto", "front-up-noflip", "back-down-flip"])
def test_s800_paper_task_matches_numpy(branch):
    task = rp.load_task(task_path("s800_paper"))
    X = _bases(task, 500, 1)
    ev = Evaluator(task)
    assert use_compiled(ev, branch)
    fast = ev.evaluate_many(X, branch=branch, compiled=True)
    ref = Evaluator(task).evaluate_many(X, branch=branch, compiled=False)
    assert 10 < ref.reachable.sum() < len(X)  # both reachable and unreachable bases are compared
    _assert_same(fast, ref, float(np.nanmax(np.where(ref.reachable, ref.time, np.nan))))


@pytest.mark.parametrize("cycle", [False, True])
def test_many_pose_task_matches_numpy(cycle):
    """Eight poses (open and cyclic): the lanes' wraps chosen over several moves, some bases flagged."""
    task = _many_poses(rp.load_task(task_path("s800_paper")), 8, cycle)
    X = _bases(task, 300, 2) * np.array([0.1, 0.1, 0.1, 1, 1, 1])
    fast = Evaluator(task).evaluate_many(X, compiled=True)
    ref = Evaluator(task).evaluate_many(X, compiled=False)
    assert ref.reachable.sum() > 50
    _assert_same(fast, ref, float(np.nanmax(np.where(ref.reachable, ref.time, np.nan))))


def test_the_gate():
    s800 = Evaluator(rp.load_task(task_path("s800_paper")))
    assert use_compiled(s800, "auto")
    assert use_compiled(s800, "front-up-flip")
    assert not use_compiled(s800, "mixed")
    assert not use_compiled(Evaluator(rp.load_task(task_path("s800_fanuc"))), "auto")  # its time model
    assert not use_compiled(Evaluator(rp.load_task(task_path("ur5_cycle"))), "auto")  # UR family
    # the default is the numpy path (today's numbers bit for bit): numba is not even imported
    code = "import robot_placement as rp, sys, numpy as np\n"
    code += f"rp.evaluate_many(rp.load_task({str(task_path('s800_paper'))!r}), np.zeros((300, 6)))\n"
    code += "print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.strip() == "False"


def test_concurrent_callers_get_their_own_answers():
    task = rp.load_task(task_path("s800_paper"))
    Xs = [_bases(task, 400, s) for s in (11, 12, 13)]
    serial = [Evaluator(task).evaluate_many(X, compiled=True).time for X in Xs]
    got = [None] * len(Xs)

    def run(i):
        got[i] = Evaluator(task).evaluate_many(Xs[i], compiled=True).time

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(Xs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(got, serial, strict=True):
        np.testing.assert_array_equal(a, b)
