"""The cell in the 3D view and the HTML report: obstacles read back from the scene, the closest pair by coal."""

from __future__ import annotations

import base64
import html
import math
import re

import coal
import numpy as np
import pinocchio as pin
import pytest
import yaml

from robot_placement.collision import cell_of
from robot_placement.optimize import optimize
from robot_placement.paper import task_path
from robot_placement.poses import pose_from_mm_deg, pose_from_vector
from robot_placement.task import task_from_dict

SIZE = (200.0, 300.0, 100.0)  # the mesh part's box, mm (its STL is in m: scale 1)
OBSTACLES = [
    {"name": "table", "box": {"size": [1200, 800, 40], "xyz": [500, 0, 900], "wpr": [0, 0, 30]}},
    {"name": "post", "cylinder": {"radius": 60, "length": 1500, "xyz": [-900, 900, 750], "wpr": [90, 0, 0]}},
    {"name": "ball", "sphere": {"radius": 100, "xyz": [0, -1200, 1400]}},
    {"name": "part", "mesh": {"file": "part.stl", "scale": 1.0, "xyz": [1200, 0, 1400], "wpr": [0, 20, 0]}},
]


@pytest.fixture(scope="module")
def cell_result(tmp_path_factory):
    import trimesh

    d = tmp_path_factory.mktemp("cell")
    trimesh.creation.box(extents=np.array(SIZE) / 1000).export(d / "part.stl")
    spec = yaml.safe_load(task_path("ur10_ceiling").read_text())
    spec["obstacles"] = [dict(o) for o in OBSTACLES]
    spec["obstacles"][3] = {"name": "part", "mesh": {**OBSTACLES[3]["mesh"], "file": str(d / "part.stl")}}
    task = task_from_dict(spec)
    return task, optimize(task, "minimax")


def _commands(page: str) -> list[dict]:
    """meshcat's commands in a static page: base64 msgpack blobs."""
    import umsgpack

    out = []
    for blob in re.findall(r"base64,([A-Za-z0-9+/=]+)", page):
        try:
            c = umsgpack.unpackb(base64.b64decode(blob))
        except Exception:  # images and other data URIs
            continue
        if isinstance(c, dict) and "type" in c:
            out.append(c)
    return out


def _scene(page: str) -> tuple[dict, dict]:
    """(path -> object dict, path -> 4x4 transform) of a page's nodes; the cell's are in the scene node's frame,
    which is the task's world frame (the scene node itself only centres the view)."""
    objects, transforms = {}, {}
    for c in _commands(page):
        if c["type"] == "set_object":
            objects[c["path"]] = c["object"]
        elif c["type"] == "set_transform":
            transforms[c["path"]] = np.array(c["matrix"], dtype=float).reshape(4, 4).T  # column-major
    return objects, transforms


def _positions(obj) -> np.ndarray:
    a = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(a.data, dtype=np.float32).reshape(-1, 3).astype(float)


def _coal_closest(task, ev) -> tuple[float, str]:
    """The least distance over the cell's pairs and the poses, coal called pair by pair on Pinocchio's FK."""
    cell = cell_of(task)
    robot = task.robot
    data = robot.model.createData()
    T_b = pose_from_vector(ev.base_vector)
    best = (math.inf, "")
    for u in ev.q:
        pin.forwardKinematics(robot.model, data, u)
        for a, b in cell.pairs:
            link = cell.geom.geometryObjects[b]
            T_link = T_b * data.oMi[link.parentJoint - 1] * link.placement
            o = task.obstacles[a]
            res = coal.DistanceResult()
            d = coal.distance(cell.geom.geometryObjects[a].geometry, o.placement, link.geometry, T_link,
                              coal.DistanceRequest(), res)  # fmt: skip
            if d < best[0]:
                best = (d, o.name)
    return best


