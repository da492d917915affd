"""Collisions of the robot with the cell's obstacles and with itself, for many bases and configurations.

The robot's links come from its URDF's ``<collision>`` elements (Pinocchio's ``buildGeomFromUrdf`` with coal;
``package://`` resolved as for the visual meshes), as convex hulls for speed (``geometry: convex``, what ``auto``
takes), as the meshes themselves (``mesh``), or as capsules along the chain (``capsules``; what ``auto`` takes when
the URDF has no collision geometry: the S-800, the mesh-free vendor copies). A capsule joins the origin of joint j to
that of joint j+1 (the last one to the tip), radius ``collision_radius_mm`` of the robot data file (one number or one
per joint) or :data:`CAPSULE_RADIUS_OF_REACH` of the chain's reach.

One Pinocchio model holds a free-flyer joint (the base pose in the world) carrying the arm, and one geometry model
holds the links and the obstacles (fixed in the world). A batch of (base, configuration) pairs is one call of
Pinocchio's broad-phase pool (``computeCollisionsInParallel``, on the cores the process may use, each
configuration on its own): coal's AABB tree skips the pairs whose bounding boxes are apart (the cheap
conservative pre-test), the narrow phase (GJK on convex shapes) decides the rest. The clearance
is coal's ``security_margin``: a pair closer than it counts as a collision.

Pairs checked: every link against every obstacle, and with ``self: true`` every pair of links except adjacent ones
(joint j and j+1, or the same joint), pairs in contact at the home configuration (q = 0 clipped to the limits; as
Timor and MoveIt's setup assistant do), an SRDF's ``<disable_collisions>`` and the task's ``allow`` pairs.

Paths: a move from q_a to q_b (URDF values, the ones the robot is driven to) is sampled at
``q_a + s (q_b - q_a)`` with ``n = ceil(max_i |q_b,i - q_a,i| / path_step)`` steps (1 deg by default): between two
samples no joint moves more than the step. The stretches that conservative advancement proves free
(:mod:`.motion_bounds`) need no samples and are free between samples too; see docs/collisions.md.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from .exceptions import TaskError, UnreachableError
from .obstacles import CollisionOptions, Obstacle, srdf_disabled_pairs
from .poses import base_configurations, base_parts

CAPSULE_RADIUS_OF_REACH = 0.05  # a capsule's default radius: 5 % of the chain's reach (60 mm for a 1.2 m arm)
BATCH = 4096  # configurations per call of the broad-phase pool (bounds its (nq, batch) array)
MAX_THREADS = 8  # the broad-phase pool's threads: the cores this process may use, at most this many
PARALLEL_MIN = 256  # a batch smaller than this runs on one thread (the threads' start costs more than they save)
PATH_STRIDES = (64, 16, 4)  # the rounds of path samples before the rest (paths_collide); each divides the one before
ADVANCE_AFTER = 1  # conservative advancement runs after this many rounds (a colliding move is mostly found by then)


class CollisionError(UnreachableError):
    """Every solution at a base collides: the pair, and the pose or move where it does.

    Attributes:
        pair: (link, obstacle or link).
        pose_index: the pose (0-based) whose configurations collide, or None.
        move: (start, end) of the move whose path collides, or None.
    """

    def __init__(self, message: str, pair=None, pose_index=None, move=None):
        super().__init__(message, pose_index=pose_index, reason="collides")
        self.pair = pair
        self.move = move


@dataclass(frozen=True)
class Clearance:
    """The least distance of a set of configurations to the cell.

    Attributes:
        distance: least distance over the checked pairs [m] (negative: penetration depth, as coal gives it).
        pair: (link, obstacle or link) of that distance.
        index: which configuration (0-based) of the set.
    """

    distance: float
    pair: tuple[str, str]
    index: int


def _resolved_urdf(robot) -> str | None:
    """The robot's URDF text with every ``<collision>`` mesh resolved to a file, or None (no collision meshes
    found, or a mesh missing)."""
    import xml.etree.ElementTree as ET  # here: only a robot's collision meshes need it

    from .robot.urdf import package_search_dirs, resolve_mesh

    if robot.urdf_path is None:
        return None
    try:
        root = ET.parse(robot.urdf_path).getroot()
    except (ET.ParseError, OSError, ValueError):
        return None
    collisions = list(root.iter("collision"))
    if not collisions:
        return None
    dirs = package_search_dirs(robot.urdf_path, robot.package_dirs)
    for mesh in (m for c in collisions for m in c.iter("mesh")):
        found = resolve_mesh(mesh.get("filename", ""), robot.urdf_path, dirs)
        if found is None:
            return None
        mesh.set("filename", str(found.resolve()))
    return ET.tostring(root, encoding="unicode")


def _link_of_joint(model: pin.Model, joint: int) -> str:
    """The name of the link (body frame) a joint moves, or the joint's name."""
    for f in model.frames:
        if f.parentJoint == joint and f.type == pin.FrameType.BODY:
            return f.name
    return model.names[joint]


