"""``map --branch`` (issue 21): the task's branch by default (auto: the fastest at each point), the legend says which.

References: the reachable share of every single branch, and of any branch, on the same grid, from
``evaluate_many`` called directly.
"""

import matplotlib

matplotlib.use("Agg")

import json  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robot_placement.cli import main  # noqa: E402
from robot_placement.evaluation import evaluate, evaluate_many  # noqa: E402
from robot_placement.maps import time_map  # noqa: E402
from robot_placement.paper import task_path  # noqa: E402
from robot_placement.poses import MM, vector_from_pose  # noqa: E402
from robot_placement.task import load_task  # noqa: E402
from robot_placement.views.plots import plot_time_map  # noqa: E402
from tests.optimize.test_auto import UR10_PICK  # noqa: E402

UR10 = str(task_path("ur10_ceiling"))
N = 9


def _grid(task):
    u = np.linspace(-400 * MM, 400 * MM, N)
    X = np.tile(vector_from_pose(task.base), (N * N, 1))
    X[:, 0], X[:, 1] = np.tile(u, N), np.repeat(u, N)
    return X


def _percent(line: str) -> int:
    return int(line.split(" % reachable")[0].rsplit(" ", 1)[1])


def test_default_map_is_the_fastest_branch_per_point(capsys, tmp_path):
    path = tmp_path / "pick.yaml"
    path.write_text(json.dumps(UR10_PICK))  # YAML is a superset of JSON
    task = load_task(path)
    X = _grid(task)
    any_branch = np.mean(np.isfinite(evaluate_many(task, X, branch="auto").time))
    initial = evaluate(task).branch
    single = {b: np.mean(np.isfinite(evaluate_many(task, X, branch=b).time)) for b in task.robot.branch_names}
    assert any_branch > 2 * single[initial]  # the initial base's branch reaches a small part of the box
    assert main(["map", str(path), "--n", str(N), "--out", str(tmp_path / "m.png")]) == 0
    line = capsys.readouterr().out
    assert "branch auto (the fastest at each point)" in line
    assert _percent(line) == round(100 * any_branch)
    assert main(["map", str(path), "--n", str(N), "--branch", initial, "--out", str(tmp_path / "b.png")]) == 0
    line = capsys.readouterr().out
    assert f"branch {initial}," in line and _percent(line) == round(100 * single[initial])


def test_unknown_branch_is_one_line(capsys, tmp_path):
    assert main(["map", UR10, "--n", "3", "--branch", "sp-ep-wx", "--out", str(tmp_path / "m.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--branch 'sp-ep-wx' is not a branch of ur10; did you mean 'sp-ep-wp'" in err


def test_legend_names_the_branch_and_marks_the_initial_base():
    task = load_task(UR10)
    tmap = time_map(task, n=5, branch="auto")
    ax = plot_time_map(tmap).axes[0]
    assert "branch auto (the fastest at each point)" in ax.get_title()
    [square] = [line for line in ax.get_lines() if line.get_label() == "initial base"]
    x0 = vector_from_pose(task.base)
    assert square.get_xdata()[0] == pytest.approx(x0[0] / MM) and square.get_ydata()[0] == pytest.approx(x0[1] / MM)
