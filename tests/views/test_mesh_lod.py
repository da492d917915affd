"""Lighter meshes for the 3D view (issue 21): vertex clustering, checked on a sphere against its closed forms."""

import numpy as np
import pytest

from robot_placement.views.mesh_lod import cluster


def _sphere(r: float = 0.05):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=4, radius=r)  # 5120 triangles
    return np.asarray(s.vertices), np.asarray(s.faces)


def test_cluster_keeps_the_shape_with_fewer_triangles():
    import trimesh

    r = 0.05
    v, f = _sphere(r)
    cell = 0.2 * r
    m = cluster(v, f, cell)
    assert len(m.faces) < 0.5 * len(f) and m.vertices.dtype == np.float32 and m.faces.dtype == np.uint32
    # every vertex is a mean of vertices on the sphere within one cell: inside, and less than a cell's diagonal in
    d = np.linalg.norm(m.vertices, axis=1)
    assert np.all(d <= r * (1 + 1e-6)) and np.all(d >= r - np.sqrt(3) * cell)
    # the volume stays that of the sphere (4/3 pi r^3) within a few per cent, the winding outward
    volume = trimesh.Trimesh(m.vertices, m.faces, process=False).volume
    assert volume == pytest.approx(4 / 3 * np.pi * r**3, rel=0.05)
    assert m.faces.max() < len(m.vertices) and len(np.unique(m.faces)) == len(m.vertices)  # no unused vertex


def test_cluster_with_a_tiny_cell_changes_nothing():
    v, f = _sphere()
    m = cluster(v, f, 1e-9)
    assert len(m.faces) == len(f)
    np.testing.assert_allclose(np.sort(m.vertices, axis=0), np.sort(v, axis=0).astype(np.float32), atol=1e-7)