def _capsule_radii(robot) -> tuple[np.ndarray, str]:
    """Capsule radii [m] per joint, shape (nv,), and where they come from."""
    from .robot.data_file import load_data_file

    reach = robot.chain.reach
    if robot.data_file is not None and Path(robot.data_file).is_file():
        value = load_data_file(Path(robot.data_file)).get("collision_radius_mm")
        if value is not None:
            r = np.broadcast_to(np.asarray(value, dtype=float) * 1e-3, (robot.nv,)).copy()
            if not np.all(np.isfinite(r) & (r > 0)):
                raise TaskError(f"robot data file {robot.data_file}: collision_radius_mm must be positive")
            return r, f"collision_radius_mm of {Path(robot.data_file).name}"
    r = CAPSULE_RADIUS_OF_REACH * reach
    return np.full(robot.nv, r), f"{r * 1000:.0f} mm ({CAPSULE_RADIUS_OF_REACH:.0%} of its reach)"


def _capsules(robot) -> tuple[pin.GeometryModel, str]:
    """Capsules from each joint's origin to the next one's (the last to the tip), in the joint's frame."""
    model, chain = robot.model, robot.chain
    radii, source = _capsule_radii(robot)
    geom = pin.GeometryModel()
    for j in range(robot.nv):
        end = chain.place_p[j + 1] if j + 1 < robot.nv else chain.tip_p
        length = float(np.linalg.norm(end))
        name = _link_of_joint(model, j + 1)
        if length < 1e-9:  # a joint at the next one's origin (a spherical wrist): a ball
            shape, placement = coal.Sphere(radii[j]), pin.SE3.Identity()
        else:
            z = end / length
            a = np.cross([0.0, 0.0, 1.0], z)
            if np.linalg.norm(a) < 1e-12:
                R = np.eye(3) if z[2] > 0 else np.diag([1.0, -1.0, -1.0])
            else:
                R = pin.exp3(a / np.linalg.norm(a) * math.acos(max(-1.0, min(1.0, z[2]))))
            shape, placement = coal.Capsule(radii[j], length), pin.SE3(R, 0.5 * end)
        geom.addGeometryObject(pin.GeometryObject(f"{name}_capsule", j + 1, 0, placement, shape))
    note = f"robot {robot.name!r} has no collision geometry in its URDF: its links are capsules of radius {source}"
    return geom, note


def robot_geometry(robot, mode: str) -> tuple[pin.GeometryModel, str]:
    """The robot's link geometry for ``mode`` (auto, mesh, convex, capsules) and a note (empty when none).

    Returns:
        the geometry model on ``robot.model``, and a one-line note when it is not what was asked for.
    """
    text = None if mode == "capsules" else _resolved_urdf(robot)
    if text is None:
        return _capsules(robot)
    try:
        geom = pin.buildGeomFromUrdfString(robot.model, text, pin.GeometryType.COLLISION)
    except Exception:  # a link of a locked joint, a mesh coal cannot read: capsules, and say so
        geom = None
    if geom is None or geom.ngeoms == 0:
        return _capsules(robot)
    if mode in ("auto", "convex"):
        for o in geom.geometryObjects:
            if isinstance(o.geometry, coal.BVHModelBase):
                o.geometry.buildConvexHull(True, "Qt")
                o.geometry = o.geometry.convex
    return geom, ""


