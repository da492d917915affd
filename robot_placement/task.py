"""Tasks: a robot, the tip poses it visits in order, a time model and the base's freedom.

A task file is YAML in vendor units (mm, deg, W/P/R)::

    robot: s800            # planar2 | s800 | an example-robot-data name | a path to a .urdf
    tip: tool0             # optional
    poses:                 # tip poses in the world frame, visited in order
      - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}
      - {xyz: [1616, 0, 789], wpr: [160, -90, 19]}
    cycle: false           # true adds the move from the last pose back to the first
    time_model: {kind: paper, accel: 80}   # deg/s^2: one number or one per joint (docs/time-models.md)
    branch: auto           # or a named branch of that robot
    base:
      initial: {xyz: [0, 0, 0], wpr: [0, 0, 0]}
      free: [x, y, z]
      bounds: {x: [-1000, 1000], y: [-1000, 1000], z: [0, 1000]}

The planar arm takes ``{xy: [x, y]}`` poses and base, and ``free: [x, y]``
(``r`` for its yaw). ``base.mount`` (floor, wall, ceiling, free) is a preset of
:mod:`robot_placement.mounts`; ``robot_package_dirs`` (folders, relative to the
task file) find a URDF's ``package://`` meshes; ``controller`` (e.g.
``{j2_j3_interaction: true}``) sets controller options over the robot's data file.
Inside, a :class:`Task` holds everything in SI units.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import BranchNotFoundError, RobotPlacementError, TaskError
from .files import read_yaml
from .mounts import apply_mount
from .obstacles import NO_COLLISIONS, CollisionOptions, Obstacle, parse_collision, parse_obstacles
from .order import ORDER_KEYS, VisitOrder, parse_visit_order
from .poses import BASE_DOFS, DEG, MM, dof_unit, pose_from_mm_deg, vector_from_pose
from .robot import Robot, load_robot
from .timing import KIND_PARAMETERS, TIME_MODEL_KINDS, TimeModel, make_time_model

TASK_KEYS = {
    "visual",
    "robot",
    "tip",
    "poses",
    "cycle",
    "time_model",
    "branch",
    "base",
    "name",
    "description",
    "robot_package_dirs",
    "controller",
    "obstacles",
    "collision",
    *ORDER_KEYS,
}
BASE_KEYS = {"initial", "free", "bounds", "mount", "tolerance", "robust"}
TOLERANCE_KEYS = {"xyz_mm", "wpr_deg"}
DEFAULT_TOLERANCE_MM_DEG = (5.0, 0.5)  # the installation error of a base: +-5 mm, +-0.5 deg on every DOF
TIME_MODEL_KEYS = {"kind", "accel", "velocity", "jerk", "filter_s", "min_accel_time_s"}
PLANAR_DOFS = ("x", "y", "r")


@dataclass(frozen=True, eq=False)
class Task:
    """A placement task, SI units.

    Attributes:
        robot: the robot model.
        poses: tip poses in the world frame [m], visited in order (N >= 2). For a
            planar robot only the x, y of each translation matter.
        time_model: joint-time model (eq. 1-2 or another kind, :mod:`robot_placement.timing`).
        cycle: when True the last pose moves back to the first.
        branch: ``"auto"`` (the fastest single branch for all poses), ``"mixed"``
            (each pose on whichever branch makes the task fastest) or one of
            ``robot.branch_names``.
        base: initial base pose in the world frame.
        free: base DOFs the optimizer may move, a subset of x y z w p r; None for
            x y z (x y for a planar robot).
        bounds: DOF -> (lower, upper) [m or rad] in the world frame.
        name: a label for reports.
        given_wpr: the poses' w, p, r [deg] as the task file gives them (reports show these: at
            p = +-90 deg many triples are one rotation), or None when built in Python.
        obstacles: the cell's obstacles in the world frame (:mod:`robot_placement.obstacles`); () for none.
        collision: what is checked for collisions; :data:`~robot_placement.obstacles.NO_COLLISIONS` (nothing,
            the default) unless the task has obstacles or self-collision on (docs/collisions.md).
        tolerance: half-widths of the installation tolerance box (x, y, z, w, p, r) [m, rad], shape (6,),
            or None for the default +-5 mm / +-0.5 deg (:mod:`robot_placement.robustness`).
        robust: optimize the certified worst case over the tolerance box (``base.robust``).
        visit_order: the rules of a free visiting order (:mod:`robot_placement.order`), or None for
            the listed order.
    """

    robot: Robot
    poses: tuple[pin.SE3, ...]
    time_model: TimeModel
    cycle: bool = False
    branch: str = "auto"
    base: pin.SE3 = field(default_factory=pin.SE3.Identity)
    free: tuple[str, ...] | None = None
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    name: str = ""
    given_wpr: tuple[tuple[float, float, float], ...] | None = None
    obstacles: tuple[Obstacle, ...] = ()
    collision: CollisionOptions = NO_COLLISIONS
    tolerance: np.ndarray | None = None
    robust: bool = False
    visit_order: VisitOrder | None = None

    def __post_init__(self):
        if self.free is None:
            object.__setattr__(self, "free", self.robot.space.default_free)
        object.__setattr__(self, "free", tuple(self.free))
        if len(self.poses) < 2:
            raise TaskError(f"a task needs at least 2 poses, got {len(self.poses)}")
        if self.branch not in ("auto", "mixed") and self.branch not in self.robot.branch_names:
            raise BranchNotFoundError(self.robot.name, self.branch, self.robot.branch_names)
        if self.visit_order is not None:
            self.visit_order.check(len(self.poses))
        if self.time_model.nv != self.robot.nv:
            raise TaskError(f"the time model has {self.time_model.nv} joints, the robot {self.robot.nv}")
        bad = [d for d in self.free if d not in BASE_DOFS]
        if bad:
            raise TaskError(f"base.free has unknown DOF(s) {bad}; use a subset of {' '.join(BASE_DOFS)}")
        for dof, (lo, hi) in self.bounds.items():
            if dof not in BASE_DOFS:
                raise TaskError(f"base.bounds has unknown DOF {dof!r}; use x y z w p r")
            if not (lo < hi):
                raise TaskError(f"base.bounds.{dof} must have lower < upper, got [{lo}, {hi}]")
        if self.robot.task_space == "planar":
            check_planar_base(self.base)
            bad = [d for d in (*self.free, *self.bounds) if d not in PLANAR_DOFS]
            if bad:
                raise TaskError(f"a planar robot's base can only move in x y r, not {sorted(set(bad))}")

    @property
    def moves(self) -> tuple[tuple[int, int], ...]:
        """(start, end) pose indices of every move, in order."""
        n = len(self.poses)
        pairs = tuple((i, i + 1) for i in range(n - 1))
        return pairs + ((n - 1, 0),) if self.cycle else pairs

    @property
    def planar(self) -> bool:
        return self.robot.space.name == "planar"


def check_planar_base(base: pin.SE3) -> None:
    """A planar arm's base must stay in the plane: z = 0, W = P = 0."""
    x_b = vector_from_pose(base)
    if abs(x_b[2]) > 1e-12 or abs(x_b[3]) > 1e-12 or abs(x_b[4]) > 1e-12:
        raise TaskError("a planar robot's base must have z = 0 and W = P = 0; give only x, y (and r)")


