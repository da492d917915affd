"""The 3D view in meshcat (imported on use: ``import robot_placement`` never imports meshcat).

:class:`PlacementViewer` draws a task's scene: a floor grid, the tip poses as
triads numbered in visiting order, the base bounds as a translucent box, the
robot at the initial base as a translucent ghost and at the optimized base in
colour, and the base's path over the optimizer's iterates as a line; in a cell the
obstacles, translucent, and the closest pair at the optimum with its clearance
(:mod:`.cell_view`). Its
animation glides the base along the iterates from the initial pose to the
optimum (the tool held on the first pose), then plays the task at both bases
side by side, each move in real time by the task's time model
(:func:`robot_placement.trajectory.joint_trajectory`); the two task times are
written in the scene.

:func:`export_html` writes the animated scene as one self-contained HTML file
(no server, no network) that plays offline in any browser; meshcat builds that
file from a live server, which is started for it and always stopped.

Example::

    from robot_placement.viz import PlacementViewer, export_html
    export_html(rp.optimize(task), "view.html")      # a file to send
    with PlacementViewer(task, open=True) as viewer:  # live; prints nothing, see viewer.url
        viewer.animate(result)

Above 500 lines on purpose: one scene (robot, ghost, poses, path, labels, animation) drawn by one
viewer class; the pieces share its meshcat handle.
"""

from __future__ import annotations

import contextlib
import functools
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..evaluation import Evaluation, Evaluator
from ..exceptions import RobotPlacementError, UnreachableError
from ..poses import vector_from_pose
from ..task import Task
from ..trajectory import task_duration, task_trajectory
from .report import faster

SCENE_NODE = "scene"
ROBOT_NODE = f"{SCENE_NODE}/robot"
GHOST_NODE = f"{SCENE_NODE}/ghost"
TASK_NODE = f"{SCENE_NODE}/task"
FPS = 30  # animation frames per second
SEARCH_SECONDS = 2.5  # the glide along the iterates lasts about this long [s]
SEARCH_STEP = (0.1, 0.4)  # least and largest time per iterate [s]
HOLD_SECONDS = 0.6  # pause between the glide and the task [s]
END_SECONDS = 1.0  # pause at the end [s]
GHOST_COLOR = (0.2, 0.45, 1.0, 0.5)  # RGBA of the robot at the initial base: a saturated, half-clear blue
PEDESTAL_COLOR = 0x8C8C8C
STICK_COLOR = (1.0, 0.55, 0.0, 1.0)  # RGBA of a robot drawn without meshes
PATH_COLOR = 0xD62728
BOUNDS_COLOR = 0x2CA02C


@dataclass(frozen=True)
class Keyframe:
    """One animation key: where both robots are at time ``t``.

    Attributes:
        t: time from the start of the animation [s].
        base: the coloured robot's base pose in the world frame.
        q: the coloured robot's URDF joint values [rad], shape (nv,).
        ghost_q: the ghost's URDF joint values at the initial base [rad], shape (nv,),
            or None when the initial base reaches no solution.
        phase: ``"search"`` (the base along the iterates) or ``"task"`` (the task played).
    """

    t: float
    base: pin.SE3
    q: np.ndarray
    ghost_q: np.ndarray | None
    phase: str


def _rgba_int(rgba) -> int:
    return int(rgba[0] * 255) * 256**2 + int(rgba[1] * 255) * 256 + int(rgba[2] * 255)


