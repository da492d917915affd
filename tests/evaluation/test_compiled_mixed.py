"""The compiled ``mixed`` core against the numpy path and against a brute force over every combination.

The reference is ``evaluate_many(..., branch="mixed", compiled=False)`` (the numpy stages: the bound Viterbi,
the lanes' programmes, ``exact_mixed``), computed in the test; and, independently, the least task time over
every IK solution of every pose and every in-limit 2-pi wrap of every joint, from the solver's solutions (each
checked by Pinocchio's FK here) and eq. 1-2 summed over the moves, minimized over all combinations by a
min-plus product along the chain (exactly the minimum over every combination). Arms whose joints span more
than 360 deg (the UR5: every joint +-360 but the elbow; the IRB 2400: J6 +-400; vendor KUKA and FANUC
wrists), open and closed. The kernel compiles once per machine (numba's disk cache).
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation import evaluator as evaluator_module
from robot_placement.evaluation import selection
from robot_placement.evaluation.compiled_mixed import run_mixed_kernel, use_compiled_mixed
from robot_placement.evaluation.evaluator import COMPILED_MIN_BASES, Evaluator
from robot_placement.evaluation.wraps import along_path, candidates
from robot_placement.paper import task_path
from robot_placement.poses import targets_in_base, vector_from_pose

from ..optimize.scale_tasks import scale_task
from .bases import random_bases
from .mixed_reference import mixed_brute_force

FIELDS = ("reachable", "branch", "pose_branches", "limiting_joint", "singular", "status")
GATED = ("abb_irb2400_floor", "planar2_paper", "s800_paper", "ur10_ceiling", "ur5_cycle")
VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"


def _assert_same(fast, ref):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    assert fast.branch_times.shape == ref.branch_times.shape == (len(ref.time), 0)
    scale = max(float(np.max(ref.time[ref.reachable], initial=1.0)), 1.0)
    for name in ("time", "move_times"):
        a, b = getattr(fast, name), getattr(ref, name)
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b), err_msg=name)
        fin = np.isfinite(b)
        assert np.all(np.abs(a[fin] - b[fin]) <= 1e-12 * scale), (name, np.max(np.abs(a[fin] - b[fin]), initial=0))


def _compare(task, X):
    """The compiled mixed core against the numpy path; returns the reference and the kernel's flagged bases."""
    ev = Evaluator(task)
    assert use_compiled_mixed(ev)
    fast = ev.evaluate_many(X, branch="mixed", compiled=True)
    ref = Evaluator(task).evaluate_many(X, branch="mixed", compiled=False)
    _assert_same(fast, ref)
    return ref, run_mixed_kernel(Evaluator(task), X)[4]


def _winding(task, X) -> np.ndarray:
    """Bases where a lane winds along the numpy path's bound Viterbi slots (``exact_mixed`` has to search)."""
    ev = Evaluator(task)
    R, p = targets_in_base(task, X)
    sols = ev._solve(R, p, None)
    c = candidates(task.robot, ev.lanes, sols.u, sols.valid)
    costs = selection.bound_costs(c, task.time_model, task.moves, c.ok)
    slots = selection.best_slots(costs, task.moves, c.ok, sols.branch)
    sel = along_path(c, task.time_model, task.moves, slots)
    return c.ok.any(axis=2).all(axis=1) & sel.failed.any(axis=1)


@pytest.mark.parametrize("name", GATED)
def test_shipped_tasks_match_numpy(name):
    """Every shipped task the core evaluates, open and closed, at random bases: the numpy path's answers."""
    task = rp.load_task(task_path(name))
    reached = 0
    for cycle in (task.cycle, not task.cycle):
        t = dataclasses.replace(task, cycle=cycle)
        X = random_bases(t, 150, 3 + cycle, span=0.15 if task.planar else 0.4)
        ref, flagged = _compare(t, X)
        reached += int(ref.reachable.sum())
        assert flagged.sum() <= 0.1 * len(X)  # the kernel decides (the comparison is not the numpy path twice)
    assert reached > 50


def _wide_task(source: str, n_poses: int, cycle: bool, seed: int):
    """n random poses of an arm with wide joints, taught from configurations over its whole range."""
    if source.endswith(".urdf"):
        robot = rp.load_robot(str(VENDOR / source))
        task = rp.Task(robot, (robot.tip_pose(np.zeros(robot.nv)),) * 2, rp.PaperTimeModel(np.full(robot.nv, 2.6)))
    else:
        task = rp.load_task(task_path(source))
        robot = task.robot
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.urdf_lower, -2 * np.pi), np.minimum(robot.urdf_upper, 2 * np.pi)
    qs = rng.uniform(0.9 * lo, 0.9 * hi, (n_poses, robot.nv))
    return dataclasses.replace(task, poses=tuple(task.base * robot.tip_pose(q) for q in qs), cycle=cycle)


