"""The cell on the compiled core (evaluation/cell_compiled.py) against the numpy path, the reference.

The same bases evaluated both ways: the statuses (reachable, collides, joint limit, unreachable), the branches
and the limiting joints equal, the times and move times to rounding (1e-12 of the time), with the poses checked
and with the paths checked, for ``auto`` and for one named branch.
"""

from __future__ import annotations

import numpy as np
import pytest

from robot_placement.evaluation import Evaluator
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec

pytest.importorskip("numba")


def _bases(task, rng: np.random.Generator, n: int) -> np.ndarray:
    """Bases over the task's region: upright and rotated ones (x, y, z, w, p, r) [m, rad], shape (n, 6)."""
    lo = np.array([task.bounds[d][0] for d in "xyz"])
    hi = np.array([task.bounds[d][1] for d in "xyz"])
    X = np.zeros((n, 6))
    X[:, :3] = rng.uniform(lo, hi, (n, 3))
    X[n // 2 :, 3:] = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], (n - n // 2, 3))
    return X


@pytest.mark.parametrize(
    "name, paths", [("bpo24_liu2020_mazak_vtc20c_1", True), ("bpo24_whitman2020_3g3o_72", True),
                    ("bpo24_whitman2020_3g3o_72", False)],
)  # fmt: skip
def test_compiled_cell_gives_the_numpy_paths_answers(name, paths):
    task = task_from_dict(cobra_spec(COBRA / f"{name}.json", {"self": True, "paths": paths}, drop_missing_meshes=True))
    X = _bases(task, np.random.default_rng(7), 400)
    for branch in ("auto", task.robot.branch_names[0]):
        got = Evaluator(task).evaluate_many(X, branch=branch, compiled=True)
        ref = Evaluator(task).evaluate_many(X, branch=branch, compiled=False)
        np.testing.assert_array_equal(got.status, ref.status)
        assert (ref.status == "reachable").any() and (ref.status == "collides").any()  # the test sees both
        np.testing.assert_array_equal(got.branch, ref.branch)
        np.testing.assert_array_equal(got.pose_branches, ref.pose_branches)
        np.testing.assert_array_equal(got.limiting_joint, ref.limiting_joint)
        ok = ref.reachable
        scale = float(np.max(ref.time[ok]))
        np.testing.assert_allclose(got.time[ok], ref.time[ok], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(got.move_times[ok], ref.move_times[ok], rtol=0, atol=1e-12 * scale)
        finite = np.isfinite(ref.branch_times)
        np.testing.assert_array_equal(np.isfinite(got.branch_times), finite)
        np.testing.assert_allclose(got.branch_times[finite], ref.branch_times[finite], rtol=0, atol=1e-12 * scale)
