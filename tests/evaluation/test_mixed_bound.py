"""The fast path's mixed bound (``SingleBase._mixed_bound``) is a lower bound of the exact mixed time.

``auto`` skips the mixed selection where the bound is not faster than the chosen branch by the note's gain, so a
bound above the mixed time would drop a mixed note. The reference here is the exact mixed selection of the
reference stages (``Evaluator._options`` with ``branch: mixed``, the exhaustive-DP answer), at random bases of the
shipped closed-form tasks, and with the trapezoid and ruckig time models.
"""

from __future__ import annotations

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.evaluation.results import MIXED
from robot_placement.files import read_yaml
from robot_placement.paper import task_path
from robot_placement.poses import targets_in_base, vector_from_pose
from robot_placement.task import task_from_dict


def _bounds_and_times(task, n: int, seed: int):
    """(bound, exact mixed time) [s] at the task's base and n - 1 random bases around it with every pose solved."""
    ev = Evaluator(task)
    single = ev._single_base()
    rng = np.random.default_rng(seed)
    x0 = vector_from_pose(task.base)
    scale = 0.3 * float(np.linalg.norm(task.poses[0].translation - x0[:3]))
    step = np.array([scale, scale, 0.0 if task.planar else scale, 0.0, 0.0, 0.6])
    out = []
    for x in np.vstack([x0, x0 + rng.uniform(-1, 1, (n - 1, 6)) * step]):
        R, p = targets_in_base(task, x[None])
        sols = ev._solve(R, p, None, checked=True)
        if not sols.valid[0].any(axis=1).all():
            continue
        bound = single._mixed_bound(*single._candidates(sols.u[0], sols.valid[0]))
        options, _ = ev._options(x[None], MIXED, compare_mixed=False)
        out.append((bound, float(options[MIXED].time[0])))
    return np.array(out)


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "ur10_ceiling", "abb_irb2400_floor", "planar2_paper"])
def test_bound_below_exact_mixed_time(name):
    r = _bounds_and_times(rp.load_task(task_path(name)), 10, 5)
    assert len(r) >= 5
    bound, exact = r.T
    finite = np.isfinite(exact)
    assert np.all(bound[finite] <= exact[finite] * (1 + 1e-12))
    assert np.all(bound[finite] >= 0.5 * exact[finite])  # a bound, not a constant


@pytest.mark.parametrize(
    "time_model",
    [
        {"kind": "trapezoid", "accel": 150, "velocity": 120},
        {"kind": "ruckig", "accel": 150, "velocity": 120, "jerk": 900},
    ],
)
def test_bound_with_other_time_models(time_model):
    task = task_from_dict({**read_yaml(task_path("ur5_cycle")), "time_model": time_model})
    bound, exact = _bounds_and_times(task, 6, 9).T
    finite = np.isfinite(exact)
    assert finite.any() and np.all(bound[finite] <= exact[finite] * (1 + 1e-12))
