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

from .poses import base_configurations, base_parts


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


def geometry_rates(cell) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per arm geometry object g of the cell (in the cell's order after the obstacles): its rates, which joints
    move it, and which of those are deeper than each.

    Returns:
        R (G, nv): :func:`link_rates` of g's bounding sphere; moved (G, nv) bool: joint i moves g;
        deeper (G, nv, nv) bool: joint k moves g and lies between joint i and g (k is a descendant of i).
    """
    robot = cell.robot
    n_obs = len(cell.obstacles)
    G, nv = len(cell.names) - n_obs, robot.nv
    R = np.zeros((G, nv))
    moved = np.zeros((G, nv), dtype=bool)
    deeper = np.zeros((G, nv, nv), dtype=bool)
    for g in range(G):
        o = cell.geom.geometryObjects[n_obs + g]
        j = cell.joint_of[n_obs + g]
        c, rad = _sphere(o)
        R[g] = link_rates(robot, j, c, rad)
        path = []
        while j > 0:
            path.append(j - 1)
            j = robot.model.parents[j]
        moved[g, path] = True
        for n, i in enumerate(path):
            deeper[g, i, path[:n]] = True
    return R, moved, deeper


def pair_terms(cell, moved: np.ndarray) -> list[list[tuple[int, np.ndarray]]]:
    """Per checked pair, the (arm geometry, joints) whose motion changes its distance.

    A (link, obstacle) pair: the link and every joint that moves it (the obstacle and the base are fixed). A
    (link, link) pair: the joints that move both (their common ancestors) move them rigidly together, which
    keeps their distance, so each link with the joints that move it and not the other.
    """
    n_obs = len(cell.obstacles)
    out = []
    for a, b in cell.pairs:
        if a < n_obs:
            out.append([(b - n_obs, moved[b - n_obs])])
        else:
            ga, gb = a - n_obs, b - n_obs
            out.append([(ga, moved[ga] & ~moved[gb]), (gb, moved[gb] & ~moved[ga])])
    return out


def pair_rates(cell) -> np.ndarray:
    """``W``, shape (P, nv): pair p's distance changes by at most ``W[p] @ |du|`` along a path of step du, in every
    configuration (the rates of :func:`geometry_rates` over the joints of :func:`pair_terms`)."""
    R, moved, _ = geometry_rates(cell)
    W = np.zeros((len(cell.pairs), cell.robot.nv))
    for p, terms in enumerate(pair_terms(cell, moved)):
        for g, joints in terms:
            W[p] += np.where(joints, R[g], 0.0)
    return W


COST_RATIO = 8  # a query (placements, a few pairs, Python) costs about this many sample checks in the pool
DISTANCE_TOL_OF_REACH = 1e-4  # a proof keeps this much of the reach besides the clearance (coal's GJK tolerance)
PROBE_CONFIGURATIONS = 64  # random configurations of the gate's typical self-pair distances
PROBE_SEED = 17
SPHERES_ENOUGH = 2  # a query takes the spheres' bound of a pair that proves this many COST_RATIOs of samples
TINY_RATE = 1e-300  # [m per sample] a pair that does not move along a move: proven along all of it


class Advancement:
    """Conservative advancement along paths (cached state of one :class:`~robot_placement.collision.Cell`).

    Where pair p is farther than the clearance c by a slack ``D_p - c - tol`` at s0, it stays farther on
    ``|s - s0| < slack / M_p`` (``M_p``: :meth:`move_rates`, at most ``W[p] @ |u_b - u_a|`` of :func:`pair_rates`),
    so the samples there need no check. D_p comes from the spheres' bound (:meth:`lower_bounds`, numpy) or, where
    that proves too little, from coal for that pair. :meth:`prove` advances from both ends of each move while a
    query proves at least ``COST_RATIO`` samples; the rest is left to the exact sample checks. A sample is never
    called colliding here: only free stretches are proven, so the answer of the path check is that of checking
    every sample, and every configuration on a proven stretch (not only the samples) keeps the clearance.

    ``enabled`` is False when the robot's own pairs make queries not pay: when for a move of one radian on every
    joint the closest self pair (by its median distance over random configurations) would let a query prove fewer
    than ``COST_RATIO`` samples. (The UR10's base_link/upper_arm, forearm/wrist_2 and wrist_1/wrist_3 pairs are
    18-19 mm apart at the median, with rates of 1.6, 0.29 and 0.21 m/rad: 0.7, 3.6 and 5.2 samples per query.)
    """

    def __init__(self, cell):
        self.cell = cell
        self.W = pair_rates(cell)
        self.R, moved, self.deeper = geometry_rates(cell)
        self.terms = pair_terms(cell, moved)
        self.tol = DISTANCE_TOL_OF_REACH * cell.robot.chain.reach
        self.margin = cell.options.clearance + self.tol
        self.data = cell.model.createData()
        self.gdata = pin.GeometryData(cell.geom)
        self.queries = 0
        self._geometry = None
        n_obs = len(cell.obstacles)
        pairs = np.array(cell.pairs, dtype=int).reshape(-1, 2)
        at_obstacle = pairs[:, 0] < n_obs
        self._obstacle_pairs, self._self_pairs = np.nonzero(at_obstacle)[0], np.nonzero(~at_obstacle)[0]
        ob, og = pairs[at_obstacle, 0], pairs[at_obstacle, 1] - n_obs  # obstacle, arm geometry
        sa, sb = pairs[~at_obstacle, 0] - n_obs, pairs[~at_obstacle, 1] - n_obs
        self._pair_index = (ob, og, sa, sb)
        self.enabled = bool(len(cell.pairs) and np.all(np.isfinite(self.W)) and self._pays())

    def _distances(self, q: np.ndarray) -> np.ndarray:
        """Every pair's distance [m] at one configuration of the cell model, shape (P,)."""
        self.queries += 1
        pin.computeDistances(self.cell.model, self.data, self.cell.geom, self.gdata, q)
        return np.fromiter((r.min_distance for r in self.gdata.distanceResults), float, len(self.cell.pairs))

    def _pays(self) -> bool:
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
            boxes.append((o.placement.rotation, o.placement.translation, 0.5 * (lo + hi), 0.5 * (hi - lo)))
        return links, boxes

    def lower_bounds(self, X: np.ndarray, U: np.ndarray, lever_arms: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Lower bounds of every pair's distance [m] at K (base, configuration), shape (K, P), from bounding
        spheres of the links and boxes around the obstacles (numpy, no coal call), and each arm geometry's
        lever arms there: ``rho[k, g, i]`` >= the distance of every point of g from joint i's axis [m] (1 for a
        prismatic joint), shape (K, G, nv).

        A link's sphere (:func:`_sphere`) at its joint's frame from the chain's forward kinematics; an obstacle's
        box around its local AABB in its frame. (link, obstacle): the sphere centre's distance from the box minus
        the radius; (link, link): the centres' distance minus both radii. Each is at most coal's distance.

        Args:
            X: bases [m, rad], shape (K, 6); U: URDF values [rad], shape (K, nv).
        """
        from .poses import base_rotations

        cell, robot = self.cell, self.cell.robot
        if self._geometry is None:
            self._geometry = self._spheres()
        links, boxes = self._geometry
        f = robot.chain.frames(U)
        ps, Rs = f.p, f.R
        z = f.z / np.linalg.norm(f.z, axis=-1, keepdims=True)
        centres = []  # in the base frame, (K, 3) per arm geometry
        rho = np.empty((len(U), len(links), robot.nv)) if lever_arms else None
        for g, (j, c, radius) in enumerate(links):
            centre = np.broadcast_to(c, (len(U), 3)) if j == 0 else ps[:, j - 1] + Rs[:, j - 1] @ c
            centres.append(centre)
            if not lever_arms:
                continue
            rel = centre[:, None, :] - ps  # from each joint's origin (on its axis)
            along = np.einsum("kia,kia->ki", rel, z)
            rho[:, g] = np.linalg.norm(rel - along[..., None] * z, axis=-1) + radius
        if lever_arms:
            rho[:, :, ~np.asarray(robot.revolute, dtype=bool)] = 1.0
        C = np.stack(centres, axis=1)  # (K, G, 3)
        out = np.empty((len(U), len(cell.pairs)))
        ob, og, sa, sb = self._pair_index
        radius = np.array([r for _, _, r in links])
        if len(ob):
            Ro, to, e, h = (np.array([box[i] for box in boxes]) for i in range(4))
            world = X[:, None, :3] + np.einsum("kab,kgb->kga", base_rotations(X), C)[:, og]  # (K, Po, 3)
            local = np.einsum("kpa,pab->kpb", world - to[ob], Ro[ob]) - e[ob]  # in the obstacle's frame
            gap = np.sqrt((np.maximum(np.abs(local) - h[ob], 0.0) ** 2).sum(axis=-1))
            out[:, self._obstacle_pairs] = gap - radius[og]
        if len(sa):
            gap = np.sqrt(((C[:, sa] - C[:, sb]) ** 2).sum(axis=-1))
            out[:, self._self_pairs] = gap - radius[sa] - radius[sb]
        return out, rho

    def move_rates(self, du: np.ndarray, rho0: np.ndarray, rho1: np.ndarray) -> np.ndarray:
        """Per move and pair, a bound on the pair's distance change per unit of s [m], shape (K, P).

        Along a move, the distance of g's points from axis i changes at most at ``V_i = sum_k R[g, k] |du_k|``
        over the joints k between i and g (joint i's own rotation keeps it), so it stays below
        ``min(R[g, i], (rho0 + rho1 + V_i) / 2)`` (the lower of the two cones from the ends, at their crossing):
        the lever arms at the ends (:meth:`lower_bounds`) instead of the worst case over every configuration.

        Args:
            du: u_b - u_a [rad], shape (K, nv); rho0, rho1: lever arms at the ends, shape (K, G, nv).
        """
        a = np.abs(du)
        V = np.einsum("gk,gik,nk->ngi", self.R, self.deeper, a)
        rho = np.minimum(self.R[None], 0.5 * (rho0 + rho1 + V))
        out = np.zeros((len(du), len(self.terms)))
        for p, terms in enumerate(self.terms):
            for g, joints in terms:
                out[:, p] += (rho[:, g] * a * joints).sum(axis=1)
        return out

    def prove(self, X: np.ndarray, ua: np.ndarray, ub: np.ndarray, steps: np.ndarray, parts=None):
        """The samples proven free at the ends of moves ua -> ub (URDF [rad], (K, nv); ``steps`` (K,)).

        Each pair keeps its own proven stretch from each end: first from :meth:`lower_bounds` at the end
        points (numpy, every move at once), then from coal's distance at the first sample not proven for every
        pair, computed only for the pairs not proven a few samples beyond it (a far obstacle's pair is not
        computed at all). A direction stops when a query proves fewer than ``COST_RATIO`` samples for one of
        the pairs it computed (a close pair: the sample checks are cheaper there) or a pair is within the
        clearance (plus tol).

        Args:
            X: the moves' bases [m, rad], shape (K, 6); parts: their :func:`~robot_placement.poses.base_parts`
                (K, 7), or None.

        Returns:
            (lo, hi), shape (K,) each: samples ``j <= lo`` and ``j >= hi`` (of ``j / n``, n = steps) are free; the
            end points (j = 0, n) are taken as checked (they are the poses).
        """

        K = len(ua)
        lo, hi = np.zeros(K, dtype=int), steps.astype(int).copy()
        du = ub - ua
        long = np.nonzero(steps > 1)[0]
        if not len(long):
            return lo, hi
        parts = base_parts(X) if parts is None else parts
        n_all = steps[long][:, None]
        lb0, rho0 = self.lower_bounds(X[long], ua[long])
        lb1, rho1 = self.lower_bounds(X[long], ub[long])
        # a pair that does not move: proven along the whole move
        rate = np.maximum(self.move_rates(du[long], rho0, rho1) / n_all, TINY_RATE)  # [m per sample]
        ahead_all = _span(lb0 - self.margin, rate, n_all) - 1
        behind_all = n_all - _span(lb1 - self.margin, rate, n_all) + 1
        ahead, behind = ahead_all, behind_all  # per move and pair: samples j <= ahead, j >= behind are proven
        a, b = ahead.min(axis=1), behind.max(axis=1)  # proven for every pair of the move: j <= a, j >= b
        going = np.ones((len(long), 2), dtype=bool)  # front, back: the direction still advances
        rows = np.arange(len(long))
        while True:
            moved_any = False
            for side in (0, 1):  # rounds over every move at once: its front query, then its back query
                at = rows[going[:, side] & (a + 1 < b)]
                if not len(at):
                    continue
                moved_any = True
                n = n_all[at, 0]
                j = a[at] + 1 if side == 0 else b[at] - 1
                if side == 0:
                    need = ahead[at] < (j + COST_RATIO)[:, None]  # due here or soon: computed now
                else:
                    need = behind[at] > (j - COST_RATIO)[:, None]
                k = long[at]
                U = ua[k] + (j / n)[:, None] * du[k]
                U[j == 0] = ua[k][j == 0]
                U[j == n] = ub[k][j == n]
                # the spheres' bound first (numpy, every move of the round at once); coal only where it is short
                slack = self.lower_bounds(X[k], U, lever_arms=False)[0] - self.margin
                exact = need & (_span(slack, rate[at], n[:, None]) - 1 < SPHERES_ENOUGH * COST_RATIO)
                for m in np.flatnonzero(exact.any(axis=1)).tolist():
                    pairs = np.flatnonzero(exact[m])
                    d = self._pair_distances(np.concatenate([parts[k[m]], U[m]]), pairs) - self.margin
                    slack[m, pairs] = np.maximum(slack[m, pairs], d)
                stop = (slack <= 0).any(axis=1)  # a pair within the clearance (or nearly): the samples decide
                span = np.where(need, _span(slack, rate[at], n[:, None]) - 1, np.iinfo(np.int64).max)
                if side == 0:
                    ahead[at] = np.where(need, j[:, None] + span, ahead[at])
                    a[at] = np.where(stop, a[at], np.maximum(a[at], ahead[at].min(axis=1)))
                else:
                    behind[at] = np.where(need, j[:, None] - span, behind[at])
                    b[at] = np.where(stop, b[at], np.minimum(b[at], behind[at].max(axis=1)))
                going[at, side] = ~stop & (span.min(axis=1) >= COST_RATIO)
            if not moved_any:
                break
        lo[long], hi[long] = np.maximum(a, 0), np.minimum(b, n_all[:, 0])
        return lo, hi


def _span(slack: np.ndarray, rate: np.ndarray, n) -> np.ndarray:
    """How many samples from a point are proven per pair (the point included): the least integer m with
    ``m * rate >= slack`` (the samples closer than ``slack / rate``), at most n + 1; 0 where slack <= 0.

    Args:
        slack: distance minus the clearance and tol [m]; rate: the pair's bound per sample [m] (> 0).
    """
    return np.ceil(np.clip(slack / rate, 0.0, n + 1.0)).astype(int)
