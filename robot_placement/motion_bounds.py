"""How far the cell's geometry can move along a joint-interpolated path: bounds for conservative advancement.

Along ``u(s) = u_a + s (u_b - u_a)``, s in [0, 1] (URDF values [rad, m], the base fixed), a point x of a link
moves at ``|dx/ds| <= sum_i |du_i| rho_i(x)`` with ``rho_i(x)`` the distance of x from joint i's axis (1 for a
prismatic joint). :func:`pair_rates` bounds ``rho_i`` over every point of every geometry object and every
configuration, from bounding spheres in the links' frames, so that the distance of a checked pair (link,
obstacle) or (link, link) changes along the path by at most ``W[p] @ |u_b - u_a|`` per unit of s: it is
Lipschitz in s with that constant. A pair free by d at s0 is then free by ``d - W[p] @ |du| |s - s0|`` on the
whole stretch, which is what lets a path check skip the samples there (:mod:`.collision`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def _sphere(geometry_object) -> tuple[np.ndarray, float]:
    """A sphere around a geometry object, in its parent joint's frame: (centre [m], radius [m])."""
    g = geometry_object.geometry
    g.computeLocalAABB()
    return geometry_object.placement.act(np.asarray(g.aabb_center, dtype=float)), float(g.aabb_radius)


def _distance_from_axis(p: np.ndarray, axis: np.ndarray) -> float:
    """Distance of p from the line through the origin along ``axis`` (both in one frame)."""
    a = axis / np.linalg.norm(axis)
    return float(np.linalg.norm(p - (p @ a) * a))


def link_rates(robot, joint: int, centre: np.ndarray, radius: float) -> np.ndarray:
    """``r_i``: a bound on the distance from joint i's axis of every point of a ball fixed to ``joint``, shape (nv,).

    Args:
        joint: the robot model's joint (1..nv) the ball is fixed to, 0 for the base (nothing moves it).
        centre: the ball's centre in that joint's frame [m]; radius [m].

    Returns:
        r_i [m per rad, or 1 for a prismatic joint] for the joints i (0-based) that move the ball, 0 for the
        others; inf where a prismatic joint between i and the ball makes the distance unbounded here.

    For i the ball's own joint, ``dist(c, axis_i) + radius``; for an ancestor i, the chain of joint origins from
    the child k of i on the way to the ball: ``dist(o_k, axis_i) + sum |o_next - o| + |c| + radius`` (triangle
    inequality; each offset is fixed in its parent's frame, so the bound holds in every configuration).
    """
    model, chain = robot.model, robot.chain
    r = np.zeros(robot.nv)
    path = []  # the joints from the ball's up to the root
    j = joint
    while j > 0:
        path.append(j)
        j = model.parents[j]
    tail = float(np.linalg.norm(centre)) + radius  # from the ball's joint origin to its farthest point
    for n, i in enumerate(path):
        if not robot.revolute[i - 1]:
            r[i - 1] = 1.0
        elif n == 0:
            r[i - 1] = _distance_from_axis(centre, chain.axes[i - 1]) + radius
        else:
            below = path[:n]  # joints between i (excluded) and the ball, deepest first
            if not all(robot.revolute[k - 1] for k in below):
                r[i - 1] = np.inf
                continue
            child = below[-1]
            offsets = sum(float(np.linalg.norm(model.jointPlacements[k].translation)) for k in below[:-1])
            r[i - 1] = _distance_from_axis(model.jointPlacements[child].translation, chain.axes[i - 1])
            r[i - 1] += offsets + tail
    return r


def pair_rates(cell) -> np.ndarray:
    """``W``, shape (P, nv): pair p's distance changes by at most ``W[p] @ |du|`` along a path of step du.

    A (link, obstacle) pair: the link's rates (the obstacle and the base are fixed). A (link, link) pair: the
    joints that move both (their common ancestors) move them rigidly together, which keeps their distance, so
    only the joints that move one and not the other count, each with that link's rate.
    """
    robot = cell.robot
    n_obs = len(cell.obstacles)
    rates, moved = {}, {}
    for k in range(n_obs, len(cell.names)):
        o = cell.geom.geometryObjects[k]
        j = cell.joint_of[k]
        c, rad = _sphere(o)
        rates[k] = link_rates(robot, j, c, rad)
        m = np.zeros(robot.nv, dtype=bool)
        while j > 0:
            m[j - 1] = True
            j = robot.model.parents[j]
        moved[k] = m
    W = np.zeros((len(cell.pairs), robot.nv))
    for p, (a, b) in enumerate(cell.pairs):
        if a < n_obs:
            W[p] = rates[b]
        else:
            only_a, only_b = moved[a] & ~moved[b], moved[b] & ~moved[a]
            W[p] = np.where(only_a, rates[a], 0.0) + np.where(only_b, rates[b], 0.0)
    return W


