"""The cell on the command line: JSON keys, the text line, allow and SRDF pairs, exit 2 without a free base."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from robot_placement.cli import main
from robot_placement.collision import cell_of
from robot_placement.task import task_from_dict

POSES = [{"xyz": [1040, 0, 634], "wpr": [160, -90, 19]}, {"xyz": [1616, 0, 789], "wpr": [160, -90, 19]}]


def _write(tmp_path, **extra) -> str:
    spec = {
        "robot": "s800",
        "poses": POSES,
        "base": {"free": ["x", "y"], "bounds": {"x": [-300, 300], "y": [-300, 300]}},
    }
    spec.update(extra)
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(spec))
    return str(path)


def test_evaluate_json_has_poses_and_collision(tmp_path, capsys):
    obstacles = [{"name": "post", "cylinder": {"radius": 60, "length": 1500, "xyz": [700, 700, 750]}}]
    task = _write(tmp_path, obstacles=obstacles, collision={"clearance_mm": 10})
    assert main(["evaluate", task, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p["branch"] for p in out["poses"]] == [out["branch"]] * 2
    assert out["collision"]["free"] and out["collision"]["checked"] == "poses"
    assert out["collision"]["closest"][1] == "post"
    assert out["collision"]["min_clearance_mm"] == pytest.approx(min(p["clearance_mm"] for p in out["poses"]))
    assert "capsules" in out["collision"]["note"]
    # q: the URDF values in deg, those of the evaluation
    t = task_from_dict(yaml.safe_load(open(task)), name="cell")
    from robot_placement import evaluate

    np.testing.assert_allclose([p["q"] for p in out["poses"]], np.rad2deg(evaluate(t).q), atol=1e-5)
    assert main(["evaluate", task]) == 0
    assert "least clearance" in capsys.readouterr().out


def test_no_collision_free_base_exits_2_in_one_line(tmp_path, capsys):
    # a slab through both poses' tip: no configuration reaching them is free
    obstacles = [{"name": "slab", "box": {"size": [2000, 2000, 30], "xyz": [1300, 0, 700]}}]
    task = _write(tmp_path, obstacles=obstacles)
    assert main(["optimize", task, "--method", "global"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no collision-free base" in err and "'slab'" in err and "\n" not in err


def test_allow_and_srdf_pairs_are_not_checked(tmp_path):
    base = {"robot": "s800", "poses": POSES, "collision": {"self": True}}
    cell = cell_of(task_from_dict(base))
    pairs = {frozenset((cell.names[a], cell.names[b])) for a, b in cell.pairs}
    some = sorted(next(iter(pairs)))
    (tmp_path / "s800.srdf").write_text(
        f'<robot name="s800"><disable_collisions link1="{some[0]}" link2="{some[1]}" reason="Never"/></robot>'
    )
    srdf = cell_of(task_from_dict({**base, "collision": {"self": True, "srdf": "s800.srdf"}}, base_dir=tmp_path))
    assert {frozenset((srdf.names[a], srdf.names[b])) for a, b in srdf.pairs} == pairs - {frozenset(some)}
    allowed = cell_of(task_from_dict({**base, "collision": {"self": True, "allow": [some]}}))
    assert len(allowed.pairs) == len(cell.pairs) - 1