MAX_MAGNITUDE = 1e7  # [mm or deg]: 10 km or ~28,000 turns; beyond this an input is a typo


def _number(v, where: str) -> float:
    """One finite number of a task file; YAML 1.1 reads ``1e2`` as a string, which is accepted."""
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise TaskError(f"{where} must contain numbers, got {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TaskError(f"{where} must contain numbers, got {v!r}")
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise TaskError(f"{where} contains {v!r}; give finite numbers")
    if abs(x) > MAX_MAGNITUDE:
        raise TaskError(f"{where} contains {x:g}; values must be within +-{MAX_MAGNITUDE:g} (mm, deg)")
    return x


def number_list(value, n: int | None, where: str) -> list[float]:
    if isinstance(value, bool) or not isinstance(value, (list, tuple)):
        raise TaskError(f"{where} must be a list of {n or 'some'} numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise TaskError(f"{where} must have {n} numbers, got {len(value)}: {value!r}")
    return [_number(v, where) for v in value]


def _mapping(spec: Mapping, key: str, allowed: set[str], where: str) -> Mapping:
    """An optional mapping of the task file, empty when absent, with its keys checked."""
    value = spec.get(key)
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TaskError(f"{where} must be a mapping with keys {', '.join(sorted(allowed))}, got {value!r}")
    unknown = set(value) - allowed
    if unknown:
        raise TaskError(f"{where} has unknown key(s) {sorted(map(str, unknown))}; valid: {', '.join(sorted(allowed))}")
    return value


def parse_pose(entry, planar: bool, where: str, yaw: bool = False) -> pin.SE3:
    """A pose from a task-file entry: ``{xyz: mm, wpr: deg}`` or planar ``{xy: mm}``.

    Args:
        yaw: a planar base may also give ``r`` (deg); a planar tip's orientation is free.
    """
    if not isinstance(entry, Mapping):
        raise TaskError(f"{where} must be a mapping like {{xyz: [x, y, z], wpr: [w, p, r]}}, got {entry!r}")
    if planar:
        keys = {"xy", "r"} if yaw else {"xy"}
        unknown = set(entry) - keys
        if unknown or "xy" not in entry:
            extra = ", optionally r (deg)" if yaw else " (its orientation is free)"
            what = f"unknown key(s) {sorted(map(str, unknown))}" if unknown else "no xy"
            raise TaskError(f"{where}: {what}; a planar pose is {{xy: [x, y]}} (mm){extra}")
        x, y = number_list(entry["xy"], 2, f"{where}.xy")
        r = _number(entry.get("r", 0.0), f"{where}.r")
        return pose_from_mm_deg([x, y, 0.0], [0.0, 0.0, r])
    unknown = set(entry) - {"xyz", "wpr"}
    if unknown or "xyz" not in entry:
        what = f"unknown key(s) {sorted(map(str, unknown))}" if unknown else "no xyz"
        raise TaskError(f"{where}: {what}; a pose is {{xyz: [x, y, z], wpr: [w, p, r]}} (mm, deg)")
    xyz = number_list(entry["xyz"], 3, f"{where}.xyz")
    wpr = number_list(entry.get("wpr", [0.0, 0.0, 0.0]), 3, f"{where}.wpr")
    return pose_from_mm_deg(xyz, wpr)


def _parse_time_model(tm: Mapping, robot: Robot) -> TimeModel:
    """The ``time_model`` mapping (deg/s^2, deg/s, deg/s^3, s; one number or one per joint) as a model (SI).

    ``accel`` defaults to the robot data file's ``accel_deg_s2``; ``velocity`` (trapezoid,
    fanuc, ruckig) to the robot's velocity limits (``robot.velocity_limit``: the data file's
    ``velocity_deg_s``, else the URDF's ``<limit velocity=...>``),
    used as the controller joints' limits. See docs/time-models.md.
    """
    kind = tm.get("kind", "paper")
    if not isinstance(kind, str):
        raise TaskError(f"time_model.kind must be one of {', '.join(TIME_MODEL_KINDS)}, got {kind!r}")

    def values(key: str):
        if key not in tm:
            return None
        v = tm[key]
        return number_list(v if isinstance(v, list) else [v], None, f"time_model.{key}")

    if "accel" in tm:
        accel_rad = np.deg2rad(values("accel"))
    elif robot.default_accel is not None:
        accel_rad = robot.default_accel
    else:
        raise robot.missing_data("accel")  # names time_model.accel (deg/s^2) and the data file's accel_deg_s2
    velocity = values("velocity")
    velocity = None if velocity is None else np.deg2rad(velocity)
    if velocity is None and kind in TIME_MODEL_KINDS and "velocity" in KIND_PARAMETERS[kind]:
        # the URDF's <limit velocity=...>, or the data file's velocity_deg_s; the error names both
        velocity = robot.require_velocity("time_model.velocity")
    jerk = values("jerk")
    return make_time_model(
        kind,
        accel_rad,
        robot.nv,
        velocity=velocity,
        jerk=None if jerk is None else np.deg2rad(jerk),
        filter_s=values("filter_s"),
        min_accel_time_s=values("min_accel_time_s"),
    )


def task_from_dict(spec: Mapping, base_dir: Path | None = None, name: str = "") -> Task:
    """Build a :class:`Task` from the parsed task file (mm, deg).

    Long on purpose: one check per task-file key, in the file's order, each with its own fix-it message.

    Args:
        spec: the YAML mapping.
        base_dir: folder that relative URDF paths are resolved against.
        name: label for reports.
    """
    if not isinstance(spec, Mapping):
        raise TaskError("a task file must be a YAML mapping with at least robot and poses")
    unknown = set(spec) - TASK_KEYS
    if unknown:
        raise TaskError(f"unknown task key(s) {sorted(map(str, unknown))}; valid keys: {', '.join(sorted(TASK_KEYS))}")
    for key in ("robot", "poses"):
        if key not in spec:
            raise TaskError(f"the task has no {key!r}; add it (see docs/task-format.md)")
    for key in ("robot", "tip"):
        if key in spec and not isinstance(spec[key], (str, os.PathLike) if key == "robot" else str):
            what = "a robot name or a path to a .urdf file" if key == "robot" else "a frame name"
            raise TaskError(f"{key} must be {what}, got {str(spec[key])[:80]!r}")
    robot_ref = str(spec["robot"])
    if base_dir is not None and robot_ref.lower().endswith(".urdf") and not Path(robot_ref).is_absolute():
        robot_ref = str(base_dir / robot_ref)
    tip = spec.get("tip")
    package_dirs = spec.get("robot_package_dirs") or []
    if isinstance(package_dirs, (str, os.PathLike)):
        package_dirs = [package_dirs]
    if not isinstance(package_dirs, list) or not all(isinstance(d, (str, os.PathLike)) for d in package_dirs):
        raise TaskError(f"robot_package_dirs must be a list of folders, got {str(package_dirs)[:80]!r}")
    package_dirs = [Path(d).expanduser() for d in package_dirs]
    if base_dir is not None:  # relative to the task file
        package_dirs = [d if d.is_absolute() else base_dir / d for d in package_dirs]
    controller = spec.get("controller")
    if controller is not None and not isinstance(controller, Mapping):
        raise TaskError(f"controller must be a mapping such as {{j2_j3_interaction: true}}, got {controller!r}")
    visual = spec.get("visual", True)
    if not isinstance(visual, bool):
        raise TaskError(f"visual must be true or false (false: kinematics only, no meshes), got {visual!r}")
    with _meshes_wanted(visual):
        robot = load_robot(
            robot_ref, tip=None if tip is None else str(tip), package_dirs=package_dirs, controller=controller
        )
    planar = robot.task_space == "planar"

    raw_poses = spec["poses"]
    if not isinstance(raw_poses, Sequence) or isinstance(raw_poses, (str, bytes)):
        raise TaskError("poses must be a list of poses")
    poses = tuple(parse_pose(p, planar, f"poses[{i}]") for i, p in enumerate(raw_poses))
    _warn_unit_slips(raw_poses, robot)

    cycle = spec.get("cycle", False)
    if not isinstance(cycle, bool):
        raise TaskError(f"cycle must be true or false, got {cycle!r}")

    time_model = _parse_time_model(_mapping(spec, "time_model", TIME_MODEL_KEYS, "time_model"), robot)

    base_spec = apply_mount(_mapping(spec, "base", BASE_KEYS, "base"), planar)
    initial = base_spec.get("initial")
    base = pin.SE3.Identity() if initial is None else parse_pose(initial, planar, "base.initial", yaw=True)
    default_free = ["x", "y"] if planar else ["x", "y", "z"]
    free = base_spec.get("free", default_free)
    if not isinstance(free, list) or not all(isinstance(d, str) for d in free):
        raise TaskError(f"base.free must be a list of DOF names from x y z w p r, got {free!r}")
    if len(set(free)) != len(free):
        raise TaskError(f"base.free names a DOF twice: {free}; name each once")
    bounds_raw = base_spec.get("bounds")
    bounds_raw = {} if bounds_raw is None else bounds_raw
    if not isinstance(bounds_raw, Mapping):
        raise TaskError(f"base.bounds must map DOF names to [lower, upper] (mm or deg), got {bounds_raw!r}")
    bounds = {}
    for dof, pair in bounds_raw.items():
        dof = str(dof)
        lo, hi = number_list(pair, 2, f"base.bounds.{dof}")
        if not lo < hi:
            raise TaskError(f"base.bounds.{dof} must have lower < upper, got [{lo:g}, {hi:g}]")
        bounds[dof] = (lo * dof_unit(dof), hi * dof_unit(dof))

    tolerance = None
    if base_spec.get("tolerance") is not None:
        tol = _mapping(base_spec, "tolerance", TOLERANCE_KEYS, "base.tolerance")
        mm, deg = DEFAULT_TOLERANCE_MM_DEG
        tolerance = tolerance_vector(tol.get("xyz_mm", [mm] * 3), tol.get("wpr_deg", [deg] * 3), planar)
    robust = base_spec.get("robust", False)
    if not isinstance(robust, bool):
        raise TaskError(f"base.robust must be true or false, got {robust!r}")

    task = Task(
        robot=robot,
        poses=poses,
        time_model=time_model,
        cycle=cycle,
        branch=str(spec.get("branch", "auto")),
        base=base,
        free=tuple(free),
        bounds=bounds,
        name=str(spec.get("name", name)),
        given_wpr=None if planar else tuple(tuple(number_list(p.get("wpr", [0, 0, 0]), 3, "wpr")) for p in raw_poses),
        obstacles=parse_obstacles(spec.get("obstacles"), base_dir),
        collision=parse_collision(spec.get("collision"), base_dir),
        tolerance=tolerance,
        robust=robust,
        visit_order=parse_visit_order(spec, len(poses)),
    )
    if task.obstacles or task.collision.self_collision:
        from .collision import cell_of  # the robot's collision model, checked against the obstacles now

        cell_of(task)
    return task


def tolerance_vector(xyz_mm, wpr_deg, planar: bool, where: str = "base.tolerance") -> np.ndarray:
    """Half-widths of the tolerance box (x, y, z, w, p, r) [m, rad] from mm and degrees.

    A planar arm's base moves only in x, y and r: its z, w, p half-widths are 0.

    Raises:
        TaskError: a negative, non-finite or non-numeric half-width (one line, naming ``where``).
    """
    values = []
    for part, unit, key in ((xyz_mm, MM, "xyz_mm"), (wpr_deg, DEG, "wpr_deg")):
        if isinstance(part, (int, float)) and not isinstance(part, bool):
            part = [part] * 3
        if not isinstance(part, (list, tuple, np.ndarray)) or len(part) != 3:
            raise TaskError(f"{where}.{key} must be 3 non-negative numbers (or one for all), got {part!r}")
        for v in part:
            try:
                f = float(v)
            except (TypeError, ValueError):
                raise TaskError(f"{where}.{key} must be non-negative numbers, got {v!r}") from None
            if isinstance(v, bool) or not np.isfinite(f) or f < 0:
                raise TaskError(f"{where}.{key} must be non-negative finite numbers, got {v!r}; e.g. [5, 5, 5]")
            values.append(f * unit)
    delta = np.array(values)
    if planar:
        delta[[2, 3, 4]] = 0.0
    return delta


def _meshes_wanted(visual: bool):
    """A context: with ``visual: false`` (a kinematics-only task) a URDF's missing meshes are not warned about."""
    import contextlib
    import warnings

    from .exceptions import MeshNotFoundWarning

    if visual:
        return contextlib.nullcontext()
    stack = contextlib.ExitStack()
    stack.enter_context(warnings.catch_warnings())
    warnings.simplefilter("ignore", MeshNotFoundWarning)
    return stack


def _warn_unit_slips(raw_poses, robot: Robot) -> None:
    """A :class:`UnitSlipWarning` for poses that look like radians or metres (:func:`.units.unit_slips`)."""
    import warnings

    from .exceptions import UnitSlipWarning
    from .units import unit_slips

    for message in unit_slips(raw_poses, robot):
        warnings.warn(f"poses: {message}", UnitSlipWarning, stacklevel=3)


def load_task(path: str | Path) -> Task:
    """Read a YAML task file (see the module docstring for the format).

    The file is read by :func:`read_yaml` (at most 10 MiB of UTF-8, 100,000 values
    after alias expansion, 32 levels deep; a duplicate key is an error).

    Raises:
        TaskError: unreadable file, YAML syntax error, unknown key, bad value.
        RobotNotFoundError, FrameNotFoundError: unknown robot, tip or branch.
    """
    path = Path(path)
    spec = read_yaml(path, "task file", TaskError)
    try:
        return task_from_dict(spec, base_dir=path.parent, name=path.stem)
    except RobotPlacementError as e:
        raise e.reworded(f"{path}: {e}") from None
