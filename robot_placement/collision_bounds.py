"""A conservative pre-test of the cell's collision checks: bounding spheres of the links against obstacle boxes.

Before coal's broad-phase pool (:meth:`.collision.Cell.collides`), a compiled test proves many configurations
free: each link's geometry (a convex hull, a mesh, a primitive) is cut into slabs across its principal direction,
each slab's part of its convex hull held by one sphere (:func:`covering_spheres`), and each obstacle is enclosed
in an oriented box (its own for a box; the box of its points or of its radius otherwise). With the
links placed by the chain's forward kinematics at the base (eq. 4-5), a configuration is proven free when every
checked pair keeps a lower bound of its distance above the clearance plus ``SLACK_OF_REACH`` of the reach:

* link - obstacle: ``min_spheres |clip(R^T (c - o)) - h| - r`` (the distance of a sphere to the box);
* link - link (self pairs): ``min |c_a - c_b| - r_a - r_b`` over the two links' spheres.

Some self pairs are always closer than their spheres' bounds (the base and the upper arm of a UR, two joints
apart across a short shoulder): these *tight* pairs (proven apart at fewer than ``TIGHT_FRACTION`` of
``TIGHT_SAMPLES`` seeded configurations) are left to coal, in a pool of their own (:meth:`.collision.Cell.collides`):
a configuration the bounds prove free for every other pair needs only those pairs checked.

Every enclosing set contains the shape it bounds, so each bound is at most the true distance: a configuration
the test passes is free in coal's check too, and coal is called only for the others (the answer is coal's,
exactly; tests/cell/test_collision_bounds.py checks it against coal on random configurations). A geometry of
a kind not listed (a height field, an octree) leaves the test off for the cell.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import coal
import numpy as np

TIGHT_SAMPLES = 256  # configurations (seeded, inside the limits) that sort the self pairs into loose and tight
TIGHT_FRACTION = 0.5  # a self pair the bounds prove apart at fewer of them is tight: coal checks it
SLACK_OF_REACH = 1e-3  # the bounds must exceed the clearance by this fraction of the reach (1.3 mm, UR10)
PIECE_OF_RADIUS = 0.5  # a link's spheres cover slabs at most this fraction of its largest distance from its axis thick
MAX_SLABS = 16  # ... and at most this many per link


@dataclass(frozen=True, eq=False)
class LinkBounds:
    """The pre-test's constants for one cell (cached on the :class:`.collision.Cell`).

    Attributes:
        sphere_joint: the chain joint (1-based; 0 the base link) each sphere moves with, shape (G,).
        sphere_centre: centres in their joint's frame [m], shape (G, 3).
        sphere_radius: radii [m], shape (G,).
        first: the spheres of arm geometry k are ``first[k]:first[k + 1]``, shape (n_arm + 1,).
        box_R, box_o, box_h: each obstacle's enclosing box in the world: rotation (O, 3, 3), centre (O, 3) [m],
            half sizes (O, 3) [m].
        pair_obstacle: (obstacle, arm geometry) of each checked link - obstacle pair, shape (P, 2).
        pair_self: (arm geometry, arm geometry) of each checked self pair the bounds decide, shape (Q, 2).
        pair_tight: the tight self pairs (coal checks them), as indices of the cell's geometry, shape (T, 2).
        margin: the least distance a bound must exceed [m] (the clearance plus the slack).
    """

    sphere_joint: np.ndarray
    sphere_centre: np.ndarray
    sphere_radius: np.ndarray
    first: np.ndarray
    box_R: np.ndarray
    box_o: np.ndarray
    box_h: np.ndarray
    pair_obstacle: np.ndarray
    pair_self: np.ndarray
    pair_tight: np.ndarray
    margin: float


def shape_points(geometry) -> tuple[np.ndarray, float] | None:
    """Points (n, 3) [m] in the shape's frame and a radius [m]: the shape lies in their hull grown by the radius.

    None for a kind of shape this module does not bound.
    """
    if isinstance(geometry, coal.ConvexBase):
        return np.asarray(geometry.points(), dtype=float).reshape(-1, 3), 0.0
    if isinstance(geometry, coal.BVHModelBase):
        return np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3), 0.0
    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide, dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return corners * h, 0.0
    if isinstance(geometry, coal.Sphere):
        return np.zeros((1, 3)), float(geometry.radius)
    if isinstance(geometry, (coal.Capsule, coal.Cylinder)):  # a cylinder lies in the capsule of its axis
        hl = float(geometry.halfLength)
        return np.array([[0.0, 0.0, -hl], [0.0, 0.0, hl]]), float(geometry.radius)
    return None


def _hull_edges(P: np.ndarray) -> np.ndarray:
    """Index pairs (E, 2) of segments among points P (n, 3) that include every edge of their convex hull."""
    if len(P) >= 4:
        from scipy.spatial import ConvexHull, QhullError

        try:
            tri = ConvexHull(P).simplices
        except QhullError:  # flat or collinear points: every pair (a superset of the hull's edges)
            tri = None
        if tri is not None:
            e = np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]])
            return np.unique(np.sort(e, axis=1), axis=0)
    i, j = np.triu_indices(len(P), 1)
    return np.stack([i, j], axis=1)


def covering_spheres(P: np.ndarray, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """Spheres whose union holds the convex hull of points P (n, 3) grown by ``grow`` [m]: centres (k, 3), radii (k,).

    The hull is cut into slabs across its principal direction (each at most ``PIECE_OF_RADIUS`` times the hull's
    largest distance from that axis thick). The part of the hull inside a slab is the hull of the points inside
    it and of the hull's edges' crossings of its two planes, so the sphere about those points' box centre
    through the farthest of them holds it; grown by ``grow`` each holds its part of the grown hull (the growth of
    a union is the union of the growths).
    """
    c = P.mean(axis=0)
    D = P - c
    if len(P) > 1 and np.any(D):
        _, v = np.linalg.eigh(D.T @ D)
        axis = v[:, -1]
    else:
        return c[None], np.array([grow * (1 + 1e-9) + 1e-12])
    t = D @ axis
    r0 = float(np.linalg.norm(D - t[:, None] * axis, axis=1).max())
    a, b = float(t.min()), float(t.max())
    L = b - a
    k = max(1, min(MAX_SLABS, math.ceil(L / (PIECE_OF_RADIUS * r0)) if r0 > 0 else MAX_SLABS))
    planes = a + L * np.arange(k + 1) / k
    planes[-1] = b
    E = _hull_edges(P)
    ta, tb = t[E[:, 0]], t[E[:, 1]]
    centres, radii = [], []
    for i in range(k):
        lo, hi = planes[i], planes[i + 1]
        pts = [P[(t >= lo) & (t <= hi)]]
        for plane in (lo, hi):  # the edges crossing this plane, at the crossing
            x = (np.minimum(ta, tb) < plane) & (np.maximum(ta, tb) > plane)
            s = (plane - ta[x]) / (tb[x] - ta[x])
            pts.append(P[E[x, 0]] + s[:, None] * (P[E[x, 1]] - P[E[x, 0]]))
        Q = np.vstack(pts)
        if not len(Q):
            continue
        m = 0.5 * (Q.min(axis=0) + Q.max(axis=0))
        r = float(np.linalg.norm(Q - m, axis=1).max())
        centres.append(m)
        radii.append(r * (1 + 1e-9) + 1e-12 + L * 1e-12 + grow)  # the crossings' own rounding
    return np.array(centres), np.array(radii)


def link_bounds(cell) -> LinkBounds | None:
    """The pre-test's constants for a :class:`.collision.Cell`, or None where it does not apply.

    It does not apply when a geometry is of a kind :func:`shape_points` does not bound, or when the robot
    model's joints are not the chain's (the forward kinematics of the kernel is the chain's).
    """
    robot = cell.robot
    if robot.model.njoints - 1 != robot.nv:
        return None
    n_obs = len(cell.obstacles)
    objects = cell.geom.geometryObjects
    centres, radii, joints, first = [], [], [], [0]
    for g in list(objects)[n_obs:]:
        pts = shape_points(g.geometry)
        if pts is None:
            return None
        P, grow = pts
        M = g.placement
        P = P @ np.asarray(M.rotation).T + np.asarray(M.translation)
        c, r = covering_spheres(P, grow)
        centres.append(c)
        radii.append(r)
        joints += [g.parentJoint - 1] * len(r)  # joint 1 of the cell model is its free flyer
        first.append(first[-1] + len(r))
    box_R, box_o, box_h = [], [], []
    for g in list(objects)[:n_obs]:
        pts = shape_points(g.geometry)
        if pts is None:
            return None
        P, grow = pts
        lo, hi = P.min(axis=0) - grow, P.max(axis=0) + grow
        M = g.placement
        box_R.append(np.asarray(M.rotation))
        box_o.append(np.asarray(M.act(0.5 * (lo + hi))))
        box_h.append(0.5 * (hi - lo) * (1 + 1e-9))
    pair_obstacle = [(a, b - n_obs) for a, b in cell.pairs if a < n_obs]
    pair_self = [(a - n_obs, b - n_obs) for a, b in cell.pairs if a >= n_obs]
    bounds = LinkBounds(
        np.array(joints, dtype=np.int64),
        np.ascontiguousarray(np.vstack(centres)) if centres else np.zeros((0, 3)),
        np.concatenate(radii) if radii else np.zeros(0),
        np.array(first, dtype=np.int64),
        np.ascontiguousarray(np.array(box_R).reshape(-1, 3, 3)),
        np.ascontiguousarray(np.array(box_o).reshape(-1, 3)),
        np.ascontiguousarray(np.array(box_h).reshape(-1, 3)),
        np.array(pair_obstacle, dtype=np.int64).reshape(-1, 2),
        np.array(pair_self, dtype=np.int64).reshape(-1, 2),
        np.zeros((0, 2), dtype=np.int64),
        float(cell.options.clearance + SLACK_OF_REACH * robot.chain.reach),
    )
    if not pair_self:
        return bounds
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    U = rng.uniform(lo, hi, (TIGHT_SAMPLES, robot.nv))
    X = np.zeros((TIGHT_SAMPLES, 6))
    none = np.zeros((0, 2), dtype=np.int64)
    loose, tight = [], []
    for pr in bounds.pair_self:
        one = dataclasses.replace(bounds, pair_obstacle=none, pair_self=pr[None])
        (loose if proven_free(cell, one, X, U).mean() >= TIGHT_FRACTION else tight).append(pr)
    return dataclasses.replace(
        bounds,
        pair_self=np.array(loose, dtype=np.int64).reshape(-1, 2),
        pair_tight=np.array(tight, dtype=np.int64).reshape(-1, 2) + n_obs,
    )


def proven_free(cell, bounds: LinkBounds, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Which (base, configuration) pairs the pre-test proves free (coal would find them free too), shape (K,).

    Args:
        X: base vectors (x, y, z, w, p, r) [m, rad], shape (K, 6); U: URDF joint values [rad], shape (K, nv).
    """
    from .collision_bounds_kernel import bounds_free  # numba: imported and compiled on first use
    from .jit import compile_note

    ch = cell.robot.chain
    out = np.zeros(len(U), dtype=np.bool_)
    first = getattr(bounds_free, "signatures", None) == []
    with compile_note("the collision pre-test") if first else _nothing():
        bounds_free(
            np.ascontiguousarray(X, dtype=float),
            np.ascontiguousarray(U, dtype=float),
            np.ascontiguousarray(ch.place_R),
            np.ascontiguousarray(ch.place_p),
            np.ascontiguousarray(ch.axes, dtype=float),
            np.ascontiguousarray(ch._K),
            np.ascontiguousarray(ch._K2),
            np.ascontiguousarray(ch.revolute, dtype=np.bool_),
            bounds.sphere_joint,
            bounds.sphere_centre,
            bounds.sphere_radius,
            bounds.first,
            bounds.box_R,
            bounds.box_o,
            bounds.box_h,
            bounds.pair_obstacle,
            bounds.pair_self,
            bounds.margin,
            out,
        )
    return out


def _nothing():
    from contextlib import nullcontext

    return nullcontext()
