"""The cell: obstacles in the world frame and the task's ``collision:`` options, as SI value types.

A task file lists its obstacles in the world frame, in the units of its poses (mm, deg)::

    obstacles:
      - {name: table, box: {size: [1200, 800, 40], xyz: [900, 0, -20], wpr: [0, 0, 0]}}
      - {name: post, cylinder: {radius: 60, length: 1500, xyz: [0, 900, 750]}}
      - {name: ball, sphere: {radius: 100, xyz: [600, 600, 300]}}
      - {name: oven, mesh: {file: oven.stl, scale: 0.001, xyz: [1400, 0, 0], wpr: [0, 0, 90]}}
    collision:
      self: true            # the robot's own links (adjacent ones and those touching at home left out)
      clearance_mm: 10      # every checked pair must stay this far apart
      geometry: auto        # auto | mesh | convex | capsules (the robot's links)
      paths: false          # true: the joint-interpolated moves too, not only the poses
      path_step_deg: 1      # path samples: this step of the largest joint motion
      allow: [[tool0, part]]  # pairs (link, obstacle or link) that may touch
      srdf: robot.srdf      # a MoveIt SRDF: its <disable_collisions> pairs are left out

A box is centred at ``xyz`` (its sides ``size`` along the axes of the ``wpr`` frame); a cylinder's axis
is that frame's z, centred at ``xyz``; a mesh file (STL, OBJ, DAE) is read in its own units times
``scale`` (0.001 for a CAD export in mm) and placed at ``xyz``/``wpr``. See docs/collisions.md.

Inside, an :class:`Obstacle` is SI (m, rad, ``pin.SE3``) and :class:`CollisionOptions` holds the block.
A task without ``obstacles`` and ``collision`` keys has :data:`NO_COLLISIONS`: nothing is checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import TaskError
from .poses import pose_from_mm_deg

KINDS = ("box", "cylinder", "sphere", "mesh")
SIZE_KEYS = {"box": {"size"}, "cylinder": {"radius", "length"}, "sphere": {"radius"}, "mesh": {"file", "scale"}}
GEOMETRIES = ("auto", "mesh", "convex", "capsules")
COLLISION_KEYS = {"self", "clearance_mm", "geometry", "paths", "path_step_deg", "allow", "srdf"}
MESH_SUFFIXES = (".stl", ".obj", ".dae", ".ply")
MM, DEG = 1e-3, math.pi / 180
MAX_MM = 1e7  # 10 km: beyond this a length is a typo


@dataclass(frozen=True)
class Obstacle:
    """One obstacle of the cell, fixed in the world frame (SI).

    Attributes:
        name: the name the results use (``closest: [link, name]``).
        kind: ``box``, ``cylinder``, ``sphere`` or ``mesh``.
        size: box side lengths (x, y, z) [m]; cylinder (radius, length) [m]; sphere (radius,) [m];
            a mesh's scale (sx, sy, sz) (file units -> m).
        placement: the obstacle's frame in the world (box and cylinder centre, mesh origin).
        mesh: the mesh file, absolute, or None.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    placement: pin.SE3
    mesh: Path | None = None

    def bounding_radius(self) -> float:
        """Radius [m] of a sphere about the placement's origin that holds a shape (inf for a mesh: unknown here)."""
        if self.kind == "box":
            return 0.5 * float(np.linalg.norm(self.size))
        if self.kind == "cylinder":
            return float(math.hypot(self.size[0], 0.5 * self.size[1]))
        if self.kind == "sphere":
            return self.size[0]
        return math.inf

    def contains(self, p_world: np.ndarray) -> bool:
        """Whether the world point p [m] lies inside a box, cylinder or sphere (a mesh: False, not decided here)."""
        p = self.placement.actInv(np.asarray(p_world, dtype=float))
        if self.kind == "box":
            return bool(np.all(np.abs(p) <= 0.5 * np.asarray(self.size)))
        if self.kind == "cylinder":
            return bool(math.hypot(p[0], p[1]) <= self.size[0] and abs(p[2]) <= 0.5 * self.size[1])
        if self.kind == "sphere":
            return bool(np.linalg.norm(p) <= self.size[0])
        return False


