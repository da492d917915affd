"""``maps.time_map()`` and the report's maps draw the task's branch (issue 21), as ``map`` does.

The task's ``branch: auto`` means the fastest branch at each cell. Reference: :func:`evaluate` called at
single cells (it takes the fastest branch of that base), and the initial base's branch, which reaches
a smaller part of the box (what the maps drew before).
"""

import matplotlib

matplotlib.use("Agg")

import re  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robot_placement import task_from_dict  # noqa: E402
from robot_placement.evaluation import evaluate, evaluate_many  # noqa: E402
from robot_placement.exceptions import UnreachableError  # noqa: E402
from robot_placement.maps import time_map  # noqa: E402
from robot_placement.optimize import optimize  # noqa: E402
from robot_placement.poses import pose_from_vector, vector_from_pose  # noqa: E402
from robot_placement.views.html_report import report_html  # noqa: E402
from tests.optimize.test_auto import UR10_PICK  # noqa: E402

N = 7


def _cell_times(task, tmap) -> np.ndarray:
    """The task time [s] at every cell of ``tmap`` from :func:`evaluate` at that one base (inf: unreachable)."""
    x0 = vector_from_pose(tmap.base)
    iu, iv = ("x", "y", "z", "w", "p", "r").index(tmap.axes[0]), ("x", "y", "z", "w", "p", "r").index(tmap.axes[1])
    out = np.empty((len(tmap.v), len(tmap.u)))
    for j, v in enumerate(tmap.v):
        for i, u in enumerate(tmap.u):
            x = x0.copy()
            x[iu], x[iv] = u, v
            try:
                out[j, i] = evaluate(task, pose_from_vector(x)).time
            except UnreachableError:
                out[j, i] = np.inf
    return out


@pytest.fixture(scope="module")
def pick():
    return task_from_dict(UR10_PICK)


def _initial_branch_share(task, tmap) -> float:
    """The reachable share of the grid on the initial base's branch alone."""
    x0 = vector_from_pose(tmap.base)
    X = np.tile(x0, (len(tmap.u) * len(tmap.v), 1))
    X[:, 0], X[:, 1] = np.tile(tmap.u, len(tmap.v)), np.repeat(tmap.v, len(tmap.u))
    return float(np.mean(np.isfinite(evaluate_many(task, X, branch=evaluate(task, tmap.base).branch).time)))


def test_library_map_draws_the_fastest_branch_per_cell(pick):
    tmap = time_map(pick, n=N, progress=False)  # the task's bounds, its initial base, its branch (auto)
    assert tmap.branch == "auto"
    ref = _cell_times(pick, tmap)
    assert np.array_equal(np.isfinite(ref), tmap.reachable)
    scale = float(np.min(ref))
    assert np.allclose(tmap.times[tmap.reachable], ref[tmap.reachable], rtol=0, atol=1e-9 * scale)
    assert tmap.reachable.mean() > _initial_branch_share(pick, tmap) + 0.2  # not the initial base's branch


def test_named_branch_task_maps_that_branch(pick):
    task = task_from_dict({**UR10_PICK, "branch": pick.robot.branch_names[0]})
    assert time_map(task, n=3, progress=False).branch == pick.robot.branch_names[0]


def test_report_maps_draw_the_task_branch_and_say_so(pick):
    result = optimize(pick, "minimax")
    page = report_html(pick, result, n=N, view=False)
    [text] = re.findall(r"<p class='muted'>\d+ x \d+ grid over base x-y[^<]*</p>", page)
    assert "branch auto (the fastest at each point)" in text
    share = int(re.search(r"(\d+) % of it reachable", text).group(1))
    ref = _cell_times(pick, time_map(pick, n=N, base=result.base, branch="auto", progress=False))
    assert share == round(100 * np.mean(np.isfinite(ref)))
