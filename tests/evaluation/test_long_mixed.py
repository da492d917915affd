"""One base's ``mixed`` evaluation of a long program, its choice from the compiled kernel (evaluation/long_mixed.py).

References, built here: the numpy path (an evaluator with ``ROBOT_PLACEMENT_COMPILED=0``; ``evaluate_many(...,
compiled=False)`` takes the kernel's choice on its own candidates too), which must give the same configurations
bit for bit, the same branches
and times to 1e-12 s; and, independently, the least task time over every IK solution of every pose (each
checked by Pinocchio's FK here) and every in-limit 2-pi wrap of every joint, eq. 1-2 summed over the moves,
minimized over every combination by min-plus products along the chain. The task: 32 random poses of the UR5
(every joint +-360 deg but the elbow), where lanes wind, so the numpy path runs its programme over every
combination. The kernel compiles once per machine (numba's disk cache).
"""

import dataclasses
import functools
import subprocess
import sys

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation import evaluator as evaluator_module
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.evaluation.long_mixed import LONG_MIXED_POSES, LongMixed
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

from .mixed_reference import mixed_brute_force, numpy_evaluator

N_POSES = LONG_MIXED_POSES


@functools.cache
def _ur5_cell():
    return rp.load_task(task_path("ur5_cycle"))


def _long_task(n_poses: int, cycle: bool, seed: int = 3, one_branch: bool = False):
    """n random poses of the shipped UR5 cell, taught from configurations over the joints' whole range (elbow bent).

    ``one_branch``: only configurations on the branch of the first (so that ``auto`` has a branch for every pose).
    """
    task = _ur5_cell()
    robot = task.robot
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.urdf_lower, -2 * np.pi), np.minimum(robot.urdf_upper, 2 * np.pi)
    n = 16 * n_poses if one_branch else n_poses
    qs = rng.uniform(0.9 * lo, 0.9 * hi, (n, robot.nv))
    # the elbow bent (0.6 to 2.4 rad either way): every pose well inside the reach of the bases tried
    qs[:, 2] = rng.choice([-1.0, 1.0], n) * rng.uniform(0.6, 2.4, n)
    if one_branch:
        labels = robot.branch_index(qs)
        qs = qs[labels == labels[0]][:n_poses]
        assert len(qs) == n_poses
    poses = tuple(task.base * robot.tip_pose(q) for q in qs)
    return dataclasses.replace(task, poses=poses, cycle=cycle, branch="mixed", visit_order=None)


