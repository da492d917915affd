"""``poses`` in every evaluate/optimize JSON: q [deg] drives the tip to each pose (forward kinematics, independent)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robot_placement import load_task
from robot_placement.cli import main
from robot_placement.paper import task_path
from robot_placement.poses import pose_from_mm_deg


def _json(capsys, *argv) -> dict:
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def _check_poses(task, d: dict) -> None:
    """The JSON's q [deg] at the JSON's base reach every task pose (FK of the URDF model); the other fields agree."""
    poses = d["poses"]
    assert len(poses) == len(task.poses)
    base = pose_from_mm_deg(d["base"]["xyz"], d["base"]["wpr"])
    scale = task.robot.chain.reach
    singular = set(d.get("singular_poses", []))
    for k, (p, target) in enumerate(zip(poses, task.poses, strict=True)):
        assert set(p) == {"q", "branch", "singular", "clearance_mm"}
        assert p["clearance_mm"] is None  # no cell
        assert p["singular"] == (k + 1 in singular)
        want = d["pose_branches"][k] if d["branch"] == "mixed" else d["branch"]
        assert p["branch"] == want
        tip = base * task.robot.tip_pose(np.deg2rad(p["q"]))
        # q is rounded to 1e-6 deg in the JSON: the tip moves by at most reach * that
        tol = 10 * scale * np.deg2rad(1e-6) * len(p["q"])
        np.testing.assert_allclose(tip.translation, target.translation, atol=tol)
        if not task.planar:  # a planar task's poses are positions only
            np.testing.assert_allclose(tip.rotation, target.rotation, atol=10 * np.deg2rad(1e-6) * len(p["q"]))


@pytest.mark.parametrize("name", ["s800_paper", "ur10_ceiling", "planar2_paper"])
def test_evaluate_json_has_poses_without_a_cell(capsys, name):
    task = load_task(task_path(name))
    d = _json(capsys, "evaluate", str(task_path(name)), "--json")
    assert "collision" not in d
    _check_poses(task, d)


def test_optimize_json_has_poses_at_both_bases(capsys):
    task = load_task(task_path("s800_paper"))
    d = _json(capsys, "optimize", str(task_path("s800_paper")), "--method", "minimax", "--json")
    for key in ("initial", "optimal"):
        _check_poses(task, d[key])