def obstacle_shape(o: Obstacle) -> coal.CollisionGeometry:
    """The coal shape of an obstacle (a mesh as a BVH of its triangles, scaled to m)."""
    if o.kind == "box":
        return coal.Box(*o.size)
    if o.kind == "cylinder":
        return coal.Cylinder(o.size[0], o.size[1])
    if o.kind == "sphere":
        return coal.Sphere(o.size[0])
    import trimesh

    try:
        mesh = trimesh.load(str(o.mesh), force="mesh")
    except Exception as e:  # trimesh raises many kinds on a bad file
        raise TaskError(f"obstacle {o.name!r}: mesh {str(o.mesh)!r} cannot be read ({e}); export STL or OBJ") from None
    v = np.asarray(mesh.vertices, dtype=float) * np.asarray(o.size)
    t = np.asarray(mesh.faces, dtype=int)
    if not len(t):
        raise TaskError(f"obstacle {o.name!r}: mesh {str(o.mesh)!r} has no triangles; export a surface mesh")
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(t), len(v))
    bvh.addVertices(v)
    bvh.addTriangles(t)
    bvh.endModel()
    return bvh


def _threads() -> int:
    """The broad-phase pool's threads: the cores this process may run on, at most ``MAX_THREADS``."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_THREADS))


class Cell:
    """The robot and the cell as one Pinocchio model and geometry (cached state of a task's collision checks).

    Args:
        robot: the task's robot.
        obstacles: the obstacles (world frame).
        options: the task's ``collision:`` block.

    Raises:
        TaskError: an ``allow`` pair names an unknown link or obstacle, or an obstacle encloses the robot.
    """

    def __init__(self, robot, obstacles: tuple[Obstacle, ...], options: CollisionOptions):
        self.robot, self.obstacles, self.options = robot, tuple(obstacles), options
        arm, self.note = robot_geometry(robot, options.geometry)
        base = pin.Model()
        jid = base.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "cell_base")
        fid = base.addFrame(pin.Frame("cell_base_frame", jid, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        world = pin.GeometryModel()
        for o in self.obstacles:
            world.addGeometryObject(pin.GeometryObject(f"obstacle:{o.name}", 0, 0, o.placement, obstacle_shape(o)))
        self.model, self.geom = pin.appendModel(base, robot.model, world, arm, fid, pin.SE3.Identity())
        n_obs = len(self.obstacles)
        self.names = [o.name for o in self.obstacles] + [
            _link_of_joint(robot.model, g.parentJoint) if g.parentJoint else self._fixed_link(robot.model, g)
            for g in arm.geometryObjects
        ]
        self.joint_of = [0] * n_obs + [g.parentJoint for g in arm.geometryObjects]  # arm joint (0: the base)
        self.links = tuple(dict.fromkeys(self.names[n_obs:]))
        self._check_allow(robot)
        self.data = self.model.createData()
        pairs = self._pairs(n_obs)
        for a, b in pairs:
            self.geom.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = tuple(pairs)
        self.gdata = pin.GeometryData(self.geom)
        for r in self.gdata.collisionRequests:
            r.security_margin = options.clearance
        self.threads = _threads()
        self.pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(self.model, self.geom, self.threads)
        for gd in self.pool.getGeometryDatas():
            for r in gd.collisionRequests:
                r.security_margin = options.clearance
        self.configurations_checked = 0

    def __getstate__(self) -> dict:  # Pinocchio's pools do not pickle: a Dask worker builds its own
        return {"robot": self.robot, "obstacles": self.obstacles, "options": self.options}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["robot"], state["obstacles"], state["options"])

    @staticmethod
    def _fixed_link(model: pin.Model, g) -> str:
        name = model.frames[g.parentFrame].name if g.parentFrame < len(model.frames) else ""
        return name or g.name.rsplit("_", 1)[0]

    def _check_allow(self, robot) -> None:
        known = set(self.names)
        for a, b in self.options.allow:
            for x in (a, b):
                if x not in known:
                    raise TaskError(
                        f"collision.allow names {x!r}, which is neither a link nor an obstacle; links: "
                        f"{', '.join(self.links)}; obstacles: {', '.join(o.name for o in self.obstacles) or 'none'}"
                    )

    def _pairs(self, n_obs: int) -> list[tuple[int, int]]:
        """Geometry index pairs to check: links x obstacles, and the self pairs (see the module docstring)."""
        skip = {frozenset(p) for p in self.options.allow}
        if self.options.srdf is not None:
            skip |= {frozenset(p) for p in srdf_disabled_pairs(self.options.srdf)}
        n = len(self.names)
        pairs = [
            (i, k)
            for i in range(n_obs)
            for k in range(n_obs, n)
            if frozenset((self.names[i], self.names[k])) not in skip
        ]
        if self.options.self_collision:
            candidates = [
                (a, b)
                for a in range(n_obs, n)
                for b in range(a + 1, n)
                if abs(self.joint_of[a] - self.joint_of[b]) > 1
                and self.names[a] != self.names[b]
                and frozenset((self.names[a], self.names[b])) not in skip
            ]
            home = np.clip(np.zeros(self.robot.nv), self.robot.urdf_lower, self.robot.urdf_upper)
            q = base_configurations(np.zeros((1, 6)), home[None])[:, 0]
            gd = pin.GeometryData(self.geom)
            pin.updateGeometryPlacements(self.model, self.data, self.geom, gd, q)
            for a, b in candidates:
                req, res = coal.CollisionRequest(), coal.CollisionResult()
                oa, ob = self.geom.geometryObjects[a], self.geom.geometryObjects[b]
                if not coal.collide(oa.geometry, gd.oMg[a], ob.geometry, gd.oMg[b], req, res):
                    pairs.append((a, b))
        return pairs

    # -- checks ---------------------------------------------------------------

    def collides(
        self, X: np.ndarray, U: np.ndarray, owner: np.ndarray | None = None, parts: np.ndarray | None = None
    ) -> np.ndarray:
        """Which (base, configuration) pairs are in collision or closer than the clearance.

        Args:
            X: base vectors [m, rad], shape (K, 6) (or (6,) for one base); with ``owner``, each base once, (B, 6).
            U: URDF joint values [rad], shape (K, nv).
            owner: the row of X of each configuration, shape (K,) (the base's part of the configuration is made
                once per base), or None.
            parts: :func:`base_parts` of X when the caller has them (a caller that checks many batches of the
                same bases makes them once), or None.

        Returns:
            bool, shape (K,).
        """
        U = np.asarray(U, dtype=float).reshape(-1, self.robot.nv)
        out = np.zeros(len(U), dtype=bool)
        if not self.pairs or not len(U):
            return out
        X = np.asarray(X, dtype=float).reshape(-1, 6)
        if owner is None:
            owner = np.zeros(len(U), dtype=int) if len(X) == 1 else np.arange(len(U))
            if len(X) != 1 and len(X) != len(U):
                raise ValueError(f"{len(X)} bases for {len(U)} configurations")
        parts = base_parts(X) if parts is None else parts
        self.configurations_checked += len(U)
        for a in range(0, len(U), BATCH):
            q = np.ascontiguousarray(np.hstack([parts[owner[a : a + BATCH]], U[a : a + BATCH]]).T)
            threads = self.threads if q.shape[1] >= PARALLEL_MIN else 1  # each configuration on its own: same answer
            out[a : a + BATCH] = pin.computeCollisionsInParallel(threads, self.pool, q, True)
        return out

    def colliding_pair(self, x_b: np.ndarray, u: np.ndarray) -> tuple[str, str] | None:
        """The first colliding pair (link, obstacle or link) of one configuration, or None."""
        q = base_configurations(np.asarray(x_b, dtype=float)[None], np.asarray(u, dtype=float)[None])[:, 0]
        pin.computeCollisions(self.model, self.data, self.geom, self.gdata, q, False)
        for k, (a, b) in enumerate(self.pairs):
            if self.gdata.collisionResults[k].isCollision():
                return self._named(a, b)
        return None

    def _named(self, a: int, b: int) -> tuple[str, str]:
        n_obs = len(self.obstacles)
        return (self.names[b], self.names[a]) if a < n_obs else (self.names[a], self.names[b])

    def clearance(self, X: np.ndarray, U: np.ndarray) -> Clearance:
        """The least distance over the checked pairs and the configurations (base X, URDF U), shape (K, 6), (K, nv)."""
        U = np.asarray(U, dtype=float).reshape(-1, self.robot.nv)
        X = np.broadcast_to(np.asarray(X, dtype=float), (len(U), 6))
        best = Clearance(math.inf, ("", ""), -1)
        if not self.pairs:
            return best
        Q = base_configurations(X, U)
        for k in range(len(U)):
            i = pin.computeDistances(self.model, self.data, self.geom, self.gdata, Q[:, k])
            d = float(self.gdata.distanceResults[i].min_distance)
            if d < best.distance:
                best = Clearance(d, self._named(*self.pairs[i]), k)
        return best

    def distances(self, x_b: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, list[coal.DistanceResult]]:
        """Every checked pair's distance [m], shape (P,), and coal's results (nearest points in the world)."""
        q = base_configurations(np.asarray(x_b, dtype=float)[None], np.asarray(u, dtype=float)[None])[:, 0]
        pin.computeDistances(self.model, self.data, self.geom, self.gdata, q)
        res = list(self.gdata.distanceResults)
        return np.array([r.min_distance for r in res]), res

    def path_samples(self, ua: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint-interpolated samples of moves ua -> ub (URDF [rad]), shapes (K, nv) each.

        Returns:
            the samples (sum of (n_k - 1) rows: the end points, already checked as poses, are left out) and
            the move each sample belongs to, shape (rows,).
        """
        ua, ub = np.atleast_2d(ua), np.atleast_2d(ub)
        steps = np.maximum(np.ceil(np.abs(ub - ua).max(axis=1) / self.options.path_step), 1).astype(int)
        owner = np.repeat(np.arange(len(ua)), steps - 1)
        if not len(owner):
            return np.zeros((0, self.robot.nv)), owner
        first = np.repeat(np.cumsum(steps - 1) - (steps - 1), steps - 1)
        s = (np.arange(len(owner)) - first + 1) / steps[owner]
        return ua[owner] + s[:, None] * (ub - ua)[owner], owner

    def paths_collide(
        self, X: np.ndarray, ua: np.ndarray, ub: np.ndarray, parts: np.ndarray | None = None
    ) -> np.ndarray:
        """Which moves ua -> ub (URDF [rad], shape (K, nv)) with bases X (K, 6) collide between their ends.

        The samples of :meth:`path_samples` (``s = j / n``, j = 1 .. n - 1) are checked coarse to fine and made
        only when checked: first every j divisible by ``PATH_STRIDES[0]`` (64), then those by the next stride
        not yet checked, ..., then the rest, each round only for the moves not found colliding yet. A colliding
        move is usually found among its first few samples. After the first round, conservative advancement
        (:meth:`.motion_bounds.Advancement.prove`, where :attr:`advancement` is enabled) proves stretches from both
        ends of each move free, and only the samples between them are checked; nothing is called colliding
        without a sample, so the answer is that of checking every sample.
        """
        ua, ub = np.atleast_2d(ua), np.atleast_2d(ub)
        out = np.zeros(len(ua), dtype=bool)
        if not self.pairs or not len(ua):
            return out
        X = np.broadcast_to(X, (len(ua), 6))
        parts = base_parts(X) if parts is None else parts  # (:meth:`collides`' ``parts``), made once here
        steps = np.maximum(np.ceil(np.abs(ub - ua).max(axis=1) / self.options.path_step), 1).astype(int)
        lo, hi = np.zeros(len(ua), dtype=int), steps.copy()
        strides = (*PATH_STRIDES, 1)
        for level, stride in enumerate(strides):
            if level == ADVANCE_AFTER and self.advancement.enabled:
                # the stretches proven free by conservative advancement need no more samples
                at = np.nonzero(~out & (steps > 1))[0]
                if len(at):
                    Xa = np.ascontiguousarray(X[at], dtype=float)
                    lo[at], hi[at] = self.advancement.prove(Xa, ua[at], ub[at], steps[at], parts[at])
            live = np.nonzero(~out & (steps > stride) & (hi - lo > 1))[0]
            if not len(live):  # (not break: a finer stride may still have samples of shorter moves)
                continue
            counts = (steps[live] - 1) // stride  # j = stride * t, t = 1 .. counts, below the end
            owner = np.repeat(live, counts)
            t = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts) + 1
            keep = (stride * t > lo[owner]) & (stride * t < hi[owner])
            if level:  # the multiples of the coarser stride were checked in the round before
                keep &= t % (strides[level - 1] // stride) != 0
            owner, t = owner[keep], t[keep]
            if not len(owner):
                continue
            s = (stride * t / steps[owner])[:, None]
            hit = self.collides(X, ua[owner] + s * (ub - ua)[owner], owner, parts)
            out[owner[hit]] = True
        return out

    @property
    def advancement(self):
        """The cell's conservative advancement along paths (:class:`.motion_bounds.Advancement`), built once."""
        adv = self.__dict__.get("_advancement")
        if adv is None:
            from .motion_bounds import Advancement

            adv = self._advancement = Advancement(self)
        return adv

    def path_hit(self, x_b: np.ndarray, ua: np.ndarray, ub: np.ndarray) -> tuple[tuple[str, str] | None, float]:
        """The first colliding sample of one move: its pair and where along the move (0..1), or (None, nan)."""
        samples, _ = self.path_samples(ua, ub)
        hit = self.collides(x_b, samples)
        if not hit.any():
            return None, math.nan
        k = int(np.argmax(hit))
        return self.colliding_pair(x_b, samples[k]), (k + 1) / (len(samples) + 1)

    def check_home(self, base_vector: np.ndarray) -> None:
        """An obstacle that holds the base's origin or every joint of the robot at home is a modelling error.

        Raises:
            TaskError: naming the obstacle and the fix.
        """
        from .poses import pose_from_vector

        T_b = pose_from_vector(base_vector)
        home = np.clip(np.zeros(self.robot.nv), self.robot.urdf_lower, self.robot.urdf_upper)
        origins = [T_b.act(p) for p in self.robot.chain.frames(home).p]
        for o in self.obstacles:
            if o.contains(T_b.translation):
                raise TaskError(
                    f"obstacle {o.name!r} encloses the robot's base (at {np.round(T_b.translation * 1000, 1).tolist()} "
                    "mm); move the obstacle or the base (base.initial)"
                )
            if all(o.contains(p) for p in origins):
                raise TaskError(f"obstacle {o.name!r} encloses the robot at home; move or shrink the obstacle")


def cell_of(task) -> Cell | None:
    """The task's :class:`Cell`, built once per task and kept on it (None when nothing is checked).

    Raises:
        TaskError: see :class:`Cell`, :meth:`Cell.check_home`.
    """
    if not (task.obstacles or task.collision.self_collision):
        return None
    if getattr(task, "visit_order", None) is not None and task.collision.paths:
        raise TaskError(
            "collision.paths with order: free is not supported yet (the moves depend on the order chosen); "
            "use order: fixed or paths: false"
        )
    cell = task.__dict__.get("_cell")
    if cell is None:
        from .poses import vector_from_pose

        cell = Cell(task.robot, task.obstacles, task.collision)
        cell.check_home(vector_from_pose(task.base))
        object.__setattr__(task, "_cell", cell)
    return cell


def no_free_base(prob, seeds: np.ndarray) -> str:
    """The one-line message of a search that found no collision-free base, naming the closest pair.

    Args:
        prob: the optimizer's problem (its evaluator, x0 and free DOFs).
        seeds: the free coordinates tried, shape (K, k).

    Returns:
        e.g. "no collision-free base: every choice of solutions collides at the 37 of 257 bases tried that reach
        every pose (e.g. pose 2 on branch ... hits 'oven' with 'forearm_link'); add a via point or move the obstacle".
    """
    ev = prob.evaluator
    X = np.tile(prob.x0, (len(seeds), 1))
    X[:, prob.free] = seeds
    res = ev.evaluate_many(X, branch=prob.task.branch)
    hits = np.nonzero(res.collides)[0] if res.collides is not None else np.zeros(0, dtype=int)
    if not len(hits):
        return (
            f"no base pose among {len(seeds)} tried inside base.bounds reaches every pose within the joint limits "
            "(collisions aside); widen the bounds or move the poses"
        )
    detail = ""
    try:
        ev.evaluate(X[hits[0]])
    except CollisionError as e:
        where = f"pose {e.pose_index + 1}" if e.pose_index is not None else f"the move {e.move[0] + 1}->{e.move[1] + 1}"
        if e.pair is not None:
            detail = f" (e.g. {where} hits {e.pair[1]!r} with {e.pair[0]!r})"
    except UnreachableError:
        pass
    return (
        f"no collision-free base: every choice of solutions collides at the {len(hits)} of {len(seeds)} bases tried "
        f"that reach every pose{detail}; add a via point or move the obstacle"
    )


@dataclass(frozen=True)
class PoseClearance:
    """The least distance of one configuration to the cell and its gradient over the base.

    Attributes:
        distance: least distance over the checked pairs [m] (negative inside).
        gradient: d distance / d (x, y, z, w, p, r) [m/m, m/rad], shape (6,), with the joints following the
            base through the IK (``dq/dx_b``), as the constraint of the minimax method needs it.
        pair: (link, obstacle or link).
    """

    distance: float
    gradient: np.ndarray
    pair: tuple[str, str]


def _point_velocity(cell: Cell, g: int, p_w: np.ndarray, x_b: np.ndarray, frames, du_dx: np.ndarray) -> np.ndarray:
    """d p_w / d x_b [m/m, m/rad], shape (3, 6), of a point p_w [m] fixed to geometry g (zero on an obstacle).

    The base part: ``d p_w / d t = I`` and ``d p_w / d rpy = -[p_w - t]_x J_rpy`` (Pinocchio's rpy Jacobian in
    the world); the joint part: ``R_wb (z_i x (p_b - o_i))`` for every joint i up to g's, times ``du/dx_b``.
    """
    if g < len(cell.obstacles):
        return np.zeros((3, 6))
    t = x_b[:3]
    R = pin.rpy.rpyToMatrix(*x_b[3:])
    out = np.zeros((3, 6))
    out[:, :3] = np.eye(3)
    out[:, 3:] = -pin.skew(p_w - t) @ pin.rpy.computeRpyJacobian(x_b[3:], pin.ReferenceFrame.WORLD)
    j = cell.joint_of[g]  # robot joint index: 0 is the base link, 1..nv the arm's joints
    if j:
        p_b = R.T @ (p_w - t)
        dp_du = np.zeros((3, cell.robot.nv))
        for i in range(j):
            if cell.robot.revolute[i]:
                dp_du[:, i] = np.cross(frames.z[i], p_b - frames.p[i])
            else:
                dp_du[:, i] = frames.z[i]
        out += R @ dp_du @ du_dx
    return out


def pose_clearance(cell: Cell, x_b: np.ndarray, u: np.ndarray, du_dx: np.ndarray) -> PoseClearance:
    """The least distance of configuration u [rad] at base x_b [m, rad] and its gradient over the base.

    ``d = n . (v_2 - v_1)`` with n coal's unit normal from the nearest point of the first object to that of the
    second and v the velocities of those points (fixed to their bodies) as the base moves: the nearest points'
    own sliding along the surfaces is tangent to them and does not change d to first order.

    Args:
        du_dx: d u / d x_b, shape (nv, 6) (``C^-1`` times eq. 12's joint Jacobian).
    """
    d, res = cell.distances(x_b, u)
    k = int(np.argmin(d))
    a, b = cell.pairs[k]
    r = res[k]
    frames = cell.robot.chain.frames(np.asarray(u, dtype=float))
    p1, p2 = np.asarray(r.getNearestPoint1()), np.asarray(r.getNearestPoint2())
    n = np.asarray(r.normal, dtype=float)
    v = _point_velocity(cell, b, p2, x_b, frames, du_dx) - _point_velocity(cell, a, p1, x_b, frames, du_dx)
    return PoseClearance(float(d[k]), n @ v, cell._named(a, b))