def _check_scene(task, result, page: str) -> None:
    objects, world = _scene(page)
    nodes = sorted(p for p in objects if "/scene/cell/obstacle_" in p)
    assert len(nodes) == len(task.obstacles) == 4
    for k, o in enumerate(task.obstacles):
        node = f"/meshcat/scene/cell/obstacle_{k + 1}"
        geo, mat = objects[node]["geometries"][0], objects[node]["materials"][0]
        assert mat["transparent"] and 0 < mat["opacity"] < 1  # translucent
        T = world[node]
        spec = OBSTACLES[k][o.kind]
        P = pose_from_mm_deg(spec["xyz"], spec.get("wpr", [0, 0, 0])).homogeneous  # the task file's values
        np.testing.assert_allclose(T[:3, 3], P[:3, 3], atol=1e-9)
        if o.kind == "box":
            assert (geo["width"], geo["height"], geo["depth"]) == pytest.approx(np.array(spec["size"]) / 1000)
            np.testing.assert_allclose(T[:3, :3], P[:3, :3], atol=1e-12)
        elif o.kind == "cylinder":  # meshcat's cylinder stands on its y: that axis is the obstacle's z
            assert geo["radiusTop"] == geo["radiusBottom"] == pytest.approx(spec["radius"] / 1000)
            assert geo["height"] == pytest.approx(spec["length"] / 1000)
            np.testing.assert_allclose(T[:3, 1], P[:3, 2], atol=1e-12)
        elif o.kind == "sphere":
            assert geo["radius"] == pytest.approx(spec["radius"] / 1000)
        else:  # the mesh's vertices, placed: the box of SIZE, turned by the pose's wpr
            v = _positions(objects[node]) @ T[:3, :3].T + T[:3, 3]
            local = (v - P[:3, 3]) @ P[:3, :3]
            np.testing.assert_allclose(local.max(axis=0) - local.min(axis=0), np.array(SIZE) / 1000, atol=1e-6)
    # the closest pair at the optimum: a line between two points as far apart as coal's least distance
    d, name = _coal_closest(task, result.optimal)
    line = _positions(objects["/meshcat/scene/cell/closest"])
    assert np.linalg.norm(line[1] - line[0]) == pytest.approx(d, rel=1e-4, abs=1e-6)
    [o] = [o for o in task.obstacles if o.name == name]  # the second point lies on that obstacle's surface
    probe = coal.Sphere(1e-9)
    on = coal.distance(cell_of(task).geom.geometryObjects[task.obstacles.index(o)].geometry, o.placement, probe,
                       pin.SE3(np.eye(3), line[1]), coal.DistanceRequest(), coal.DistanceResult())  # fmt: skip
    assert abs(on) < 1e-6 * task.robot.chain.reach
    assert "/meshcat/scene/cell/clearance" in objects  # the label sprite


def test_view_draws_the_obstacles_and_the_closest_pair(cell_result):
    from robot_placement.viz import PlacementViewer

    task, result = cell_result
    with PlacementViewer(task) as viewer:
        viewer.draw(result)
        page = viewer.static_html()
    _check_scene(task, result, page)


def test_report_has_the_cell_section_and_the_scene(cell_result):
    from robot_placement.views.cell_view import closest_pair
    from robot_placement.views.html_report import report_html

    task, result = cell_result
    page = report_html(task, result, n=5)
    d, name = _coal_closest(task, result.optimal)
    pair = closest_pair(task, result.optimal)
    assert pair.other == name and pair.distance == pytest.approx(d, rel=1e-6)
    text = re.sub(r"<[^>]+>", " ", page.split("<h2>Cell</h2>")[1].split("<h2>")[0])
    assert f"Closest pair at the optimum: {html.escape(repr(pair.link))} - {html.escape(repr(name))}: " \
           f"{d * 1000:.1f} mm" in text  # fmt: skip
    for o in OBSTACLES:
        assert o["name"] in text
    assert "1200 x 800 x 40 mm" in text and "radius 60 mm, length 1500 mm" in text
    _check_scene(task, result, html.unescape(page.split("<div id='view'>")[1]))


def test_no_cell_section_without_obstacles():
    from robot_placement import load_task
    from robot_placement.views.cell_view import cell_section

    task = load_task(task_path("planar2_paper"))
    result = optimize(task, "minimax")
    assert cell_section(task, result, lambda h, r: "") == ""