COST_RATIO = 5  # a distance query (every pair, one thread) costs about this many sample checks in the pool
DISTANCE_TOL_OF_REACH = 1e-4  # a proof keeps this much of the reach besides the clearance (coal's GJK tolerance)
PROBE_CONFIGURATIONS = 64  # random configurations of the gate's typical self-pair distances
PROBE_SEED = 17
TINY_RATE = 1e-300  # [m per sample] a pair that does not move along a move: proven along all of it


class Advancement:
    """Conservative advancement along paths (cached state of one :class:`~robot_placement.collision.Cell`).

    At a point of a move where coal gives every pair's distance D_p, pair p stays farther than the clearance c
    for ``|s - s0| < (D_p - c - tol) / (W[p] @ |u_b - u_a|)`` (:func:`pair_rates`), so the samples there need
    no check. :meth:`prove` advances from both ends of each move, one distance query at the first sample not
    yet proven, while a query proves at least ``COST_RATIO`` samples; the rest is left to the exact sample
    checks. A sample is never called colliding here: only free stretches are proven, so the answer of the
    path check is that of checking every sample.

    ``enabled`` is False when the robot's own pairs make queries not pay: when for a move of one radian on every
    joint the closest self pair (by its median distance over random configurations) would let a query prove fewer
    than ``COST_RATIO`` samples. (The UR10's wrist pairs are 9-19 mm apart in every configuration.)
    """

    def __init__(self, cell):
        self.cell = cell
        self.W = pair_rates(cell)
        self.tol = DISTANCE_TOL_OF_REACH * cell.robot.chain.reach
        self.margin = cell.options.clearance + self.tol
        self.data = cell.model.createData()
        self.gdata = pin.GeometryData(cell.geom)
        self.queries = 0
        self._geometry = None
        self.enabled = bool(len(cell.pairs)) and np.all(np.isfinite(self.W)) and self._pays()

    def _distances(self, q: np.ndarray) -> np.ndarray:
        """Every pair's distance [m] at one configuration of the cell model, shape (P,)."""
        self.queries += 1
        pin.computeDistances(self.cell.model, self.data, self.cell.geom, self.gdata, q)
        return np.fromiter((r.min_distance for r in self.gdata.distanceResults), float, len(self.cell.pairs))

    def _pays(self) -> bool:
        from .collision import base_configurations
        from .kinematics import sample_configurations

        cell = self.cell
        n_obs = len(cell.obstacles)
        own = np.array([a >= n_obs for a, _ in cell.pairs])
        if not own.any():
            return True
        robot = cell.robot
        U = sample_configurations(robot.urdf_lower, robot.urdf_upper, PROBE_CONFIGURATIONS, PROBE_SEED)
        Q = base_configurations(np.zeros((len(U), 6)), U)
        D = np.median([self._distances(Q[:, k]) for k in range(len(U))], axis=0)[own]
        per_rad = self.W[own].sum(axis=1)
        reach = np.where(per_rad > 0, (D - self.margin) / np.where(per_rad > 0, per_rad, 1.0), np.inf)
        return bool(reach.min() / cell.options.path_step >= COST_RATIO)

    def _pair_distances(self, q: np.ndarray, need: np.ndarray) -> np.ndarray:
        """The distances [m] of the pairs ``need`` (indices) at one configuration of the cell model."""
        self.queries += 1
        cell = self.cell
        pin.updateGeometryPlacements(cell.model, self.data, cell.geom, self.gdata, q)
        return np.fromiter(
            (pin.computeDistance(cell.geom, self.gdata, int(p)).min_distance for p in need), float, len(need)
        )

    def _spheres(self):
        """Per arm geometry: (joint, centre in its frame [m], radius [m]); per obstacle: its frame and a box
        around it (centre, half sides [m]) in that frame."""
        cell = self.cell
        n_obs = len(cell.obstacles)
        links = [(cell.joint_of[k], *_sphere(cell.geom.geometryObjects[k])) for k in range(n_obs, len(cell.names))]
        boxes = []
        for k in range(n_obs):
            o = cell.geom.geometryObjects[k]
            o.geometry.computeLocalAABB()
            box = o.geometry.aabb_local
            lo, hi = np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)
            boxes.append((o.placement, 0.5 * (lo + hi), 0.5 * (hi - lo)))
        return links, boxes

    def lower_bounds(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Lower bounds of every pair's distance [m] at K (base, configuration), shape (K, P), from bounding
        spheres of the links and boxes around the obstacles (numpy, no coal call).

        A link's sphere (:func:`_sphere`) at its joint's frame from the chain's forward kinematics; an obstacle's
        box around its local AABB in its frame. (link, obstacle): the sphere centre's distance from the box minus
        the radius; (link, link): the centres' distance minus both radii. Each is at most coal's distance.

        Args:
            X: bases [m, rad], shape (K, 6); U: URDF values [rad], shape (K, nv).
        """
        from .poses import base_rotations

        cell = self.cell
        if self._geometry is None:
            self._geometry = self._spheres()
        links, boxes = self._geometry
        n_obs = len(cell.obstacles)
        f = cell.robot.chain.frames(U)
        ps, Rs = f.p, f.R
        centres = []  # in the base frame, (K, 3) per arm geometry
        for j, c, _ in links:
            centres.append(np.broadcast_to(c, (len(U), 3)) if j == 0 else ps[:, j - 1] + Rs[:, j - 1] @ c)
        out = np.empty((len(U), len(cell.pairs)))
        world = None
        if n_obs:
            Rb = base_rotations(X)
            world = [X[:, :3] + np.einsum("kab,kb->ka", Rb, c) for c in centres]
        for p, (a, b) in enumerate(cell.pairs):
            if a < n_obs:
                M, e, h = boxes[a]
                local = (world[b - n_obs] - M.translation) @ M.rotation - e
                out[:, p] = np.linalg.norm(np.maximum(np.abs(local) - h, 0.0), axis=1) - links[b - n_obs][2]
            else:
                gap = np.linalg.norm(centres[a - n_obs] - centres[b - n_obs], axis=1)
                out[:, p] = gap - links[a - n_obs][2] - links[b - n_obs][2]
        return out

    def prove(self, X: np.ndarray, ua: np.ndarray, ub: np.ndarray, steps: np.ndarray):
        """The samples proven free at the ends of moves ua -> ub (URDF [rad], (K, nv); ``steps`` (K,)).

        Each pair keeps its own proven stretch from each end: first from :meth:`lower_bounds` at the end
        points (numpy, every move at once), then from coal's distance at the first sample not proven for every
        pair, computed only for the pairs not proven a few samples beyond it (a far obstacle's pair is not
        computed at all). A direction stops when a query proves fewer than ``COST_RATIO`` samples for one of
        the pairs it computed (a close pair: the sample checks are cheaper there) or a pair is within the
        clearance (plus tol).

        Args:
            X: the moves' bases [m, rad], shape (K, 6).

        Returns:
            (lo, hi), shape (K,) each: samples ``j <= lo`` and ``j >= hi`` (of ``j / n``, n = steps) are free; the
            end points (j = 0, n) are taken as checked (they are the poses).
        """
        from .collision import base_parts

        K = len(ua)
        lo, hi = np.zeros(K, dtype=int), steps.astype(int).copy()
        du = ub - ua
        rate_all = np.abs(du) @ self.W.T / np.maximum(steps, 1)[:, None]  # (K, P) [m per sample]
        long = np.nonzero(steps > 1)[0]
        if not len(long):
            return lo, hi
        parts = base_parts(X)
        n_all = steps[long][:, None]
        rate = np.maximum(rate_all[long], TINY_RATE)  # a pair that does not move: proven along the whole move
        ahead_all = _span(self.lower_bounds(X[long], ua[long]) - self.margin, rate, n_all) - 1
        behind_all = n_all - _span(self.lower_bounds(X[long], ub[long]) - self.margin, rate, n_all) + 1
        for row, k in enumerate(long.tolist()):
            n = int(steps[k])
            r_k = rate[row]
            ahead, behind = ahead_all[row], behind_all[row]  # per pair: samples j <= ahead[p], j >= behind[p]
            a, b = int(ahead.min()), int(behind.max())  # proven for every pair: j <= a and j >= b
            front = back = True
            while a + 1 < b and (front or back):
                if front:
                    j = a + 1
                    need = np.nonzero(ahead < j + COST_RATIO)[0]  # due here or soon: computed now
                    u = ua[k] if j == 0 else ua[k] + (j / n) * du[k]
                    slack = self._pair_distances(np.concatenate([parts[k], u]), need) - self.margin
                    if slack.min() <= 0:  # a pair within the clearance (or nearly): the sample checks decide
                        front = False
                    else:
                        span = _span(slack, r_k[need], n) - 1
                        ahead[need] = j + span
                        front, a = int(span.min()) >= COST_RATIO, max(a, int(ahead.min()))
                if back and a + 1 < b:
                    j = b - 1
                    need = np.nonzero(behind > j - COST_RATIO)[0]
                    u = ub[k] if j == n else ua[k] + (j / n) * du[k]
                    slack = self._pair_distances(np.concatenate([parts[k], u]), need) - self.margin
                    if slack.min() <= 0:
                        back = False
                    else:
                        span = _span(slack, r_k[need], n) - 1
                        behind[need] = j - span
                        back, b = int(span.min()) >= COST_RATIO, min(b, int(behind.max()))
            lo[k], hi[k] = max(a, 0), min(b, n)
        return lo, hi


def _span(slack: np.ndarray, rate: np.ndarray, n) -> np.ndarray:
    """How many samples from a point are proven per pair (the point included): the least integer m with
    ``m * rate >= slack`` (the samples closer than ``slack / rate``), at most n + 1; 0 where slack <= 0.

    Args:
        slack: distance minus the clearance and tol [m]; rate: the pair's bound per sample [m] (> 0).
    """
    return np.ceil(np.clip(slack / rate, 0.0, n + 1.0)).astype(int)
