"""The ghost's outline (issue 21): crease and border lines of each ghost mesh, none on the robot.

References: a box has 12 crease edges of its three side lengths, a fine sphere none, one open
triangle three borders; the lines sent lie on the ghost mesh's own vertices.
"""

import numpy as np
import pytest

from robot_placement.views.mesh_lod import feature_edges


def test_feature_edges_of_a_box_a_sphere_and_a_triangle():
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box([0.1, 0.2, 0.3])
    edges = feature_edges(box.vertices, box.faces)
    lengths = np.sort(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1))
    np.testing.assert_allclose(lengths, np.repeat([0.1, 0.2, 0.3], 4), rtol=1e-6)
    sphere = trimesh.creation.icosphere(subdivisions=4)  # neighbouring faces within ~5 degrees
    assert len(feature_edges(sphere.vertices, sphere.faces)) == 0
    assert len(feature_edges(np.eye(3), [[0, 1, 2]])) == 3


class _Window:
    """Records what a meshcat.Visualizer sends (no server)."""

    def __init__(self):
        self.sent = []

    def send(self, command):
        self.sent.append(command)


def test_ghost_meshes_are_outlined_and_the_robot_is_not(s800):
    import meshcat

    from robot_placement.views.viz import GHOST_COLOR, _Drawing

    window = _Window()
    vis = meshcat.Visualizer(window=window)
    robot = _Drawing(vis, s800, "scene/robot")
    n_robot = len(window.sent)
    ghost = _Drawing(vis, s800, "scene/ghost", GHOST_COLOR)
    assert robot.meshes and ghost.meshes

    def outlines(commands):
        paths = ((c.path.lower(), c) for c in commands if type(c).__name__ == "SetObject")
        return {p: c for p, c in paths if p.endswith("/outline")}

    assert outlines(window.sent[:n_robot]) == {}
    lines = outlines(window.sent[n_robot:])
    drawn = [(n, o.geometry) for n, o in zip(ghost.names, ghost.visual_model.geometryObjects, strict=True)]
    shapes = [(n, geom) for n, geom in drawn if type(geom).__name__ in ("Box", "Cylinder")]
    assert len(lines) >= len(shapes) > 0  # the S-800 is drawn with boxes and cylinders
    for name, geom in shapes:
        command = lines[f"/meshcat/{name}/outline"]
        assert type(command.object).__name__ == "LineSegments"
        points = np.asarray(command.object.geometry.position, dtype=float).T  # (2E, 3) in the shape's frame
        if type(geom).__name__ == "Box":  # its 12 edges: every end point a corner
            assert len(points) == 24
            np.testing.assert_allclose(np.abs(points), np.tile(geom.halfSide, (24, 1)), rtol=1e-6)
        else:  # the two rims: radius r at z = +-h
            r = np.hypot(points[:, 0], points[:, 1])
            np.testing.assert_allclose(r, geom.radius, rtol=1e-6)
            np.testing.assert_allclose(np.abs(points[:, 2]), geom.halfLength, rtol=1e-6)
