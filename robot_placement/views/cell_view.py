"""The cell in the views: obstacles drawn translucent in the 3D view, the closest pair at the optimum.

:func:`draw_obstacles` sends a task's obstacles (docs/collisions.md) to a meshcat scene in the world frame:
boxes, cylinders and spheres as meshcat's own shapes, meshes as their triangles (scaled to m as the
collision checks read them). :func:`closest_pair` finds, over the poses of an evaluation, the pair of the
cell (link and obstacle or link) that comes closest and coal's nearest points of it (world frame, m);
:func:`draw_closest` draws it as a line between those points with its clearance in mm written beside.
:func:`cell_section` is the HTML report's section on the cell. Meshcat is imported on use.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..evaluation import Evaluation
from ..poses import pose_to_mm_deg
from ..task import Task

CELL_NODE = "scene/cell"
OBSTACLE_COLOR = 0x9467BD  # violet: apart from the robot's colours, the ghost's blue and the path's red
OBSTACLE_OPACITY = 0.3
CLOSEST_COLOR = 0xE377C2
Y_TO_Z = pin.SE3(pin.utils.rotate("x", math.pi / 2), np.zeros(3))  # meshcat's cylinder axis is its y


@dataclass(frozen=True)
class ClosestPair:
    """The pair of the cell closest at an evaluation's poses (coal's distance, nearest points in the world).

    Attributes:
        link: the robot's link.
        other: the obstacle or (self-collision) the other link.
        distance: their distance [m] (negative: penetration depth).
        pose: the pose (0-based) where it is least.
        p_link, p_other: the nearest points on ``link`` and ``other`` in the world frame [m], shape (3,).
    """

    link: str
    other: str
    distance: float
    pose: int
    p_link: np.ndarray
    p_other: np.ndarray


def obstacle_object(o):
    """(meshcat geometry, 4x4 world transform of it) of one :class:`~robot_placement.obstacles.Obstacle`.

    A box is centred at its placement, sides along its axes; a cylinder's axis is the placement's z (meshcat's
    cylinder stands on its own y, hence :data:`Y_TO_Z`); a mesh's vertices are scaled by its ``scale``.
    """
    import meshcat.geometry as g

    if o.kind == "box":
        return g.Box([float(s) for s in o.size]), o.placement.homogeneous
    if o.kind == "cylinder":
        radius, length = o.size
        return g.Cylinder(float(length), float(radius)), (o.placement * Y_TO_Z).homogeneous
    if o.kind == "sphere":
        return g.Sphere(float(o.size[0])), o.placement.homogeneous
    import trimesh

    mesh = trimesh.load(str(o.mesh), force="mesh")  # the cell's checks have read it already: it loads
    v = np.asarray(mesh.vertices, dtype=float) * np.asarray(o.size)
    return g.TriangularMeshGeometry(v, np.asarray(mesh.faces, dtype=np.uint32)), o.placement.homogeneous


def draw_obstacles(vis, task: Task) -> list[str]:
    """Send the task's obstacles to ``vis`` (a meshcat visualizer) under :data:`CELL_NODE`; returns their nodes."""
    import meshcat.geometry as g

    nodes = []
    for k, o in enumerate(task.obstacles):
        obj, T = obstacle_object(o)
        node = f"{CELL_NODE}/obstacle_{k + 1}"
        material = g.MeshLambertMaterial(color=OBSTACLE_COLOR, opacity=OBSTACLE_OPACITY, transparent=True)
        vis[node].set_object(obj, material)
        vis[node].set_transform(T)
        nodes.append(node)
    return nodes


def closest_pair(task: Task, evaluation: Evaluation) -> ClosestPair | None:
    """The closest checked pair over the poses of ``evaluation`` (None for a task without a cell)."""
    from ..collision import cell_of

    cell = cell_of(task)
    if cell is None or not cell.pairs:
        return None
    best = None
    for k, u in enumerate(evaluation.q):
        d, res = cell.distances(evaluation.base_vector, u)
        i = int(np.argmin(d))
        if best is None or d[i] < best[0]:
            best = (float(d[i]), k, i, np.array(res[i].getNearestPoint1()), np.array(res[i].getNearestPoint2()))
    d, k, i, p1, p2 = best
    a, b = cell.pairs[i]
    if a < len(cell.obstacles):  # (obstacle, link): the link first
        a, b, p1, p2 = b, a, p2, p1
    return ClosestPair(cell.names[a], cell.names[b], d, k, p1, p2)