@pytest.mark.parametrize(
    "source, n_poses, cycle",
    [
        ("ur5_cycle", 3, True),
        ("ur5_cycle", 4, False),
        ("ur10_ceiling", 4, True),
        ("abb_irb2400_floor", 3, True),
        ("kuka_kr6r900sixx.urdf", 4, True),
        ("fanuc_m20ia.urdf", 3, False),
        ("ur5.urdf", 3, True),  # the vendor description: handed back at every base (its FK errors, 1e-10 m)
    ],
)
def test_random_cycles_on_wide_arms_match_numpy_and_brute_force(source, n_poses, cycle):
    """Random cycles where lanes wind: the numpy path's answers, and the least over every combination."""
    task = _wide_task(source, n_poses, cycle, seed=n_poses)
    X = random_bases(task, 200, 0, 0.3)
    ref, flagged = _compare(task, X)
    assert ref.reachable.sum() >= 40
    winding = _winding(task, X)
    if cycle and source in ("ur5_cycle", "ur10_ceiling"):
        assert winding.sum() >= 10  # exact_mixed's search is exercised, and decided in the kernel
        assert flagged[winding].mean() < 0.2
    # the brute force at a few bases: winding ones the kernel decided, ones it handed back (where the numpy
    # path may run its full programme over every combination), reachable and unreachable ones
    picks = [np.nonzero(k)[0][:n] for k, n in ((winding & ~flagged, 4), (flagged & ref.reachable, 2))]
    picks += [np.nonzero(ref.reachable)[0][:1], np.nonzero(~ref.reachable)[0][:1]]
    for m in np.concatenate(picks):
        want = mixed_brute_force(task, X[m])
        assert np.isfinite(want) == ref.reachable[m]
        if np.isfinite(want):
            fast = Evaluator(task).evaluate_many(X[m : m + 1], branch="mixed", compiled=True)
            assert np.all(np.abs(fast.time - want) <= 1e-12 * max(want, 1.0)), (m, fast.time[0], want)


def test_many_winding_lanes_take_the_full_programme_in_the_kernel(monkeypatch):
    """A 12-pose UR10 cycle where more than three lanes wind at many bases: the programme over every combination.

    The numpy path runs ``select_wraps`` there (counted); the kernel runs the same programme (it hands back no
    more than a few bases), and both equal the brute force.
    """
    task = scale_task("ur10", 12, True, "mixed")
    rng = np.random.default_rng(1)
    X = np.tile(vector_from_pose(task.base), (8, 1))
    X[:, :2] += rng.uniform(-0.1, 0.1, (8, 2))
    calls = []
    real = evaluator_module.select_wraps

    def spy(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(evaluator_module, "select_wraps", spy)
    ref, flagged = _compare(task, X)
    assert len(calls) >= 2 + flagged.sum() and flagged.sum() <= 1  # the kernel ran the full programme
    assert ref.reachable.all()
    m = int(np.argmin(flagged))
    want = mixed_brute_force(task, X[m])
    fast = Evaluator(task).evaluate_many(X[m : m + 1], branch="mixed", compiled=True)
    assert abs(fast.time[0] - want) <= 1e-12 * want


def test_the_gate_and_the_default(monkeypatch):
    """Mixed takes the core where the compiled core applies, from COMPILED_MIN_BASES bases, unless switched off."""
    s800 = rp.load_task(task_path("s800_paper"))
    assert use_compiled_mixed(Evaluator(s800))
    assert not use_compiled_mixed(Evaluator(rp.load_task(task_path("s800_fanuc"))))  # its time model
    calls = []
    real = evaluator_module.evaluate_mixed_compiled

    def spy(ev, X, *args):
        calls.append(len(X))
        return real(ev, X, *args)

    monkeypatch.setattr(evaluator_module, "evaluate_mixed_compiled", spy)
    X = random_bases(s800, COMPILED_MIN_BASES, 1, 0.3)
    few = Evaluator(s800).evaluate_many(X[:-1], branch="mixed")
    assert calls == []
    many = Evaluator(s800).evaluate_many(X, branch="mixed")
    assert calls == [COMPILED_MIN_BASES]
    Evaluator(s800).evaluate_many(X, branch="auto")
    assert calls == [COMPILED_MIN_BASES]  # auto: the other core
    monkeypatch.setenv("ROBOT_PLACEMENT_COMPILED", "0")
    off = Evaluator(s800).evaluate_many(X, branch="mixed")
    assert calls == [COMPILED_MIN_BASES]
    _assert_same(many, off)
    np.testing.assert_array_equal(few.time, off.time[:-1])  # the numpy path does not depend on the batch
