"""The default method ``auto`` and the notes on an optimum (issue 21): a faster branch, a flat yaw, a bound reached.

The references are brute-force grids of the task time (``evaluate_many`` on every branch) and the
time at bases the test moves itself, not the optimizer's own output.
"""

from __future__ import annotations

import numpy as np
import pytest

from robot_placement.evaluation import evaluate_many
from robot_placement.files import read_yaml
from robot_placement.optimize import auto, optimize
from robot_placement.optimize.problem import Problem
from robot_placement.poses import MM, vector_from_pose
from robot_placement.task import load_task, task_from_dict

# a UR10 pick-and-place on the floor, as a user wrote it: minimax keeps the initial base's branch (5.52 s) while
# another branch reaches 4.56 s inside the box (the tool0 poses of four joint configurations at the origin)
UR10_PICK = {
    "robot": "ur10",
    "tip": "tool0",
    "poses": [
        {"xyz": [-190.077, -711.268, 589.765], "wpr": [153.193, 8.425, 161.381]},
        {"xyz": [-396.483, 598.894, 371.083], "wpr": [176.319, 6.665, 74.591]},
        {"xyz": [-458.629, 94.814, 1103.72], "wpr": [-102.639, 45.913, 44.791]},
        {"xyz": [64.752, 441.522, 978.989], "wpr": [-140.754, -2.467, -22.404]},
    ],
    "time_model": {"kind": "paper", "accel": [90, 90, 120, 180, 180, 180]},
    "branch": "auto",
    "base": {"free": ["x", "y"], "bounds": {"x": [-400, 400], "y": [-400, 400]}},
}


def _grid_best(task, n: int = 41) -> float:
    """The least task time [s] on an n x n grid of x, y over the task's bounds, the fastest branch at each point."""
    (xlo, xhi), (ylo, yhi) = task.bounds["x"], task.bounds["y"]
    u, v = np.meshgrid(np.linspace(xlo, xhi, n), np.linspace(ylo, yhi, n))
    X = np.zeros((n * n, 6))
    X[:, 0], X[:, 1] = u.ravel(), v.ravel()
    return float(np.min(evaluate_many(task, X, branch="auto").time))


@pytest.fixture(scope="module")
def pick():
    task = task_from_dict(UR10_PICK)
    return task, optimize(task), optimize(task, "minimax"), _grid_best(task)


def test_default_method_beats_the_initial_branch(pick):
    task, default, minimax, grid = pick
    assert default.requested_method == "auto" and default.method == "global"
    # the grid's best point is a feasible base: the default is at least as fast (its optimum lies between points)
    assert default.optimal.time <= grid * (1 + 1e-9)
    assert minimax.optimal.time > 1.1 * grid  # minimax alone stays on the initial base's branch, far slower


def test_explicit_minimax_names_the_faster_branch(pick):
    task, default, minimax, grid = pick
    [note] = [n for n in minimax.notes if n.startswith("branch ")]
    name, time = note.split()[1], float(note.split(": ")[1].split()[0])
    assert name in task.robot.branch_names and name != minimax.branch
    # the time quoted is that branch's, at a base inside the box: no better than the grid, well below minimax's
    assert grid * (1 - 1e-2) <= time < minimax.optimal.time


def _planar(**changes):
    spec = read_yaml("robot_placement/tasks/planar2_paper.yaml")
    spec["base"] = {k: v for k, v in spec["base"].items() if k != "bounds"} | changes.pop("base", {})
    return task_from_dict(spec | changes)


def test_optimum_on_a_bound_is_flagged():
    boxed = _planar(base={"bounds": {"x": [-50, 50], "y": [-50, 50]}})
    result = optimize(boxed)
    x = result.optimal.base_vector[0]
    assert x == pytest.approx(50 * MM, abs=1e-9)  # the optimum presses against x = 50 mm
    assert "x is at its bound 50 mm: a larger region may be faster (widen base.bounds.x)" in result.notes
    # reference: a grid over the box widened in x only has a faster point beyond the bound
    wide = _planar(base={"bounds": {"x": [-50, 150], "y": [-50, 50]}})
    assert _grid_best(wide) < result.optimal.time
    assert not any(n.startswith("y is at its bound") for n in result.notes)  # y is inside its bounds


def test_flat_yaw_is_one_optimum():
    task = load_task("robot_placement/tasks/ur10_ceiling.yaml")
    x0 = vector_from_pose(task.base)
    prob = Problem(task, x0, None)
    ev = prob.evaluate(x0[prob.free], "auto", gradient=True)
    assert [task.free[i] for i in auto.flat_dofs(prob, x0[prob.free], ev)] == ["r"]
    # independent check: turning the base's yaw across its bounds leaves the time as it is (q1 shifts by a constant)
    X = np.tile(x0, (5, 1))
    X[:, 5] = np.deg2rad([-90, -45, 0, 45, 90])
    t = evaluate_many(task, X, branch=ev.branch).time
    assert np.ptp(t) <= 1e-9 * ev.time
    # two optima that differ in the yaw only are one; a different x is another
    same = [prob.evaluate(np.array([x0[0], x0[1], r]), ev.branch) for r in np.deg2rad([0, 60])]
    other = prob.evaluate(np.array([x0[0] + 0.1, x0[1], 0.0]), ev.branch)
    assert len(auto.distinct_optima([*same, other], prob.free, [2])) == 2
    assert len(auto.distinct_optima([*same, other], prob.free, [])) == 3
    assert auto.flat_note(prob, [2]).startswith("r (yaw) does not change the time")


def test_auto_without_bounds_tries_every_branch():
    result = optimize(_planar(branch="auto"))
    assert result.requested_method == "auto" and result.method == "minimax"
    # reference: minimax from the initial base with the task fixed to each branch in turn
    times = [optimize(_planar(branch=name), "minimax").optimal.time for name in ("up", "down")]
    assert result.optimal.time <= min(times) * (1 + 1e-6)


def test_auto_in_the_cli_json(capsys):
    from robot_placement.cli import main

    assert main(["optimize", "robot_placement/tasks/planar2_paper.yaml", "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "global" and out["requested_method"] == "auto"
    assert out["optimal"]["time"] == pytest.approx(0.7383, abs=5e-5)  # the paper planar task's optimum, as documented
    assert abs(out["optimal"]["base"]["xyz"][0]) <= 250