@dataclass(frozen=True)
class CollisionOptions:
    """The task's ``collision:`` block (SI).

    Attributes:
        self_collision: check the robot's links against each other.
        clearance: the least distance every checked pair keeps [m] (0: touching is a collision).
        geometry: the robot's link geometry: ``auto`` (the URDF's collision meshes as convex hulls,
            capsules when it has none), ``mesh``, ``convex`` or ``capsules``.
        paths: check the joint-interpolated moves, not only the poses.
        path_step: the path samples' spacing in the largest joint motion [rad].
        allow: (link, obstacle-or-link) pairs that are not checked.
        srdf: a MoveIt SRDF whose ``<disable_collisions>`` pairs are not checked, or None.
    """

    self_collision: bool = False
    clearance: float = 0.0
    geometry: str = "auto"
    paths: bool = False
    path_step: float = 1.0 * DEG
    allow: tuple[tuple[str, str], ...] = ()
    srdf: Path | None = None


NO_COLLISIONS = CollisionOptions()


def is_active(obstacles: Sequence[Obstacle], options: CollisionOptions) -> bool:
    """Whether a task checks anything: obstacles, or self-collision on."""
    return bool(obstacles) or options.self_collision


def _number(v, where: str, positive: bool = False) -> float:
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise TaskError(f"{where} must be a number, got {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TaskError(f"{where} must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise TaskError(f"{where} is {v!r}; give a finite number")
    if abs(x) > MAX_MM:
        raise TaskError(f"{where} is {x:g}; values must be within +-{MAX_MM:g} (mm, deg)")
    if positive and not x > 0:
        raise TaskError(f"{where} must be positive, got {x:g}; give the obstacle a size above zero")
    return x


def _numbers(v, n: int, where: str, positive: bool = False) -> list[float]:
    if isinstance(v, bool) or not isinstance(v, (list, tuple)) or len(v) != n:
        raise TaskError(f"{where} must be a list of {n} numbers, got {v!r}")
    return [_number(x, where, positive) for x in v]


def parse_obstacle(entry, where: str, base_dir: Path | None) -> Obstacle:
    """One ``obstacles:`` entry: ``{name: ..., box|cylinder|sphere|mesh: {sizes, xyz: mm, wpr: deg}}``."""
    if not isinstance(entry, Mapping):
        raise TaskError(f"{where} must be a mapping like {{name: table, box: {{size: [x, y, z], xyz: [x, y, z]}}}}")
    kinds = [k for k in KINDS if k in entry]
    unknown = set(map(str, entry)) - {"name", *KINDS}
    if unknown or len(kinds) != 1:
        what = f"unknown key(s) {sorted(unknown)}" if unknown else f"{len(kinds)} shapes"
        raise TaskError(f"{where}: {what}; give a name and one of {', '.join(KINDS)}")
    kind = kinds[0]
    name = entry.get("name")
    if not isinstance(name, str) or not name:
        raise TaskError(f"{where} has no name; give each obstacle a name (the results name it)")
    spec = entry[kind]
    if not isinstance(spec, Mapping):
        raise TaskError(f"{where}.{kind} must be a mapping of its sizes, xyz (mm) and wpr (deg)")
    here = f"{where}.{kind}"
    allowed = SIZE_KEYS[kind] | {"xyz", "wpr"}
    unknown = set(map(str, spec)) - allowed
    if unknown:
        raise TaskError(f"{here} has unknown key(s) {sorted(unknown)}; valid: {', '.join(sorted(allowed))}")
    missing = sorted(SIZE_KEYS[kind] - set(spec) - ({"scale"} if kind == "mesh" else set()))
    if missing:
        raise TaskError(f"{here} has no {', '.join(missing)}; give it (mm)")
    xyz = _numbers(spec.get("xyz", [0, 0, 0]), 3, f"{here}.xyz")
    wpr = _numbers(spec.get("wpr", [0, 0, 0]), 3, f"{here}.wpr")
    placement = pose_from_mm_deg(xyz, wpr)
    mesh = None
    if kind == "box":
        size = tuple(x * MM for x in _numbers(spec["size"], 3, f"{here}.size", positive=True))
    elif kind == "cylinder":
        size = (
            _number(spec["radius"], f"{here}.radius", True) * MM,
            _number(spec["length"], f"{here}.length", True) * MM,
        )
    elif kind == "sphere":
        size = (_number(spec["radius"], f"{here}.radius", True) * MM,)
    else:
        scale = spec.get("scale", 1.0)
        scale = [scale] * 3 if not isinstance(scale, (list, tuple)) else scale
        size = tuple(_numbers(scale, 3, f"{here}.scale", positive=True))
        file = spec["file"]
        if not isinstance(file, str) or not file:
            raise TaskError(f"{here}.file must be the path of an STL, OBJ or DAE file, got {file!r}")
        path = Path(file).expanduser()
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if path.suffix.lower() not in MESH_SUFFIXES:
            raise TaskError(f"{here}.file {file!r} is not a mesh; give an .stl, .obj or .dae file")
        if not path.is_file():
            raise TaskError(f"{here}.file {str(path)!r} does not exist; give the path relative to the task file")
        mesh = path.resolve()
    return Obstacle(name, kind, size, placement, mesh)


def parse_obstacles(raw, base_dir: Path | None = None) -> tuple[Obstacle, ...]:
    """The task file's ``obstacles:`` list (mm, deg) as :class:`Obstacle` values (SI); None gives ()."""
    if raw is None:
        return ()
    if not isinstance(raw, Sequence) or isinstance(raw, (str, bytes)):
        raise TaskError("obstacles must be a list of {name: ..., box|cylinder|sphere|mesh: {...}} entries")
    out = tuple(parse_obstacle(e, f"obstacles[{i}]", base_dir) for i, e in enumerate(raw))
    names = [o.name for o in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise TaskError(f"obstacles: the name(s) {twice} are used twice; give each obstacle its own name")
    return out


def parse_collision(raw, base_dir: Path | None = None) -> CollisionOptions:
    """The task file's ``collision:`` block as :class:`CollisionOptions` (SI); None gives the defaults."""
    if raw is None:
        return CollisionOptions()
    if not isinstance(raw, Mapping):
        raise TaskError(f"collision must be a mapping with keys {', '.join(sorted(COLLISION_KEYS))}")
    unknown = set(map(str, raw)) - COLLISION_KEYS
    if unknown:
        raise TaskError(f"collision has unknown key(s) {sorted(unknown)}; valid: {', '.join(sorted(COLLISION_KEYS))}")
    for key in ("self", "paths"):
        if key in raw and not isinstance(raw[key], bool):
            raise TaskError(f"collision.{key} must be true or false, got {raw[key]!r}")
    clearance = _number(raw.get("clearance_mm", 0.0), "collision.clearance_mm")
    if clearance < 0:
        raise TaskError(f"collision.clearance_mm must be 0 or more, got {clearance:g}")
    geometry = raw.get("geometry", "auto")
    if geometry not in GEOMETRIES:
        raise TaskError(f"collision.geometry must be one of {', '.join(GEOMETRIES)}, got {geometry!r}")
    step = _number(raw.get("path_step_deg", 1.0), "collision.path_step_deg", positive=True)
    if step > 30:
        raise TaskError(f"collision.path_step_deg is {step:g}; use at most 30 deg (1 deg is the default)")
    allow_raw = raw.get("allow") or []
    if not isinstance(allow_raw, list) or not all(
        isinstance(p, (list, tuple)) and len(p) == 2 and all(isinstance(x, str) for x in p) for p in allow_raw
    ):
        raise TaskError(f"collision.allow must be a list of [link, obstacle] name pairs, got {allow_raw!r}")
    srdf = raw.get("srdf")
    if srdf is not None:
        if not isinstance(srdf, str):
            raise TaskError(f"collision.srdf must be the path of a MoveIt .srdf file, got {srdf!r}")
        path = Path(srdf).expanduser()
        path = base_dir / path if not path.is_absolute() and base_dir is not None else path
        if not path.is_file():
            raise TaskError(f"collision.srdf {str(path)!r} does not exist; give the path relative to the task file")
        srdf = path.resolve()
    return CollisionOptions(
        self_collision=bool(raw.get("self", False)),
        clearance=clearance * MM,
        geometry=geometry,
        paths=bool(raw.get("paths", False)),
        path_step=step * DEG,
        allow=tuple((str(a), str(b)) for a, b in allow_raw),
        srdf=srdf,
    )


def srdf_disabled_pairs(path: Path) -> tuple[tuple[str, str], ...]:
    """The ``<disable_collisions link1=... link2=...>`` pairs of a MoveIt SRDF."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise TaskError(f"collision.srdf {str(path)!r} cannot be read ({e}); give a MoveIt SRDF (XML)") from None
    return tuple(
        (d.get("link1", ""), d.get("link2", ""))
        for d in root.iter("disable_collisions")
        if d.get("link1") and d.get("link2")
    )
