"""The kernel's ``mixed`` choice on the numpy path's own candidates (evaluation/long_mixed.py, ``LongMixed.options``).

A long UR10 program (every joint +-360 deg: the wrist lanes that limit no move leave optima whose times are equal to
rounding, which the kernel's own IK, an ulp off the numpy path's, had to hand back) is decided by the kernel from the
numpy path's own solutions, limits and wraps, at one base and in batches, and on the compiled core's flagged bases.
References, built here: the numpy path with the compiled core switched off (``ROBOT_PLACEMENT_COMPILED=0``): the same
configurations bit for bit, the same statuses, branches and limiting joints, times to 1e-12 s; and, independently,
the least task time over every IK solution and every in-limit wrap (tests/evaluation/mixed_reference.py).
"""

import numpy as np
import pytest

from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.evaluation.long_mixed import LongMixed
from robot_placement.poses import BASE_DOFS, vector_from_pose

from ..optimize.scale_tasks import scale_task
from .mixed_reference import mixed_brute_force, numpy_evaluator

N_POSES = 32


def _bases(task, M: int, seed: int) -> np.ndarray:
    """M bases spread over the task's bounds (every pose reachable there, tests/optimize/scale_tasks.py)."""
    rng = np.random.default_rng(seed)
    X = np.tile(vector_from_pose(task.base), (M, 1))
    free = [BASE_DOFS.index(d) for d in task.free]
    X[:, free] = rng.uniform([task.bounds[d][0] for d in task.free], [task.bounds[d][1] for d in task.free])
    return X


def _spy(monkeypatch) -> list[np.ndarray]:
    """The rows LongMixed.options decided, per call."""
    done_rows, real = [], LongMixed.options

    def options(self, *args):
        out, done = real(self, *args)
        done_rows.append(done.copy())
        return out, done

    monkeypatch.setattr(LongMixed, "options", options)
    return done_rows


def _assert_same_many(a, b):
    np.testing.assert_array_equal(a.reachable, b.reachable)
    np.testing.assert_array_equal(a.limited, b.limited)
    np.testing.assert_array_equal(a.pose_branches, b.pose_branches)
    np.testing.assert_array_equal(a.limiting_joint, b.limiting_joint)
    ok = b.reachable
    scale = float(np.max(b.time[ok]))
    assert np.max(np.abs(a.time[ok] - b.time[ok])) <= 1e-12 * scale
    assert np.max(np.abs(a.move_times[ok] - b.move_times[ok])) <= 1e-12 * scale


@pytest.mark.parametrize("cycle", [False, True])
def test_winding_ur10_lanes_are_decided_by_the_kernel(cycle, monkeypatch):
    """One base at a time: the numpy path's configurations bit for bit, its gradient; the least over every choice."""
    task = scale_task("ur10", N_POSES, cycle, "mixed", seed=4)
    ev, ref = Evaluator(task), numpy_evaluator(task, monkeypatch)
    done = _spy(monkeypatch)
    for m, x in enumerate(_bases(task, 3, seed=int(cycle))):
        got, want = ev.evaluate(x, gradient=True), ref.evaluate(x, gradient=True)
        np.testing.assert_array_equal(got.q, want.q)
        assert got.pose_branches == want.pose_branches
        assert abs(got.time - want.time) <= 1e-12 * want.time
        assert [mv.limiting_joint for mv in got.moves] == [mv.limiting_joint for mv in want.moves]
        np.testing.assert_array_equal(got.gradient, want.gradient)
        if m == 0:
            best = mixed_brute_force(task, x)
            assert abs(got.time - best) <= 1e-12 * best, (got.time, best)
    # every base decided by the kernel: no near tie of the wrist lanes handed back to the numpy path
    assert len(done) == 3 and all(d.all() for d in done)


def test_batches_and_unreachable_rows_match_numpy(monkeypatch):
    """evaluate_many on the numpy path (the kernel's choice per row) and on the compiled core (its flagged rows
    decided so): the numpy path's statuses and numbers, bases out of reach included."""
    task = scale_task("ur10", N_POSES, True, "mixed", seed=5)
    X = _bases(task, 6, seed=7)
    X[4, :2] += 3.0  # out of reach
    X[5, 2] += 1.5
    ref = numpy_evaluator(task, monkeypatch).evaluate_many(X, branch="mixed", compiled=False)
    assert ref.reachable[:4].all() and not ref.reachable[4:].any()
    done = _spy(monkeypatch)
    ev = Evaluator(task)
    _assert_same_many(ev.evaluate_many(X, branch="mixed", compiled=False), ref)
    assert sum(int(d.sum()) for d in done) == 4  # the reachable rows, by the kernel
    _assert_same_many(ev.evaluate_many(X, branch="mixed", compiled=True), ref)
