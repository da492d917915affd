"""``auto`` on a redundant arm: the seeds' screened evaluation (Evaluator.redundancy_screen, optimize/auto.py).

Reference: the exact evaluation of the same bases (the redundancy stage's fine round and exact finish, tested against
a brute force over q7 in tests/evaluation/test_redundancy_panda.py). The screen stops the arm angles' polish after
the coarse round and skips the finish, each of which only takes a decrease: its times are upper bounds of the exact
ones, on the same bases reached.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.objective import Evaluator
from robot_placement.optimize import auto
from robot_placement.optimize.global_ import _polish_starts
from robot_placement.optimize.problem import Problem
from robot_placement.poses import vector_from_pose
from robot_placement.task import load_task

TASKS = Path(rp.__file__).resolve().parent / "tasks"


@pytest.fixture(scope="module")
def panda():
    return load_task(TASKS / "panda_floor.yaml")


def _bases(n: int) -> np.ndarray:
    """n random bases inside panda_floor's bounds (x, y in +-0.1 m, yaw in +-30 deg)."""
    rng = np.random.default_rng(4)
    X = np.zeros((n, 6))
    X[:, 0], X[:, 1], X[:, 5] = rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n), rng.uniform(-0.5, 0.5, n)
    return X


def test_screened_times_are_upper_bounds_of_the_exact_ones(panda):
    X = _bases(6)
    ev = Evaluator(panda)
    exact = ev.evaluate_many(X, branch="auto", every_branch=True).branch_times
    ev.redundancy_screen = True
    screened = ev.evaluate_many(X, branch="auto", every_branch=True).branch_times
    assert np.array_equal(np.isfinite(exact), np.isfinite(screened))  # the same bases and branches reached
    ok = np.isfinite(exact)
    assert ok.sum() >= 6
    assert np.all(screened[ok] >= exact[ok] * (1 - 1e-12))
    # coarse, not wrong: within a few percent of the exact time (measured: 0.03-0.3 % on average, 5.5 % at most)
    assert np.all(screened[ok] <= exact[ok] * 1.1)
    assert np.any(screened[ok] > exact[ok] * (1 + 1e-9))  # the screen skips work that changes the times


def test_seed_scores_leave_the_evaluator_exact(panda):
    """The global method's seed scores set the screen only for themselves: the problem's evaluations after are exact."""
    prob = Problem(panda, vector_from_pose(panda.base), None)
    options = auto.auto_global(prob)
    assert options.screen_seeds
    starts = _polish_starts(prob, _bases(5)[:, [0, 1, 5]], panda.robot.branch_names, options)
    assert starts and not prob.evaluator.redundancy_screen
    x = _bases(1)[0]
    assert prob.evaluator.evaluate(x).time == Evaluator(panda).evaluate(x).time