def _triangles(geom) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices [m], faces) of a coal geometry in its own frame: a loaded mesh, a box or a cylinder; else None.

    A cylinder is along its z axis, centred (coal's convention; meshcat's cylinder is turned to it).
    """
    kind = type(geom).__name__
    if "BVH" in kind:
        if geom.num_tris == 0:
            return None
        faces = np.array([[t[i] for i in range(3)] for t in map(geom.tri_indices, range(geom.num_tris))])
        return np.asarray(geom.vertices()), faces
    if kind in ("Box", "Cylinder"):
        import trimesh

        if kind == "Box":
            m = trimesh.creation.box(extents=2.0 * np.asarray(geom.halfSide, dtype=float))
        else:
            m = trimesh.creation.cylinder(radius=float(geom.radius), height=2.0 * float(geom.halfLength), sections=32)
        return np.asarray(m.vertices), np.asarray(m.faces)
    return None


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _align_y(direction: np.ndarray) -> np.ndarray:
    """A rotation taking the y axis (meshcat's cylinder axis) onto ``direction`` (unit)."""
    y = np.array([0.0, 1.0, 0.0])
    v = np.cross(y, direction)
    c = float(np.dot(y, direction))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = pin.skew(v)
    return np.eye(3) + K + K @ K / (1.0 + c)


def _nice_step(extent: float) -> float:
    """A 1-2-5 grid spacing giving about 20 lines over ``extent`` [m]."""
    raw = max(extent, 1e-3) / 20.0
    e = 10.0 ** np.floor(np.log10(raw))
    return float(min((f * e for f in (1.0, 2.0, 5.0, 10.0)), key=lambda s: abs(s - raw)))


def text_png(text: str, color: str = "#111111", fontsize: int = 28) -> tuple[bytes, float]:
    """A text label rendered to a transparent PNG (matplotlib, no display).

    Returns:
        the PNG bytes and the image's width / height.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(0.25 + 0.23 * len(text) * fontsize / 28, 0.6 * fontsize / 28), dpi=100)
    FigureCanvasAgg(fig)
    fig.patch.set_alpha(0.0)
    fig.text(0.5, 0.5, text, ha="center", va="center", fontsize=fontsize, color=color, weight="bold",
             bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": color, "alpha": 0.85})  # fmt: skip
    buf = io.BytesIO()
    fig.savefig(buf, format="png", transparent=True)
    w, h = fig.get_size_inches()
    return buf.getvalue(), float(w / h)


class _Drawing:
    """One robot in the scene (cached state: the meshcat nodes it owns).

    The robot's visual model when it has one (meshes sent as triangles: a copy
    with ``meshPath = ""``, so that Pinocchio's MeshcatVisualizer sends the
    loaded vertices instead of a DAE file path, which meshcat renders only in
    part), else a stick figure: a cylinder between consecutive joint origins
    and to the tip, a sphere at each joint.
    """

    def __init__(self, vis, robot, node: str, color=None):
        from pinocchio.visualize import MeshcatVisualizer

        self.robot = robot
        self.node = node
        self.vis = vis
        vm = robot.visual_model
        self.meshes = vm is not None and len(vm.geometryObjects) > 0
        if self.meshes:
            from .mesh_lod import GHOST_LOD_CELL, GHOST_TRIANGLES, LOD_CELL, VIEW_TRIANGLES, lighter_geometries

            vm = vm.copy()
            cell = (LOD_CELL if color is None else GHOST_LOD_CELL) * robot.chain.reach
            meshes = [o for o in vm.geometryObjects if "BVH" in type(o.geometry).__name__]  # loaded, scaled
            for obj in meshes:
                obj.meshPath = ""
                obj.meshScale = np.ones(3)
            budget = VIEW_TRIANGLES if color is None else GHOST_TRIANGLES
            lighter = lighter_geometries([o.geometry for o in meshes], cell, budget)  # the view needs fewer
            for obj, geometry in zip(meshes, lighter, strict=True):
                if geometry is not None:
                    obj.geometry = geometry
            self.visual_model = vm
            self.viz = MeshcatVisualizer(robot.model, None, vm)
            self.viz.initViewer(viewer=vis)
            self.viz.loadViewerModel(rootNodeName=node, visual_color=None if color is None else list(color))
            self.names = [self.viz.getViewerNodeName(o, pin.GeometryType.VISUAL) for o in vm.geometryObjects]
            if color is not None:
                self._outline(color)
        else:
            self._load_sticks(color or STICK_COLOR)

    def _outline(self, color) -> None:
        """Lines along the creases and borders of each mesh (a child node: it moves with its link).

        A translucent ghost alone reads as a blur where it overlaps the robot; its outline keeps
        its shape (issue 21). The lines are the ghost's colour, darker and opaque.
        """
        import meshcat.geometry as g

        from .mesh_lod import feature_edges

        dark = _rgba_int((0.6 * color[0], 0.6 * color[1], 0.6 * color[2], 1.0))
        for name, obj in zip(self.names, self.visual_model.geometryObjects, strict=True):
            mesh = _triangles(obj.geometry)
            edges = feature_edges(*mesh) if mesh is not None else ()
            if len(edges):
                points = g.PointsGeometry(edges.reshape(-1, 3).T)
                self.vis[f"{name}/outline"].set_object(g.LineSegments(points, g.LineBasicMaterial(color=dark)))

    def _load_sticks(self, color) -> None:
        import meshcat.geometry as g

        mat = g.MeshLambertMaterial(color=_rgba_int(color), opacity=float(color[3]))
        f = self.robot.chain.frames(np.zeros(self.robot.nv))
        pts = np.vstack([np.zeros(3), f.p, f.tip_p[None]])
        size = max(float(np.linalg.norm(pts.max(0) - pts.min(0))), 1e-2)
        r = 0.025 * size
        self.names = []
        for j in range(len(pts) - 1):
            name = f"{self.node}/sticks/link_{j}"
            self.vis[name].set_object(g.Cylinder(1.0, r), mat)  # unit height, scaled to the link per frame
            self.names.append(name)
        for j in range(self.robot.nv):
            name = f"{self.node}/sticks/joint_{j + 1}"
            self.vis[name].set_object(g.Sphere(1.6 * r), mat)
            self.names.append(name)

    def transforms(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Homogeneous transforms of the drawing's nodes in the base frame for URDF joints q [rad]."""
        if self.meshes:
            from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

            vm, vd = self.viz.visual_model, self.viz.visual_data
            pin.forwardKinematics(self.robot.model, self.viz.data, q)
            pin.updateGeometryPlacements(self.robot.model, self.viz.data, vm, vd)
            return {
                name: applyScalingOnHomegeneousTransform(vd.oMg[i].homogeneous, obj.meshScale)
                for i, (name, obj) in enumerate(zip(self.names, vm.geometryObjects, strict=True))
            }
        f = self.robot.chain.frames(np.asarray(q, dtype=float))
        pts = np.vstack([np.zeros(3), f.p, f.tip_p[None]])
        out = {}
        k = 0
        for j in range(len(pts) - 1):
            a, b = pts[j], pts[j + 1]
            d = b - a
            length = float(np.linalg.norm(d))
            T = np.eye(4)
            T[:3, :3] = _align_y(d / length) if length > 1e-9 else np.eye(3)
            T[:3, 1] *= max(length, 1e-6)
            T[:3, 3] = (a + b) / 2
            out[self.names[k]] = T
            k += 1
        for j in range(self.robot.nv):
            out[self.names[k]] = _translation(f.p[j])
            k += 1
        return out

    def place(self, base: pin.SE3, q: np.ndarray) -> None:
        """Put the drawing's base at ``base`` and its joints at q [rad]."""
        self.vis[self.node].set_transform(base.homogeneous)
        for name, T in self.transforms(q).items():
            self.vis[name].set_transform(T)


