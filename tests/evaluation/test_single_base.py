"""One base's evaluation (single-branch options stacked as the rows of one batch) against the batched path.

``Evaluator.evaluate`` at one base runs the single-branch options of ``auto`` as the rows of one batch
(``Evaluator._stacked``); ``evaluate_many`` at several bases runs them one option at a time. Both must give
the same floats, bit for bit, on every shipped task.
"""

from __future__ import annotations

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import MIXED, Evaluator, targets_in_base
from robot_placement.evaluation.wraps import candidates
from robot_placement.exceptions import UnreachableError
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

FAST_TASKS = ("abb_irb2400_floor", "planar2_paper", "s800_fanuc", "s800_paper", "ur10_ceiling", "ur5_cycle")
BASES = 6


def _bases(task, seed: int) -> np.ndarray:
    """Random bases around the task's own, a tenth of its distance to the first pose apart (some unreachable)."""
    rng = np.random.default_rng(seed)
    x = vector_from_pose(task.base)
    scale = 0.1 * float(np.linalg.norm(task.poses[0].translation - x[:3]))
    step = np.array([scale, scale, 0.0 if task.planar else scale, 0.0, 0.0, 0.3])
    return x + rng.uniform(-1, 1, size=(BASES, 6)) * step


@pytest.mark.parametrize("name", FAST_TASKS)
def test_evaluate_equals_evaluate_many_rows(name):
    task = rp.load_task(task_path(name))
    X = _bases(task, 18)
    many = rp.evaluate_many(task, X, branch="auto", compiled=False)  # the numpy path: the same stages, bit for bit
    ev = Evaluator(task)
    reached = 0
    for m, x in enumerate(X):
        try:
            one = ev.evaluate(x, branch="auto")
        except UnreachableError:
            assert not np.isfinite(many.time[m])
            continue
        reached += 1
        assert one.time == many.time[m]
        assert one.branch == many.branch[m]
        assert list(one.pose_branches) == list(many.pose_branches[m])
        np.testing.assert_array_equal([mv.time for mv in one.moves], many.move_times[m])
        np.testing.assert_array_equal([mv.limiting_joint for mv in one.moves], many.limiting_joint[m])
        assert bool(one.singular_poses) == many.singular[m]
        for col, b in enumerate(many.branch_names):
            assert one.branch_times.get(b, np.inf) == many.branch_times[m, col]
    assert reached > 0


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "abb_irb2400_floor"])
def test_stacked_options_equal_each_option_alone(name):
    """The stacked rows against ``_option`` called once per branch on the one base, every field bit for bit."""
    task = rp.load_task(task_path(name))
    ev = Evaluator(task)
    names = task.robot.branch_names
    labels = [*range(len(names)), None]
    for x in _bases(task, 5):
        R, p = targets_in_base(task, x[None])
        sols = ev._solve(R, p, None)
        c = candidates(task.robot, ev.lanes, sols.u, sols.valid)
        stacked = ev._stacked(c, sols, labels, labels[:-1], R, p)
        alone = [ev._option(c, sols, label, R, p) for label in labels]
        for a, b in zip(stacked, alone, strict=True):
            for field in ("time", "q", "labels", "singular", "suspect"):
                np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
                assert getattr(a, field).shape == getattr(b, field).shape
        assert MIXED not in names