def clearance_words(pair: ClosestPair) -> str:
    """The closest pair in words, e.g. ``'wrist_3_link' - 'oven': 12.3 mm at pose 2``."""
    return f"{pair.link!r} - {pair.other!r}: {pair.distance * 1000:.1f} mm at pose {pair.pose + 1}"


def draw_closest(viewer, task: Task, evaluation: Evaluation) -> ClosestPair | None:
    """Draw the closest pair at ``evaluation`` in a :class:`~.viz.PlacementViewer`: a line and its clearance."""
    import meshcat.geometry as g

    pair = closest_pair(task, evaluation)
    if pair is None:
        return None
    pts = np.stack([pair.p_link, pair.p_other], axis=1).astype(np.float32)
    viewer.meshcat[f"{CELL_NODE}/closest"].set_object(
        g.Line(g.PointsGeometry(pts), g.LineBasicMaterial(color=CLOSEST_COLOR, linewidth=4))
    )
    viewer.meshcat[f"{CELL_NODE}/closest_points"].set_object(
        g.Points(g.PointsGeometry(pts), g.PointsMaterial(size=0.015 * viewer.size, color=CLOSEST_COLOR))
    )
    h = 0.035 * viewer.size
    mid = 0.5 * (pair.p_link + pair.p_other) + np.array([0.0, 0.0, 1.2 * h])
    viewer._label(f"{CELL_NODE}/clearance", f"clearance {pair.distance * 1000:.1f} mm", mid, h, "#9c1f6e")
    return pair


def _size_mm(o) -> str:
    if o.kind == "box":
        return " x ".join(f"{1000 * s:.0f}" for s in o.size) + " mm"
    if o.kind == "cylinder":
        return f"radius {1000 * o.size[0]:.0f} mm, length {1000 * o.size[1]:.0f} mm"
    if o.kind == "sphere":
        return f"radius {1000 * o.size[0]:.0f} mm"
    return f"{o.mesh.name}, scale {o.size[0]:g}"


def cell_section(task: Task, result, table) -> str:
    """The HTML report's section on the cell: the obstacles and, at the optimum, the closest pair and clearance.

    Args:
        table: the report's ``(head, rows) -> html`` table maker.

    Returns:
        "" for a task without a cell.
    """
    opt = result.optimal
    if opt.collision is None:
        return ""
    rows = []
    for o in task.obstacles:
        xyz, wpr = pose_to_mm_deg(o.placement)
        rows.append([html.escape(o.name), o.kind, html.escape(_size_mm(o)),
                     ", ".join(f"{v:.1f}" for v in xyz), ", ".join(f"{v:.1f}" for v in wpr)])  # fmt: skip
    c = opt.collision
    checked = "the poses and the moves between them" if c.checked == "paths" else "the poses"
    lines = [f"Checked at {checked}; the optimum is collision-free."]
    pair = closest_pair(task, opt)
    if pair is not None:
        lines.append(f"Closest pair at the optimum: {html.escape(clearance_words(pair))} (drawn in the 3D view).")
    if c.checked == "paths":
        lines.append(
            f"Least clearance along the moves too: {c.min_clearance * 1000:.1f} mm between "
            f"{html.escape(repr(c.closest[0]))} and {html.escape(repr(c.closest[1]))}."
        )
    if c.clearance:
        lines.append(f"The task asks for a clearance of {c.clearance * 1000:.1f} mm.")
    if c.note:
        lines.append(html.escape(c.note))
    out = ["<h2>Cell</h2>", "<p>" + "<br>".join(lines) + "</p>"]
    if rows:
        out.append(table(["obstacle", "kind", "size", "xyz [mm]", "wpr [deg]"], rows))
    return "\n".join(out)
