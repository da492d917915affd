"""Lighter meshes for the 3D view: vertex clustering of a robot's visual meshes (the view only).

A vendor mesh holds far more triangles than a view of the whole cell needs (the UR10's wrist
alone 37,000): every triangle is sent twice (the robot and its ghost) and base64-encoded in the
exported page. :func:`cluster` merges the vertices within one cell of a grid ``cell`` [m] wide into
their mean and drops the triangles that collapse; a cell of a few millimetres keeps the outline
of a link while cutting its triangles five- to tenfold. Kinematics and timing never see these meshes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOD_CELL = 0.004  # the robot's meshes: cells of this fraction of the arm's reach (5 mm on a UR10)
GHOST_LOD_CELL = 0.008  # the ghost (translucent, behind): coarser
# at most this many triangles in all of a robot's meshes (the ghost's: a third): the UR10's 20,000 and
# 6,800 stay as they are, the Panda's finer meshes (57,000 and 20,000 at the cells above) take coarser cells,
# so that every shipped task's page stays under 2.5 MB (tests/views/test_first_frame.py)
VIEW_TRIANGLES = 24_000
GHOST_TRIANGLES = 8_000
CELL_GROWTH = 1.25  # the cell grows by this factor until the budget holds


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: [m], shape (V, 3), float32.
        faces: vertex indices, shape (F, 3), uint32, counter-clockwise seen from outside as given.
    """

    vertices: np.ndarray
    faces: np.ndarray


def cluster(vertices: np.ndarray, faces: np.ndarray, cell: float) -> Mesh:
    """Vertex clustering: one vertex per occupied grid cell of size ``cell`` [m] (the mean of its vertices).

    Triangles whose corners fall into fewer than three cells are dropped, and so are repeats of a
    triangle (the first kept, its winding as given); vertices no triangle uses are removed.
    """
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not cell > 0 or len(f) == 0:
        return Mesh(v.astype(np.float32), f.astype(np.uint32))
    keys = np.floor(v / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    centres = np.zeros((len(counts), 3))
    np.add.at(centres, inverse, v)
    centres /= counts[:, None]
    g = inverse[f]
    g = g[(g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])]
    if len(g):
        _, first = np.unique(np.sort(g, axis=1), axis=0, return_index=True)
        g = g[np.sort(first)]
    used, compact = np.unique(g, return_inverse=True)
    return Mesh(centres[used].astype(np.float32), compact.reshape(-1, 3).astype(np.uint32))


def bvh_triangles(geometry) -> tuple[np.ndarray, np.ndarray]:
    """(vertices [m], faces) of a coal BVH mesh (already scaled), shapes (V, 3) and (F, 3)."""
    n = geometry.num_tris
    faces = np.array([[t[i] for i in range(3)] for t in map(geometry.tri_indices, range(n))], dtype=np.int64)
    return np.asarray(geometry.vertices()), faces.reshape(-1, 3)


def lighter_geometries(geometries, cell: float, budget: int) -> list:
    """Coal ``BVHModelOBBRSS`` copies of loaded BVH meshes, clustered by :func:`cluster`; None to keep one.

    One cell for all the meshes: ``cell`` [m], grown by ``CELL_GROWTH`` until the clustered meshes
    hold at most ``budget`` triangles in all (a robot with finer meshes than a view needs gets
    coarser cells, not a heavier page). None for a mesh the clustering would keep at 80 % of its
    triangles or more (not worth a copy), or would empty.
    """
    import coal

    meshes = [bvh_triangles(g) if g.num_tris else None for g in geometries]
    while True:
        lighter = [None if m is None else cluster(m[0], m[1], cell) for m in meshes]
        total = sum(len(m.faces) if m is not None else 0 for m in lighter)
        if total <= budget:
            break
        cell *= CELL_GROWTH
    out = []
    for m, c in zip(meshes, lighter, strict=True):
        if m is None or len(c.faces) >= 0.8 * len(m[1]) or len(c.faces) == 0:
            out.append(None)
            continue
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(c.faces), len(c.vertices))
        bvh.addVertices(c.vertices.astype(float))
        bvh.addTriangles(c.faces.astype(np.int64))
        bvh.endModel()
        out.append(bvh)
    return out


def feature_edges(vertices: np.ndarray, faces: np.ndarray, angle: float = np.deg2rad(35.0)) -> np.ndarray:
    """The outline of a mesh: edges where the faces meet at more than ``angle`` [rad], and open edges.

    The normals of the two triangles of an edge make an angle above ``angle`` (a crease: a box's
    twelve edges, none on a smooth sphere); an edge of one triangle only is a border. Drawn as lines
    over the translucent ghost (:mod:`robot_placement.views.viz`) they keep its shape readable.

    Args:
        vertices: [m], shape (V, 3).
        faces: vertex indices, shape (F, 3).
        angle: least crease angle [rad].

    Returns:
        the end points of each edge [m], shape (E, 2, 3), float32.
    """
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return np.zeros((0, 2, 3), np.float32)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), np.finfo(float).tiny)
    e = np.sort(np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1).reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(f)), 3)
    uniq, inverse, counts = np.unique(e, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    keep = counts == 1  # a border
    two = np.flatnonzero(counts == 2)
    a, b = owner[order[start[two]]], owner[order[start[two] + 1]]
    keep[two] = np.einsum("ij,ij->i", n[a], n[b]) < np.cos(angle)
    keep |= counts > 2  # a non-manifold edge is a crease too
    return v[uniq[keep]].astype(np.float32)
