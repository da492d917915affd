"""CoBRA base-pose tasks as task files: ``robot-placement import-cobra TASK.json --robot ur10``.

`CoBRA <https://cobra.cps.cit.tum.de>`_ (TUM's benchmark for modular robots, built on Timor) poses
base-placement tasks as reach goals (tool poses in the world frame), obstacles and a region the
robot's base may be placed in. Two JSON forms are read:

* a **digest** such as ``benchmarks/cobra-bpo24/*.json`` (BPO24 tasks): ``goals: [{xyz_m,
  quat_xyzw}]``, ``obstacles: [{id, type: box, size_xyz, center_xyz, quat_xyzw}]`` (or ``type:
  mesh`` with ``parameters: {file, scale}`` and a 4x4 ``T_world``), ``base_region: {x, y, z:
  [lo, hi] m, rotation}``, ``goal_order``, ``source: {tags, ...}``;
* a **Timor task file** as CoBRA serves it: ``header``, ``goals[].goalPose.nominal`` (4x4),
  ``obstacles[].collision`` (Timor geometries with a 4x4 ``pose``), ``constraints`` with
  ``basePlacement`` (``nominal``, ``toleranceProjection``, ``tolerance``) and
  ``allGoalsFulfilled`` / ``allGoalsFulfilledInOrder``.

A Timor ``Box`` is centred at its pose with *full* side lengths ``x, y, z`` (it builds
``hppfcl.Box(x, y, z)``, whose half sides are half of these); its cylinder is ``r`` and the full
length ``z`` along its pose's z, centred; a sphere is ``r``. That is the task file's
``box: {size, xyz, wpr}`` (centred, sides along the ``wpr`` frame), ``cylinder: {radius, length}``
and ``sphere: {radius}``, so sizes carry over (m -> mm) and the pose becomes ``xyz``/``wpr``.

The conversion keeps what the task file can say and writes the rest as comments: goals become
``poses`` in the listed order (``--order free`` writes ``order: free`` where the CoBRA task
leaves the order free), the base region becomes ``base.bounds`` and ``base.free`` (a free base
rotation adds ``w, p, r`` with bounds [-180, 180], [-90, 90], [-180, 180] deg, which cover every
rotation once), and ``collision: {self: true}`` is added (CoBRA tasks require a collision-free
robot). Mesh obstacles whose file is not found are left out with a warning and written as a
comment. See docs/cobra.md.

Inside, :class:`CobraTask` is SI (m, rad, ``pin.SE3``); mm and degrees appear only in the text.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import yaml

from .exceptions import TaskError
from .files import read_bytes
from .poses import pose_to_mm_deg

if TYPE_CHECKING:
    from .robot import Robot

MAX_JSON_BYTES = 10 * 2**20  # a CoBRA task is a few kB; 10 MiB as for task files
ROTATION_BOUNDS_DEG = {"w": (-180.0, 180.0), "p": (-90.0, 90.0), "r": (-180.0, 180.0)}  # every rotation, once
ROTATIONS = ("task", "free", "fixed", "yaw")  # --rotation: the task's, all three angles, none, r only
ORDERS = ("listed", "free")
MM_DECIMALS = 7  # 1e-7 mm = 1e-10 m: below the 1e-9 m the round trip is tested to
DEG_DECIMALS = 10  # 1e-10 deg = 1.7e-12 rad
ORTHONORMAL_TOL = 1e-6  # a rotation matrix of a JSON file (16 digits) is orthonormal far within this
_GOAL_POSE_TYPES = ("reach", "at")  # Timor goals with one goalPose


class CobraError(TaskError):
    """A CoBRA task file that cannot be converted (not CoBRA, a missing key, a bad number)."""


@dataclass(frozen=True)
class CobraObstacle:
    """One obstacle geometry of a CoBRA task, in the world frame (SI).

    Attributes:
        name: the obstacle's ID (``ID[k]`` for the k-th geometry of a composed obstacle).
        kind: ``box``, ``cylinder``, ``sphere`` or ``mesh``.
        size: box full side lengths (x, y, z) [m]; cylinder (radius, length) [m]; sphere (radius,)
            [m]; a mesh's scale (sx, sy, sz) (file units -> m).
        placement: the geometry's frame in the world: a box's, cylinder's or sphere's centre, a mesh's origin.
        mesh: a mesh's file as the task names it (relative to the task's folder), else None.
        note: why a mesh may be unavailable (the digest's ``note``), else "".
    """

    name: str
    kind: str
    size: tuple[float, ...]
    placement: pin.SE3
    mesh: str | None = None
    note: str = ""

    def corners(self) -> np.ndarray:
        """A box's 8 corners in the world frame [m], shape (8, 3), rows in the order of (+-x, +-y, +-z)."""
        if self.kind != "box":
            raise ValueError(f"obstacle {self.name!r} is a {self.kind}, not a box")
        half = 0.5 * np.asarray(self.size)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return (self.placement.rotation @ (signs * half).T).T + self.placement.translation


@dataclass(frozen=True)
class CobraTask:
    """A CoBRA base-pose task (SI).

    Attributes:
        name: the task's name (the digest's ``name``, else the Timor header's ``ID``).
        goals: the goal poses of the tool in the world frame [m], in the listed order.
        goal_ids: the goals' IDs ("" where the file has none).
        obstacles: the obstacle geometries.
        base_nominal: the base's nominal pose in the world frame.
        base_bounds: DOF (x, y, z) -> (lower, upper) [m], world frame; a DOF not listed is not bounded.
        rotation_free: the base may turn freely (CoBRA's "Any base rotation").
        order_free: the goals may be reached in any order (``allGoalsFulfilled``).
        tags: the task's tags.
        notes: (label, text) lines of the original's metadata, kept as comments.
    """

    name: str
    goals: tuple[pin.SE3, ...]
    goal_ids: tuple[str, ...]
    obstacles: tuple[CobraObstacle, ...]
    base_nominal: pin.SE3
    base_bounds: Mapping[str, tuple[float, float]]
    rotation_free: bool
    order_free: bool
    tags: tuple[str, ...] = ()
    notes: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class CobraConversion:
    """A CoBRA task converted into a task file.

    Attributes:
        spec: the task file's mapping (mm, deg), as :func:`robot_placement.task.task_from_dict` reads it.
        text: the task file (YAML, with the original's metadata as comments).
        left_out: one line per obstacle that was left out (a mesh file not found) and why.
        accel_source: where the time model's accelerations come from (for the summary line).
    """

    spec: Mapping
    text: str
    left_out: tuple[str, ...] = ()
    accel_source: str = ""
    cobra: CobraTask | None = field(default=None, repr=False)


# --------------------------------------------------------------------------- reading (JSON -> SI)


def _finite(values, n: int, where: str) -> np.ndarray:
    """n finite numbers of the JSON file (bool is not a number)."""
    if (
        not isinstance(values, (list, tuple))
        or len(values) != n
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    ):
        raise CobraError(f"{where} must be a list of {n} numbers, got {str(values)[:80]}")
    a = np.array(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise CobraError(f"{where} contains {str(values)[:80]}; give finite numbers")
    return a


def _rotation_from_quaternion(q_xyzw, where: str) -> np.ndarray:
    """The rotation of a quaternion (x, y, z, w), any norm > 0 (it is normalized)."""
    q = _finite(q_xyzw, 4, where)
    norm = float(np.linalg.norm(q))
    if not norm > 1e-9:  # a quaternion's scale carries no rotation, but zero carries none at all
        raise CobraError(f"{where} is {list(q_xyzw)}, of norm {norm:g}; a rotation quaternion needs a norm > 0")
    x, y, z, w = q / norm
    return pin.Quaternion(w, x, y, z).matrix()


def _pose_from_matrix(m, where: str) -> pin.SE3:
    """A 4x4 homogeneous transform of the JSON file [m]; its rotation checked orthonormal with det +1."""
    if not isinstance(m, (list, tuple)) or len(m) != 4:
        raise CobraError(f"{where} must be a 4x4 matrix (a list of 4 rows), got {str(m)[:80]}")
    rows = np.array([_finite(r, 4, f"{where} row {i + 1}") for i, r in enumerate(m)])
    R = rows[:3, :3]
    if not np.allclose(rows[3], [0, 0, 0, 1]) or np.abs(R.T @ R - np.eye(3)).max() > ORTHONORMAL_TOL:
        raise CobraError(f"{where} is not a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    if np.linalg.det(R) < 0:
        raise CobraError(f"{where} is a reflection (det < 0), not a rotation")
    u, _, vt = np.linalg.svd(R)  # the nearest rotation: the 16 digits of the file exactly, to 1e-16
    return pin.SE3(u @ vt, rows[:3, 3].copy())


def _positive(values, n: int, where: str) -> tuple[float, ...]:
    a = _finite(values, n, where)
    if not np.all(a > 0):
        raise CobraError(f"{where} must be positive, got {list(values)}; an obstacle needs a size above zero")
    return tuple(float(v) for v in a)


def _mesh_scale(scale, where: str) -> tuple[float, ...]:
    if isinstance(scale, (int, float)) and not isinstance(scale, bool):
        scale = [scale] * 3
    return _positive(scale, 3, where)


def _digest_obstacle(o, i: int) -> CobraObstacle:
    where = f"obstacles[{i}]"
    if not isinstance(o, Mapping):
        raise CobraError(f"{where} must be a mapping with id, type and its geometry")
    name = str(o.get("id") or o.get("ID") or f"obstacle {i + 1}")
    kind = o.get("type")
    if kind == "box":
        for key in ("size_xyz", "center_xyz"):
            if key not in o:
                raise CobraError(f"{where} ({name!r}) is a box without {key!r}; give it in m")
        rotation = _rotation_from_quaternion(o.get("quat_xyzw", [0, 0, 0, 1]), f"{where}.quat_xyzw")
        placement = pin.SE3(rotation, _finite(o["center_xyz"], 3, f"{where}.center_xyz"))
        return CobraObstacle(name, "box", _positive(o["size_xyz"], 3, f"{where}.size_xyz"), placement)
    if kind == "mesh":
        params = o.get("parameters")
        if not isinstance(params, Mapping) or not isinstance(params.get("file"), str) or "T_world" not in o:
            raise CobraError(f"{where} ({name!r}) is a mesh without parameters.file or T_world")
        scale = _mesh_scale(params.get("scale", 1.0), f"{where}.parameters.scale")
        placement = _pose_from_matrix(o["T_world"], f"{where}.T_world")
        return CobraObstacle(name, "mesh", scale, placement, params["file"], str(o.get("note", "")))
    raise CobraError(f"{where} ({name!r}) has type {kind!r}; a digest obstacle is a box or a mesh")


def _timor_geometry(g, name: str, where: str) -> CobraObstacle:
    """One Timor geometry ``{type, parameters, pose}`` (see the module docstring for the sizes)."""
    if not isinstance(g, Mapping) or not isinstance(g.get("parameters"), Mapping):
        raise CobraError(f"{where} must be a Timor geometry {{type, parameters, pose}}")
    kind, p = g.get("type"), g["parameters"]
    placement = _pose_from_matrix(g["pose"], f"{where}.pose") if "pose" in g else pin.SE3.Identity()

    def size(*keys):
        for key in keys:
            if key in p:
                return p[key]
        raise CobraError(f"{where} ({name!r}) is a {kind} without {keys[0]!r}; give it in m")

    if kind == "box":
        sizes = _positive([size("x"), size("y"), size("z")], 3, f"{where}.parameters")
        return CobraObstacle(name, "box", sizes, placement)
    if kind == "cylinder":
        sizes = _positive([size("r", "radius"), size("z", "length")], 2, f"{where}.parameters")
        return CobraObstacle(name, "cylinder", sizes, placement)
    if kind == "sphere":
        return CobraObstacle(name, "sphere", _positive([size("r", "radius")], 1, f"{where}.parameters"), placement)
    if kind == "mesh":
        file = size("file")
        if not isinstance(file, str):
            raise CobraError(f"{where}.parameters.file must be a file name, got {file!r}")
        scale = _mesh_scale(p.get("scale", 1.0), f"{where}.parameters.scale")
        return CobraObstacle(name, "mesh", scale, placement, file.removeprefix("package://"))
    raise CobraError(f"{where} ({name!r}) has type {kind!r}; a Timor geometry is a box, cylinder, sphere or mesh")


def _timor_obstacles(raw) -> tuple[CobraObstacle, ...]:
    out = []
    for i, o in enumerate(raw):
        if not isinstance(o, Mapping) or "collision" not in o:
            raise CobraError(f"obstacles[{i}] must be a Timor obstacle {{ID, collision: [geometries]}}")
        name = str(o.get("ID") or o.get("name") or f"obstacle {i + 1}")
        geometries = o["collision"]
        geometries = [geometries] if isinstance(geometries, Mapping) else geometries
        if not isinstance(geometries, list) or not geometries:
            raise CobraError(f"obstacles[{i}].collision must be a list of geometries")
        for k, g in enumerate(geometries):
            label = name if len(geometries) == 1 else f"{name}[{k}]"
            out.append(_timor_geometry(g, label, f"obstacles[{i}].collision[{k}]"))
    return tuple(out)


def _region(raw, where: str) -> dict[str, tuple[float, float]]:
    bounds = {}
    for dof in ("x", "y", "z"):
        if dof in raw:
            lo, hi = _finite(raw[dof], 2, f"{where}.{dof}")
            if not lo < hi:
                raise CobraError(f"{where}.{dof} must have lower < upper, got [{lo:g}, {hi:g}]")
            bounds[dof] = (float(lo), float(hi))
    return bounds


def _from_digest(data: Mapping, name: str) -> CobraTask:
    goals = []
    for i, g in enumerate(data["goals"]):
        if not isinstance(g, Mapping) or "xyz_m" not in g or "quat_xyzw" not in g:
            raise CobraError(f"goals[{i}] must be {{xyz_m: [x, y, z], quat_xyzw: [x, y, z, w]}}, got {str(g)[:80]}")
        rotation = _rotation_from_quaternion(g["quat_xyzw"], f"goals[{i}].quat_xyzw")
        goals.append(pin.SE3(rotation, _finite(g["xyz_m"], 3, f"goals[{i}].xyz_m")))
    raw_obstacles = data.get("obstacles") or []
    if not isinstance(raw_obstacles, list):
        raise CobraError("obstacles must be a list")
    obstacles = tuple(_digest_obstacle(o, i) for i, o in enumerate(raw_obstacles))
    region = data.get("base_region") or {}
    if not isinstance(region, Mapping):
        raise CobraError("base_region must be a mapping {x, y, z: [lower, upper] m, rotation}")
    if region.get("frame", "world") != "world":
        raise CobraError(f"base_region.frame is {region.get('frame')!r}; only a region in the world frame converts")
    source = data.get("source") if isinstance(data.get("source"), Mapping) else {}
    tags = tuple(str(t) for t in source.get("tags", ()) if isinstance(source.get("tags"), list))
    rotation = str(region.get("rotation", ""))
    order = str(data.get("goal_order", ""))
    notes = [
        (key, str(source[key])) for key in ("benchmark", "task_id", "repo", "path", "commit", "paper") if key in source
    ]
    for key in ("original_robot", "goal_order", "goal_tolerance"):
        if key in data:
            notes.append((key, str(data[key])))
    if rotation:
        notes.append(("base rotation", rotation))
    for key, value in data.items():
        if key.startswith("reference_cycle_time") and isinstance(value, Mapping):
            text = ", ".join(f"{k} {v}" for k, v in value.items())
            notes.append((key.replace("_", " "), text))
    return CobraTask(
        name=str(data.get("name") or name),
        goals=tuple(goals),
        goal_ids=tuple(str(g.get("id", "")) for g in data["goals"]),
        obstacles=obstacles,
        base_nominal=pin.SE3.Identity(),
        base_bounds=_region(region, "base_region"),
        rotation_free=rotation.startswith("unconstrained") or (not rotation and "Any base rotation" in tags),
        order_free=not order.startswith("ordered"),
        tags=tags,
        notes=tuple(notes),
    )


def _from_timor(data: Mapping, name: str) -> CobraTask:
    header = data.get("header") if isinstance(data.get("header"), Mapping) else {}
    goals, ids = [], []
    for i, g in enumerate(data["goals"]):
        if not isinstance(g, Mapping) or "goalPose" not in g:
            kind = g.get("type") if isinstance(g, Mapping) else None
            raise CobraError(
                f"goals[{i}] is a {kind!r} goal without a goalPose; only {' and '.join(_GOAL_POSE_TYPES)} goals "
                "(one tool pose each) convert"
            )
        nominal = g["goalPose"].get("nominal") if isinstance(g["goalPose"], Mapping) else None
        goals.append(_pose_from_matrix(nominal, f"goals[{i}].goalPose.nominal"))
        ids.append(str(g.get("ID", "")))
    constraints = [c for c in data.get("constraints") or [] if isinstance(c, Mapping)]
    types = {c.get("type") for c in constraints}
    placement = next((c for c in constraints if c.get("type") == "basePlacement"), None)
    nominal, bounds, rotation_free = pin.SE3.Identity(), {}, False
    if placement is not None:
        pose = placement.get("pose") or {}
        nominal = _pose_from_matrix(pose.get("nominal", np.eye(4).tolist()), "basePlacement.pose.nominal")
        projection = list(pose.get("toleranceProjection") or [])
        tolerance = list(pose.get("tolerance") or [])
        if len(projection) != len(tolerance):
            raise CobraError("basePlacement.pose: toleranceProjection and tolerance differ in length")
        unknown = [p for p in projection if p not in ("x", "y", "z")]
        if unknown:
            raise CobraError(
                f"basePlacement.pose.toleranceProjection has {unknown}; only a Cartesian x, y, z region converts"
            )
        if not np.allclose(nominal.rotation, np.eye(3), atol=1e-12):
            raise CobraError("basePlacement.pose.nominal is rotated; only a region about an unrotated nominal converts")
        region = dict(zip(projection, tolerance, strict=True))
        bounds = {
            d: (lo + nominal.translation[i], hi + nominal.translation[i])
            for i, d in enumerate("xyz")
            if d in region
            for lo, hi in [_finite(region[d], 2, f"basePlacement tolerance {d}")]
        }
        rotation_free = True  # Timor constrains only the projections listed: the rotation is free
    tags = tuple(str(t) for t in header.get("tags", ()) if isinstance(header.get("tags"), list))
    notes = [(key, str(header[key])) for key in ("ID", "version", "taskName", "date", "author") if key in header]
    return CobraTask(
        name=str(header.get("ID") or name),
        goals=tuple(goals),
        goal_ids=tuple(ids),
        obstacles=_timor_obstacles(data.get("obstacles") or []),
        base_nominal=nominal,
        base_bounds=bounds,
        rotation_free=rotation_free,
        order_free="allGoalsFulfilledInOrder" not in types,
        tags=tags,
        notes=tuple(notes),
    )


def cobra_from_dict(data, name: str = "") -> CobraTask:
    """A CoBRA task from its parsed JSON: a digest (``goals[].xyz_m``) or a Timor task (``goals[].goalPose``).

    Args:
        data: the JSON object.
        name: the task's name when the file gives none (e.g. the file's stem).

    Raises:
        CobraError: not a CoBRA task, no goals, a bad number, a zero quaternion or size.
    """
    if not isinstance(data, Mapping) or not isinstance(data.get("goals"), list):
        raise CobraError(
            "not a CoBRA task: expected a JSON object with a list of goals (a digest's goals[].xyz_m and "
            "quat_xyzw, or a Timor task's header and goals[].goalPose)"
        )
    if len(data["goals"]) < 2:
        raise CobraError(f"the CoBRA task has {len(data['goals'])} goal(s); a task file needs at least 2 poses")
    first = data["goals"][0]
    if isinstance(first, Mapping) and "xyz_m" in first:
        return _from_digest(data, name)
    if isinstance(first, Mapping) and "goalPose" in first or "header" in data:
        return _from_timor(data, name)
    raise CobraError(
        f"not a CoBRA task: goals[0] is {str(first)[:80]}; expected {{xyz_m, quat_xyzw}} or a Timor goal with goalPose"
    )


def read_cobra(path: str | Path) -> CobraTask:
    """Read a CoBRA task JSON file (see :func:`cobra_from_dict`).

    Raises:
        CobraError: unreadable, not JSON, not a CoBRA task, or a bad value (the message starts with the path).
    """
    path = Path(path)
    raw = read_bytes(path, MAX_JSON_BYTES + 1, "CoBRA task", CobraError)
    if len(raw) > MAX_JSON_BYTES:
        raise CobraError(f"{path} is larger than {MAX_JSON_BYTES // 2**20} MiB; a CoBRA task is a short JSON text")
    try:
        data = json.loads(raw.decode("utf-8-sig"), parse_constant=_no_constant)
    except UnicodeDecodeError:
        raise CobraError(f"{path} is not UTF-8 text; a CoBRA task is a JSON file") from None
    except json.JSONDecodeError as e:
        raise CobraError(f"{path} is not JSON ({e.msg} at line {e.lineno}); give a CoBRA task (.json)") from None
    try:
        return cobra_from_dict(data, name=path.stem)
    except CobraError as e:
        raise e.reworded(f"{path}: {e}") from None


def _no_constant(word: str):
    raise json.JSONDecodeError(f"{word} is not a number", word, 0)


# --------------------------------------------------------------------------- writing (SI -> task file)


def _num(x: float, decimals: int) -> str:
    """A number as short as it is exact to ``decimals`` places: 250, -899.729985, 0.5."""
    text = f"{round(float(x), decimals):.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _nums(values, decimals: int) -> str:
    return "[" + ", ".join(_num(v, decimals) for v in values) + "]"


def _pose_text(T: pin.SE3) -> str:
    xyz, wpr = pose_to_mm_deg(T)
    return f"{{xyz: {_nums(xyz, MM_DECIMALS)}, wpr: {_nums(wpr, DEG_DECIMALS)}}}"


def _string(s: str) -> str:
    """A YAML string scalar: bare when YAML reads it back as this string, else JSON's double-quoted form."""
    s = str(s)
    if s and s.replace("_", "a").isalnum() and not s[0].isdigit() and yaml.safe_load(s) == s:
        return s
    return json.dumps(s, ensure_ascii=False)  # valid YAML


def _count(n: int, what: str) -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


def _comment(text: str) -> str:
    return " ".join(str(text).split())


def _find_mesh(file: str, search: Sequence[Path]) -> Path | None:
    for folder in search:
        for candidate in (folder / file, folder / Path(file).name):
            if candidate.is_file():
                return candidate.resolve()
    return None


def _obstacle_text(o: CobraObstacle, mesh_file: str | None = None) -> str:
    xyz, wpr = pose_to_mm_deg(o.placement)
    where = f"xyz: {_nums(xyz, MM_DECIMALS)}, wpr: {_nums(wpr, DEG_DECIMALS)}"
    mm = [v * 1e3 for v in o.size]
    if o.kind == "box":
        shape = f"box: {{size: {_nums(mm, MM_DECIMALS)}, {where}}}"
    elif o.kind == "cylinder":
        shape = f"cylinder: {{radius: {_num(mm[0], MM_DECIMALS)}, length: {_num(mm[1], MM_DECIMALS)}, {where}}}"
    elif o.kind == "sphere":
        shape = f"sphere: {{radius: {_num(mm[0], MM_DECIMALS)}, {where}}}"
    else:
        scale = _num(o.size[0], 12) if len(set(o.size)) == 1 else _nums(o.size, 12)
        shape = f"mesh: {{file: {_string(mesh_file or o.mesh)}, scale: {scale}, {where}}}"
    return f"{{name: {_string(o.name)}, {shape}}}"


def _default_accel(robot) -> tuple[list[float] | None, str]:
    """Accelerations [deg/s^2] for a robot without a data file: those of a shipped task on the same robot."""
    from .files import read_yaml
    from .paper import task_path

    if robot.default_accel is not None:
        return None, f"the data file of {robot.name}"
    for path in sorted(task_path("x").parent.glob("*.yaml")):
        spec = read_yaml(path)
        accel = (spec.get("time_model") or {}).get("accel")
        if spec.get("robot") == robot.name and accel is not None:
            accel = accel if isinstance(accel, list) else [accel] * robot.nv
            return [float(a) for a in accel], f"assumed, as in the shipped task {path.stem}"
    raise CobraError(
        f"robot {robot.name!r} has no joint accelerations (no data file, no shipped task); "
        f"give --accel with {robot.nv} values in deg/s^2, e.g. --accel {','.join(['180'] * robot.nv)}"
    )


def convert_cobra(
    cobra: CobraTask,
    robot: str | Robot,
    *,
    tip: str | None = None,
    accel: Sequence[float] | None = None,
    rotation: str = "task",
    order: str = "listed",
    mesh_dirs: Sequence[str | Path] = (),
    out_dir: str | Path | None = None,
    source: str = "",
    cell: bool = True,
) -> CobraConversion:
    """The task file of a CoBRA task for one robot.

    Long on purpose: the task file written top to bottom, one block per key, each with its comment.

    Args:
        cobra: the task (:func:`read_cobra`).
        robot: the robot the task file names (``ur10``, a path to a .urdf, ...), loaded to check the tip
            and that it takes 6-D poses; or a loaded :class:`~robot_placement.robot.Robot` (its name is written).
        tip: the tip frame; None for the robot's own (``tool0`` for the UR10).
        accel: joint accelerations [deg/s^2], one or one per joint; None for the robot's data file's,
            else those of a shipped task on the same robot.
        rotation: the base's rotation DOFs: ``task`` (w, p, r when the CoBRA task leaves the rotation
            free, none otherwise), ``free`` (w, p, r), ``fixed`` (none) or ``yaw`` (r only).
        order: ``listed`` (the goals in the file's order) or ``free`` (``order: free`` when the CoBRA
            task leaves the order free; the loader must know the key).
        mesh_dirs: folders where mesh obstacles' files are looked up (the task's folder is not known here).
        out_dir: the folder the task file is written to: mesh paths are written relative to it.
        source: the CoBRA file's name, for the header comment.
        cell: write ``obstacles`` and ``collision``; False writes them as comments (a task of reach and
            time only, for a loader without issue 17's keys or to compare with and without the cell).

    Raises:
        CobraError: an option that does not fit (a planar robot, an unknown rotation, ``order: free``
            that this version cannot read).
        RobotNotFoundError, FrameNotFoundError: unknown robot or tip.
    """
    from .robot import load_robot
    from .task import TASK_KEYS

    if rotation not in ROTATIONS:
        raise CobraError(f"rotation {rotation!r} is not one of {', '.join(ROTATIONS)}")
    if order not in ORDERS:
        raise CobraError(f"order {order!r} is not one of {', '.join(ORDERS)}")
    arm = load_robot(robot, tip=tip) if isinstance(robot, (str, os.PathLike)) else robot
    robot = str(robot) if isinstance(robot, (str, os.PathLike)) else arm.name
    if robot.lower().endswith(".urdf"):  # the loader resolves a relative .urdf against the task file's folder
        robot = os.path.relpath(Path(robot).resolve(), out_dir) if out_dir is not None else str(Path(robot).resolve())
    if tip is not None and arm.tip != tip:
        raise CobraError(f"the robot given has the tip {arm.tip!r}, not {tip!r}; load it with tip={tip!r}")
    if arm.task_space != "pose":
        raise CobraError(f"robot {robot!r} is planar; CoBRA goals are 6-D tool poses, give a 6-axis arm such as ur10")
    if accel is None:
        accel, accel_source = _default_accel(arm)
    else:
        accel, accel_source = [float(a) for a in accel], "--accel"
        if len(accel) not in (1, arm.nv) or not all(math.isfinite(a) and a > 0 for a in accel):
            raise CobraError(f"--accel must be 1 or {arm.nv} positive numbers (deg/s^2), got {accel}")

    free = ["x", "y", "z"]
    angles = {
        "task": ["w", "p", "r"] if cobra.rotation_free else [],
        "free": ["w", "p", "r"],
        "fixed": [],
        "yaw": ["r"],
    }
    free += angles[rotation]
    bounds = {d: (lo * 1e3, hi * 1e3) for d, (lo, hi) in cobra.base_bounds.items()}
    bounds.update({d: ROTATION_BOUNDS_DEG[d] for d in free if d in ROTATION_BOUNDS_DEG})
    write_order = order == "free" and cobra.order_free
    if write_order and "order" not in TASK_KEYS:
        raise CobraError("--order free: this version's task files have no order key; convert with --order listed")

    search = [Path(d) for d in mesh_dirs]
    dropped, kept = [], []  # (obstacle, why it is left out); (obstacle, its mesh file as written)
    for o in cobra.obstacles:
        if o.kind != "mesh":
            kept.append((o, None))
            continue
        found = _find_mesh(o.mesh, search)
        if found is None:
            why = o.note or "file not found"
            where = ", ".join(str(d) for d in search) or "no --meshes folder given"
            dropped.append((o, f"obstacle {o.name!r} (mesh {o.mesh}) left out: {why}; looked in {where}"))
            continue
        file = os.path.relpath(found, out_dir) if out_dir is not None else str(found)
        kept.append((o, file))

    lines = [
        f"# Converted from the CoBRA base-pose task {cobra.name} by `robot-placement import-cobra`"
        + (f" ({Path(source).name})" if source else ""),
        "# (docs/cobra.md). Goals: poses in the listed order; boxes centred, full sides.",
    ]
    lines += [f"# {label}: {_comment(text)}" for label, text in cobra.notes]
    if cobra.tags:
        lines.append(f"# tags: {_comment(', '.join(cobra.tags))}")
    if cobra.order_free and not write_order:
        lines.append("# The CoBRA task leaves the goal order free; here the goals are visited in the listed order.")
    description = (
        f"CoBRA task {cobra.name}: {_count(len(cobra.goals), 'goal')}, {_count(len(cobra.obstacles), 'obstacle')}, "
        f"base region {', '.join(f'{d} [{lo:g}, {hi:g}] m' for d, (lo, hi) in cobra.base_bounds.items()) or 'none'}"
        f"{', any base rotation' if cobra.rotation_free else ''}; converted for {arm.name}"
    )
    lines += [f"name: {_string(cobra.name)}", f"description: {_string(description)}", f"robot: {_string(robot)}"]
    if tip is not None:
        lines.append(f"tip: {_string(tip)}")
    lines.append(f"poses:   # the goals: {arm.tip} in the world frame, mm and deg")
    for i, T in enumerate(cobra.goals):
        goal_id = f" ({cobra.goal_ids[i]})" if cobra.goal_ids[i] else ""
        lines.append(f"  - {_pose_text(T)}   # goal {i + 1}{goal_id}")
    lines.append("cycle: false")
    if write_order:
        lines.append("order: free   # CoBRA: allGoalsFulfilled, any order")
    accel_text = _num(accel[0], 6) if len(accel) == 1 else _nums(accel, 6)
    lines.append(f"time_model: {{kind: paper, accel: {accel_text}}}   # deg/s^2, {accel_source}")
    lines.append("branch: auto")
    lines += [
        "base:",
        f"  initial: {_pose_text(cobra.base_nominal)}   # the CoBRA nominal base",
        f"  free: [{', '.join(free)}]",
        "  bounds: {"
        + ", ".join(f"{d}: {_nums(b, MM_DECIMALS)}" for d, b in bounds.items())
        + "}"
        + ("   # mm; deg (every rotation once)" if set(free) & set(ROTATION_BOUNDS_DEG) else "   # mm"),
    ]
    lines.append("obstacles:   # world frame, mm and deg; a box is centred at xyz, its sides along the wpr frame")
    lines += [f"  - {_obstacle_text(o, file)}" for o, file in kept]
    if not kept:
        lines[-1] = lines[-1].replace("obstacles:", "obstacles: []", 1)
    for o, note in dropped:  # as a comment, ready to use once the file is there
        lines.append(f"# {_comment(note)}; with its file:")
        lines.append(f"#  - {_obstacle_text(o)}")
    lines.append("collision: {self: true}   # CoBRA tasks require a collision-free robot")
    if not cell:  # reach and time only: the cell kept as comments
        start = next(i for i, line in enumerate(lines) if line.startswith("obstacles:"))
        lines[start:] = ["# --no-obstacles: the cell is left out; remove the '# ' of these lines to check it", *(
            line if line.startswith("#") else f"# {line}" for line in lines[start:])]  # fmt: skip
    text = "\n".join(lines) + "\n"

    spec = yaml.safe_load(text)  # the text is what it says (tests/test_cobra.py loads it with load_task)
    return CobraConversion(spec, text, tuple(note for _, note in dropped), accel_source, cobra)


def import_cobra(
    path: str | Path,
    robot: str | Robot,
    out: str | Path | None = None,
    *,
    tip: str | None = None,
    accel: Sequence[float] | None = None,
    rotation: str = "task",
    order: str = "listed",
    mesh_dirs: Sequence[str | Path] = (),
    cell: bool = True,
) -> CobraConversion:
    """Read a CoBRA task file and convert it (:func:`read_cobra`, :func:`convert_cobra`); write it to ``out``.

    Mesh files are looked up in ``mesh_dirs`` and then in the CoBRA file's folder.
    """
    from .files import write_atomic

    path = Path(path)
    cobra = read_cobra(path)
    out_dir = None if out is None else (Path(out).parent if str(Path(out).parent) else Path("."))
    if out_dir is not None and not out_dir.is_dir():
        raise CobraError(f"cannot write {out}: the folder {out_dir} does not exist; give a writable --out path")
    conversion = convert_cobra(
        cobra,
        robot,
        tip=tip,
        accel=accel,
        rotation=rotation,
        order=order,
        mesh_dirs=[*mesh_dirs, path.parent],
        out_dir=out_dir,
        source=str(path),
        cell=cell,
    )
    if out is not None:
        try:
            write_atomic(out, conversion.text)
        except OSError as e:
            raise CobraError(f"cannot write {out}: {e.strerror or e}; give a writable --out path") from None
    return conversion


def cli_import_cobra(args) -> int:
    """``robot-placement import-cobra``: the task file on stdout, or written to ``--out`` with a summary line."""
    import sys

    accel = None
    if args.accel is not None:
        try:
            accel = [float(a) for a in args.accel.split(",")]
        except ValueError:
            raise CobraError(f"--accel {args.accel!r} is not a comma-separated list of numbers (deg/s^2)") from None
    conversion = import_cobra(
        args.task,
        args.robot,
        args.out,
        tip=args.tip,
        accel=accel,
        rotation=args.rotation,
        order=args.order,
        mesh_dirs=args.meshes or (),
        cell=not args.no_obstacles,
    )
    for note in conversion.left_out:
        print(f"robot-placement: warning: {note}", file=sys.stderr)
    if args.out is None:
        sys.stdout.write(conversion.text)
        return 0
    spec = conversion.spec
    kept = len(conversion.cobra.obstacles) - len(conversion.left_out)
    print(
        f"wrote {args.out}: {_count(len(spec['poses']), 'pose')}, {_count(kept, 'obstacle')}"
        + (" as comments (--no-obstacles)" if args.no_obstacles else "")
        + (f" ({len(conversion.left_out)} left out)" if conversion.left_out else "")
        + f", base free {' '.join(spec['base']['free'])}, robot {spec['robot']}"
        + f", accelerations {conversion.accel_source}"
    )
    return 0
