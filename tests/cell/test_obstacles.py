"""The task file's obstacles and collision block: units, defaults and one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_placement.exceptions import TaskError
from robot_placement.obstacles import NO_COLLISIONS, parse_collision, parse_obstacles
from robot_placement.task import task_from_dict

S800 = {
    "robot": "s800",
    "poses": [{"xyz": [1040, 0, 634], "wpr": [160, -90, 19]}, {"xyz": [1616, 0, 789], "wpr": [160, -90, 19]}],
}


def test_box_in_si_with_its_placement():
    (o,) = parse_obstacles(
        [{"name": "table", "box": {"size": [1200, 800, 40], "xyz": [900, 0, -20], "wpr": [0, 0, 90]}}]
    )
    assert o.size == pytest.approx((1.2, 0.8, 0.04))
    assert o.placement.translation == pytest.approx([0.9, 0.0, -0.02])
    # R = 90 deg about z: the box's x axis is the world's y
    assert o.placement.rotation[:, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    assert o.contains(np.array([0.9, 0.55, -0.02]))  # 550 mm along y: inside the 1200 mm side turned onto y
    assert not o.contains(np.array([1.4, 0.0, -0.02]))  # 500 mm along x: outside the 800 mm side


def test_collision_defaults_and_units():
    c = parse_collision({"self": True, "clearance_mm": 10, "paths": True, "allow": [["tool0", "part"]]})
    assert c.self_collision and c.paths and c.clearance == pytest.approx(0.01)
    assert c.path_step == pytest.approx(math.radians(1.0))
    assert c.allow == (("tool0", "part"),)
    assert parse_collision(None) == NO_COLLISIONS


def test_a_task_without_the_keys_checks_nothing():
    task = task_from_dict(S800)
    assert task.obstacles == () and task.collision == NO_COLLISIONS


@pytest.mark.parametrize(
    ("entry", "words"),
    [
        ({"name": "b", "box": {"size": [0, 10, 10]}}, r"obstacles\[0\]\.box\.size must be positive"),
        ({"name": "b", "box": {"size": [-5, 10, 10]}}, "must be positive"),
        ({"name": "b", "sphere": {"radius": float("nan")}}, "give a finite number"),
        ({"name": "b", "box": {"size": [10, 10, 10], "xyz": [0, float("nan"), 0]}}, "xyz is nan"),
        ({"name": "b", "mesh": {"file": "nowhere.stl"}}, "does not exist"),
        ({"name": "b", "mesh": {"file": "part.step"}}, "is not a mesh"),
        ({"name": "b", "cone": {"radius": 1}}, "unknown key"),
        ({"box": {"size": [1, 1, 1]}}, "has no name"),
        ({"name": "c", "cylinder": {"radius": 10}}, "has no length"),
    ],
)
def test_bad_obstacles_are_one_line_errors(entry, words, tmp_path):
    with pytest.raises(TaskError, match=words) as e:
        parse_obstacles([entry], tmp_path)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("block", "words"),
    [
        ({"clearance_mm": -1}, "0 or more"),
        ({"geometry": "voxels"}, "geometry must be one of"),
        ({"self": "yes"}, "true or false"),
        ({"path_step_deg": 0}, "must be positive"),
        ({"allow": [["a"]]}, "pairs"),
        ({"srdf": "missing.srdf"}, "does not exist"),
        ({"speed": 1}, "unknown key"),
    ],
)
def test_bad_collision_blocks_are_one_line_errors(block, words, tmp_path):
    with pytest.raises(TaskError, match=words):
        parse_collision(block, tmp_path)


def test_unknown_link_in_allow_names_the_links():
    spec = {**S800, "obstacles": [{"name": "post", "sphere": {"radius": 50, "xyz": [0, 2000, 0]}}]}
    spec["collision"] = {"allow": [["flange", "post"]]}
    with pytest.raises(TaskError, match="'flange', which is neither a link nor an obstacle; links: "):
        task_from_dict(spec)


def test_an_obstacle_around_the_base_is_an_error():
    spec = {**S800, "obstacles": [{"name": "crate", "box": {"size": [500, 500, 500]}}]}
    with pytest.raises(TaskError, match="obstacle 'crate' encloses the robot's base"):
        task_from_dict(spec)


def test_duplicate_names_are_an_error():
    with pytest.raises(TaskError, match="used twice"):
        parse_obstacles([{"name": "a", "sphere": {"radius": 1}}, {"name": "a", "sphere": {"radius": 2}}])


def test_a_mesh_obstacle_is_read_in_its_scale(tmp_path):
    import trimesh

    trimesh.creation.box(extents=(100.0, 100.0, 100.0)).export(tmp_path / "cube.stl")  # mm, as from CAD
    spec = {**S800, "obstacles": [{"name": "cube", "mesh": {"file": "cube.stl", "scale": 0.001, "xyz": [0, 2000, 0]}}]}
    from robot_placement.collision import cell_of, obstacle_shape

    task = task_from_dict(spec, base_dir=tmp_path)
    assert task.obstacles[0].mesh == (tmp_path / "cube.stl").resolve()
    shape = obstacle_shape(task.obstacles[0])
    shape.computeLocalAABB()
    assert shape.aabb_local.max_ - shape.aabb_local.min_ == pytest.approx([0.1, 0.1, 0.1])
    assert cell_of(task) is not None