def _bases(task, M: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.tile(vector_from_pose(task.base), (M, 1))
    X[:, :3] += rng.uniform(-0.05, 0.05, (M, 3))
    X[:, 5] += rng.uniform(-0.3, 0.3, M)
    return X


def _assert_same(a, b, scale: float):
    """Two evaluations of one base: the same choice (q bit for bit), times to 1e-12 s, the same gradient."""
    np.testing.assert_array_equal(a.q, b.q)
    assert a.pose_branches == b.pose_branches
    assert a.singular_poses == b.singular_poses
    assert abs(a.time - b.time) <= 1e-12 * scale
    assert [m.limiting_joint for m in a.moves] == [m.limiting_joint for m in b.moves]
    for ma, mb in zip(a.moves, b.moves, strict=True):
        assert abs(ma.time - mb.time) <= 1e-12 * scale
    if b.gradient is not None:
        np.testing.assert_array_equal(a.gradient, b.gradient)  # from the same q and the same moves


@pytest.mark.parametrize("cycle", [False, True])
def test_long_mixed_matches_numpy_and_brute_force(cycle, monkeypatch):
    """32 poses of the UR5, open and closed: the numpy path's choice and gradient; the least over every combination."""
    task = _long_task(N_POSES, cycle)
    ev = Evaluator(task)
    assert ev._long_mixed().applies
    ref = numpy_evaluator(task, monkeypatch)
    used, fallbacks = [], []
    real_options, real_wraps = LongMixed.options, evaluator_module.select_wraps

    def options(self, *args):
        out, done = real_options(self, *args)
        used.append(bool(done.all()))
        return out, done

    def wraps(*args):
        fallbacks.append(1)
        return real_wraps(*args)

    monkeypatch.setattr(LongMixed, "options", options)
    monkeypatch.setattr(evaluator_module, "select_wraps", wraps)
    X = _bases(task, 3, seed=int(cycle))
    reached = 0
    for m, x in enumerate(X):
        try:
            want = ref.evaluate(x, gradient=True, branch="mixed")
        except rp.UnreachableError:
            with pytest.raises(rp.UnreachableError):
                ev.evaluate(x, gradient=True, branch="mixed")
            continue
        reached += 1
        got = ev.evaluate(x, gradient=True, branch="mixed")
        _assert_same(got, want, want.time)
        if m == 0:  # the batched numpy path, and the brute force
            many = Evaluator(task).evaluate_many(x[None], branch="mixed", compiled=False)
            assert abs(many.time[0] - got.time) <= 1e-12 * want.time
            assert tuple(many.pose_branches[0]) == got.pose_branches
        if m < 2:
            best = mixed_brute_force(task, x)
            assert abs(got.time - best) <= 1e-12 * best, (got.time, best)
    assert reached >= 2
    assert sum(used) >= reached - 1  # the kernel decided (the comparison is not the numpy path twice)
    assert len(fallbacks) >= 2  # and the numpy path ran its programme over every combination (winding lanes)


def test_auto_notes_the_same_mixed_time(monkeypatch):
    """``auto`` at one base of a long program: the same branch, time and mixed note as the numpy path."""
    task = dataclasses.replace(_long_task(N_POSES, True, seed=2, one_branch=True), branch="auto")
    ev, ref = Evaluator(task), numpy_evaluator(task, monkeypatch)
    used = []
    real_options = LongMixed.options

    def options(self, *args):
        out, done = real_options(self, *args)
        used.append(bool(done.all()))
        return out, done

    monkeypatch.setattr(LongMixed, "options", options)
    for x in _bases(task, 3, seed=5):
        try:
            want = ref.evaluate(x, gradient=True)
        except rp.UnreachableError:
            continue
        got = ev.evaluate(x, gradient=True)
        assert got.branch == want.branch
        _assert_same(got, want, want.time)
        assert (got.mixed_time is None) == (want.mixed_time is None)
        if want.mixed_time is not None:
            assert abs(got.mixed_time - want.mixed_time) <= 1e-12 * want.mixed_time
    assert any(used)  # auto's mixed option took the kernel's choice


def test_the_rule_reads_the_task_alone(monkeypatch):
    """From LONG_MIXED_POSES poses where the compiled mixed core applies; not below, not switched off."""
    assert LongMixed(Evaluator(_long_task(N_POSES, False)), "ROBOT_PLACEMENT_COMPILED").applies
    assert not LongMixed(Evaluator(_long_task(N_POSES - 1, False)), "ROBOT_PLACEMENT_COMPILED").applies
    fanuc = rp.load_task(task_path("s800_fanuc"))  # another time model: the numpy path
    long_fanuc = dataclasses.replace(fanuc, poses=fanuc.poses * (N_POSES // len(fanuc.poses) + 1), visit_order=None)
    assert not Evaluator(long_fanuc)._long_mixed().applies
    monkeypatch.setenv("ROBOT_PLACEMENT_COMPILED", "0")
    assert not Evaluator(_long_task(N_POSES, False))._long_mixed().applies


def test_short_tasks_and_the_cli_do_not_load_numba(tmp_path):
    """Every shipped task evaluated at one base, mixed and auto, and the CLI's evaluate: numba never imported."""
    code = (
        "import sys, dataclasses\n"
        "import robot_placement as rp\n"
        "from robot_placement.paper import task_path\n"
        "for name in ('ur5_cycle', 'ur10_ceiling', 's800_paper', 'abb_irb2400_floor'):\n"
        "    t = rp.load_task(task_path(name))\n"
        "    for b in ('mixed', 'auto'):\n"
        "        rp.evaluate(dataclasses.replace(t, branch=b), gradient=True)\n"
        "from robot_placement.cli import main\n"
        "assert main(['evaluate', str(task_path('ur5_cycle')), '--json']) == 0\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