class PlacementViewer:
    """A meshcat scene of one task (cached state: the meshcat connection and server).

    Args:
        task: the task to show.
        viewer: an existing ``meshcat.Visualizer``; a new one (and its local
            server) is started when None, and stopped by :meth:`close`.
        open: open the scene in a browser.
    """

    def __init__(self, task: Task, viewer=None, open: bool = False):
        try:
            import meshcat
        except ImportError as e:  # pragma: no cover - meshcat is a dependency
            raise RobotPlacementError(f"visualization needs meshcat: {e}; pip install meshcat") from None
        self.task = task
        self._owns_server = viewer is None
        if viewer is None:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL: see ``url``
                viewer = meshcat.Visualizer()
        self.meshcat = viewer
        try:
            self._evaluator = Evaluator(task)
            self._build_static()
            self.robot = _Drawing(self.meshcat, task.robot, ROBOT_NODE)
            self.ghost: _Drawing | None = None
            self.robot.place(task.base, self._first_q(task.base))
            if open:
                self.meshcat.open()
        except BaseException:
            self.close()
            raise

    # -- life cycle -----------------------------------------------------------

    def close(self) -> None:
        """Stop the meshcat server this viewer started (no-op for a viewer passed in); safe to call twice."""
        window = self.meshcat.window
        if not self._owns_server:
            return
        sock = getattr(window, "zmq_socket", None)
        if sock is not None and not sock.closed:
            sock.close(linger=0)
        proc = getattr(window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        for stream in (getattr(proc, "stdout", None), getattr(proc, "stderr", None)):
            if stream is not None:
                stream.close()

    def __enter__(self) -> PlacementViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        return self.meshcat.url()

    # -- the scene ------------------------------------------------------------

    def _first_q(self, base: pin.SE3) -> np.ndarray:
        """The joints at the first tip pose with the base at ``base`` (the neutral pose if unreachable)."""
        try:
            return self._evaluator.evaluate(vector_from_pose(base)).q[0]
        except UnreachableError:
            return pin.neutral(self.task.robot.model)

    def _extent(self, bases=()) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners [m] of the poses, the bases, the bounds and the arm's reach around the bases."""
        task = self.task
        pts = [p.translation for p in task.poses] + [task.base.translation] + [b.translation for b in bases]
        lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
        for k, dof in enumerate("xyz"):
            if dof in task.bounds:
                lo[k] = min(lo[k], task.bounds[dof][0])
                hi[k] = max(hi[k], task.bounds[dof][1])
        return lo, hi

    def _build_static(self) -> None:
        import meshcat.geometry as g

        task, vis = self.task, self.meshcat
        lo, hi = self._extent()
        reach = task.robot.chain.reach
        if not task.planar:
            lo[2], hi[2] = min(lo[2], 0.0), max(hi[2], 0.5 * reach)
        self.center = (lo + hi) / 2
        self.size = float(max(np.max(hi - lo), reach))
        self.top, self.top_y = float(hi[2]), float(hi[1])
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        vis["/Background"].set_property("bottom_color", [0.82, 0.84, 0.87])
        vis[SCENE_NODE].set_transform(_translation(-self.center))
        # floor grid over the scene and the arm's reach around the initial base, at z = 0
        lo, hi = np.minimum(lo, task.base.translation - reach), np.maximum(hi, task.base.translation + reach)
        step = _nice_step(max(hi[0] - lo[0], hi[1] - lo[1]))
        xs = np.arange(np.floor(lo[0] / step), np.ceil(hi[0] / step) + 1) * step
        ys = np.arange(np.floor(lo[1] / step), np.ceil(hi[1] / step) + 1) * step
        seg = [([x, ys[0], 0], [x, ys[-1], 0]) for x in xs] + [([xs[0], y, 0], [xs[-1], y, 0]) for y in ys]
        vertices = np.array([p for s in seg for p in s], dtype=np.float32).T
        vis[f"{SCENE_NODE}/floor"].set_object(
            g.LineSegments(g.PointsGeometry(vertices), g.LineBasicMaterial(color=0xAAAAAA, opacity=0.6))
        )
        # task poses: triads numbered in visiting order
        scale = 0.06 * self.size if task.planar else 0.12 * self.size
        for k, pose in enumerate(task.poses):
            node = vis[f"{TASK_NODE}/pose_{k + 1}"]
            node.set_object(g.triad(scale))
            node.set_transform(pose.homogeneous)
            self._label(f"{TASK_NODE}/label_{k + 1}", str(k + 1), pose.translation + [0, 0, 0.5 * scale],
                        0.06 * self.size, "#1f4e9c")  # fmt: skip
        # base bounds as a translucent box
        blo, bhi = task.base.translation.copy(), task.base.translation.copy()
        for k, dof in enumerate("xyz"):
            if dof in task.bounds:
                blo[k], bhi[k] = task.bounds[dof]
        dims = np.maximum(bhi - blo, 0.002 * self.size)
        node = vis[f"{SCENE_NODE}/bounds"]
        node.set_object(g.Box(dims.tolist()), g.MeshLambertMaterial(color=BOUNDS_COLOR, opacity=0.08))
        node.set_transform(_translation((blo + bhi) / 2))
        if task.obstacles:  # the cell, translucent, in the world frame (views/cell_view.py)
            from .cell_view import draw_obstacles

            draw_obstacles(vis, task)

    def _label(self, node: str, text: str, position, height: float, color: str = "#111111") -> None:
        """A text label at ``position`` [m] (scene frame), ``height`` [m] tall, always facing the camera."""
        import meshcat.geometry as g

        png, aspect = text_png(text, color)
        sprite, material = _sprite_classes()
        # depthTest off: a label is drawn over the robots and the box, never hidden behind them
        obj = sprite(material(map=g.ImageTexture(image=g.PngImage(png)), transparent=True, depthTest=False))
        T = _translation(position)
        T[:3, :3] = np.diag([height * aspect, height, 1.0])
        self.meshcat[node].set_object(obj)
        self.meshcat[node].set_transform(T)

    def _camera(self, bases=()) -> None:
        """The camera looking at the scene's centre from the front, above; across the line between two bases.

        With the initial and the optimal base given, the camera looks at right angles to the line
        between them (from the front side of it), so that neither robot hides the other.
        """
        d = (1.0 if self.task.planar else 1.25) * self.size
        if self.task.planar:
            eye = np.array([0.1, -0.35, 1.0]) * d
        else:
            eye = np.array([0.55, -0.8, 0.45]) * d
            eye[:2] = camera_side(bases, eye[:2], self.size)
        # meshcat's camera lives in a y-up frame: (x, z, -y) of the world
        self.meshcat["/Cameras/default/rotated/<object>"].set_property("position", [eye[0], eye[2], -eye[1]])

    def show(self, evaluation: Evaluation, pose: int = 0) -> None:
        """Put the coloured robot's base where ``evaluation`` has it, its tool at tip pose ``pose`` (0-based)."""
        self.robot.place(evaluation.base, evaluation.q[pose])

    def draw(self, result) -> None:
        """Add what an ``OptimizationResult`` shows: the ghost at the initial base, the base's path, the times."""
        import meshcat.geometry as g

        vis, opt, init = self.meshcat, result.optimal, result.initial
        if init is not None and self.ghost is None:
            self.ghost = _Drawing(vis, self.task.robot, GHOST_NODE, GHOST_COLOR)
        if self.ghost is not None:
            self.ghost.place(init.base, init.q[0])
        self.show(opt)
        if opt.collision is not None:  # the closest pair at the optimum and its clearance
            from .cell_view import draw_closest

            draw_closest(self, self.task, opt)
        path = np.asarray(result.history, dtype=float)[:, :3] if len(result.history) else opt.base_vector[None, :3]
        path = np.vstack([path, opt.base_vector[None, :3]])
        if len(path) >= 2:
            vis[f"{SCENE_NODE}/base_path"].set_object(
                g.Line(g.PointsGeometry(path.T.astype(np.float32)), g.LineBasicMaterial(color=PATH_COLOR, linewidth=3))
            )
            vis[f"{SCENE_NODE}/base_points"].set_object(
                g.Points(g.PointsGeometry(path.T.astype(np.float32)), g.PointsMaterial(size=0.012 * self.size,
                                                                                       color=PATH_COLOR))
            )  # fmt: skip
        # the two task times, stacked above the scene
        h = 0.05 * self.size
        top = self.center.copy()
        up = np.array([0.0, 0.0, 1.4 * h])  # screen up: +z, or +y for a planar task seen from above
        if self.task.planar:
            top[1] = self.top_y + 0.08 * self.size
            up = up[[1, 2, 0]]
        else:
            top[2] = self.top + 0.25 * self.size
        text = f"optimized base ({result.method}): {opt.time:.3f} s"
        if result.improvement_pct is not None:
            text += f", {faster(result.improvement_pct)}"
        self._label(f"{SCENE_NODE}/time_optimal", text, top, h, "#a05000")
        if init is not None:
            self._label(f"{SCENE_NODE}/time_initial", f"initial base (ghost): {init.time:.3f} s",
                        top + up, h, "#1f4e9c")  # fmt: skip
        self._camera([b for b in (None if init is None else init.base, opt.base) if b is not None])
        for name, base in (("pedestal_optimal", opt.base), ("pedestal_initial", None if init is None else init.base)):
            if base is not None:
                self._pedestal(f"{SCENE_NODE}/{name}", base)

    def _pedestal(self, node: str, base: pin.SE3) -> None:
        """A grey column from the floor up to a base mounted above it, upright (nothing for a ceiling mount)."""
        import meshcat.geometry as g

        height = float(base.translation[2])
        if self.task.planar or height <= 0.01 * self.size or base.rotation[2, 2] < 0.5:
            return
        side = 0.12 * self.task.robot.chain.reach
        self.meshcat[node].set_object(
            g.Box([side, side, height]), g.MeshLambertMaterial(color=PEDESTAL_COLOR, opacity=0.45)
        )
        self.meshcat[node].set_transform(_translation(base.translation - [0.0, 0.0, height / 2]))

    def keyframes(self, result, fps: int = FPS) -> list[Keyframe]:
        """The keys of :meth:`animate`.

        First the base along ``result.history`` (one key per iterate the IK reaches on the
        optimum's branch, the tool on the first pose; about ``SEARCH_SECONDS`` in all), then
        the optimum, a pause, and the task played at the optimal and the initial base at once,
        sampled at ``fps`` by the time model's profile.
        """
        init, opt = result.initial, result.optimal
        ghost0 = None if init is None else init.q[0]
        search = []
        for x in result.history:
            try:
                ev = self._evaluator.evaluate(x, branch=result.branch)
            except UnreachableError:  # an iterate the optimizer rejected
                continue
            search.append((ev.base, ev.q[0]))
        search.append((opt.base, opt.q[0]))
        dt = float(np.clip(SEARCH_SECONDS / max(len(search) - 1, 1), *SEARCH_STEP))
        dt = round(dt * fps) / fps
        frames = [Keyframe(k * dt, b, q, ghost0, "search") for k, (b, q) in enumerate(search)]
        t0 = frames[-1].t + round(HOLD_SECONDS * fps) / fps
        tm, robot = self.task.time_model, self.task.robot
        span = max(task_duration(opt.moves), 0.0 if init is None else task_duration(init.moves))
        ts = np.arange(int(np.ceil(span * fps - 1e-9)) + 1) / fps
        q_opt = robot.from_controller(task_trajectory(tm, opt.q_controller, opt.moves, ts))
        q_init = None if init is None else robot.from_controller(task_trajectory(tm, init.q_controller, init.moves, ts))
        for k, t in enumerate(ts):
            frames.append(Keyframe(t0 + t, opt.base, q_opt[k], None if q_init is None else q_init[k], "task"))
        last = frames[-1]
        frames.append(Keyframe(last.t + END_SECONDS, last.base, last.q, last.ghost_q, "task"))
        return frames

    def animate(self, result, fps: int = FPS, repetitions: int = 1) -> list[Keyframe]:
        """Draw ``result`` (:meth:`draw`) and send its animation to meshcat; returns the keyframes.

        Args:
            result: an ``OptimizationResult`` of this task.
            fps: animation frames per second.
            repetitions: how many times the browser plays it.
        """
        from meshcat.animation import Animation

        self.draw(result)
        frames = self.keyframes(result, fps)
        anim = Animation(default_framerate=fps)
        for f in frames:
            with anim.at_frame(self.meshcat, int(round(f.t * fps))) as frame:
                frame[ROBOT_NODE].set_transform(f.base.homogeneous)
                for name, T in self.robot.transforms(f.q).items():
                    frame[name].set_transform(T)
                if self.ghost is not None and f.ghost_q is not None:
                    for name, T in self.ghost.transforms(f.ghost_q).items():
                        frame[name].set_transform(T)
        self.meshcat.set_animation(anim, play=True, repetitions=repetitions)
        return frames

    # -- output ---------------------------------------------------------------

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (meshcat's viewer and the scene inline)."""
        return self.meshcat.static_html()

    def export_html(self, path) -> Path:
        """Write :meth:`static_html` to ``path``; returns the path."""
        path = Path(path)
        path.write_text(self.static_html(), encoding="utf-8")
        return path

    def show_in_notebook(self, height: int = 480):
        """The scene inline in Jupyter: an ``IPython.display.HTML`` with the static page in an iframe srcdoc.

        It keeps playing in a saved notebook (no server behind it).
        """
        from IPython.display import HTML

        return HTML(iframe_srcdoc(self.static_html(), height))


def camera_side(bases, default: np.ndarray, size: float) -> np.ndarray:
    """The camera's horizontal offset [m]: ``default`` turned to right angles with the line between two bases.

    Args:
        bases: the initial and the optimal base (``pin.SE3``), or fewer (then ``default`` is kept).
        default: the horizontal offset from the scene's centre to the eye [m], shape (2,).
        size: the scene's size [m]; bases closer than 5 % of it keep ``default``.

    Returns:
        the offset, as long as ``default``, on the side of the line that ``default`` is on.
    """
    if len(bases) < 2:
        return default
    v = np.asarray(bases[-1].translation[:2] - bases[0].translation[:2], float)
    if np.linalg.norm(v) < 0.05 * size:
        return default
    h = np.array([-v[1], v[0]]) / np.linalg.norm(v)
    return np.linalg.norm(default) * (h if np.dot(h, default) >= 0 else -h)


def iframe_srcdoc(html: str, height: int = 480) -> str:
    """An ``<iframe>`` whose ``srcdoc`` holds the page ``html`` (escaped), ``height`` pixels tall."""
    escaped = html.replace("&", "&amp;").replace('"', "&quot;")
    # wrapped in a <div>: IPython's HTML warns about (and would prefer IFrame for) a bare <iframe>,
    # but IFrame takes a URL, not a self-contained page
    return (
        f'<div><iframe srcdoc="{escaped}" style="width: 100%; height: {int(height)}px; border: 1px solid #ccc" '
        'title="3D view"></iframe></div>'
    )


@functools.cache
def _sprite_classes():
    """Sprite and SpriteMaterial for meshcat (which has none): labels that face the camera."""
    import meshcat.geometry as g

    class SpriteMaterial(g.GenericMaterial):
        _type = "SpriteMaterial"

    class Sprite(g.Object):
        """A three.js Sprite: a textured square that always faces the camera (geometry unused)."""

        _type = "Sprite"

        def __init__(self, material):
            super().__init__(g.Box([1.0, 1.0, 1.0]), material)

    return Sprite, SpriteMaterial


def export_html(result, path, task: Task | None = None) -> Path:
    """Write the animated scene of an optimization as one self-contained HTML file.

    A meshcat server is started to build the scene and stopped before returning
    (also on error); the file needs neither.

    Args:
        result: an ``OptimizationResult``.
        path: the file to write.
        task: the task optimized; default the one the result was computed for
            (``result.task`` when present).

    Returns:
        the path written.
    """
    task = task if task is not None else getattr(result, "task", None)
    if task is None:
        raise RobotPlacementError("export_html needs the task: pass task=... (the result does not hold it)")
    with PlacementViewer(task) as viewer:
        viewer.animate(result)
        return viewer.export_html(path)


def scene_html(task: Task, result) -> str:
    """The animated scene of ``result`` as an HTML page string (a server started and stopped for it)."""
    with PlacementViewer(task) as viewer:
        viewer.animate(result)
        return viewer.static_html()
