"""The study file: its schema (tasks x robots x mounts x methods) and the items it expands to."""

from __future__ import annotations

import glob
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..exceptions import RobotPlacementError, TaskError, one_line
from ..files import read_yaml
from ..mounts import MOUNTS
from ..optimize import METHODS
from ..task import BASE_KEYS, number_list

STUDY_KEYS = {"tasks", "robots", "mounts", "methods", "seed", "n_seeds", "reports", "name", "description", "robust"}
ROBOT_KEYS = {"robot", "accel", "tip"}
COLUMNS = (
    "task",
    "robot",
    "mount",
    "method",
    "status",
    "initial_time_s",
    "time_s",
    "gain_pct",
    "x_mm",
    "y_mm",
    "z_mm",
    "w_deg",
    "p_deg",
    "r_deg",
    "branch",
    "evaluations",
    "wall_s",
    "error",
    "worst_time_s",
    "robust_feasible",
)
FORMAT_VERSION = 1  # of the item files; part of every key
ROTATION_BOUND_DEG = 180.0  # a free rotation without a bound in the task moves within +-180 deg


# -- the study file ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotChoice:
    """A robot that replaces each task's own (``ref`` None: the task's own robot).

    Attributes:
        label: how the rows name it.
        ref: a robot name or an absolute URDF path, or None.
        accel_deg: accelerations [deg/s^2], one or one per joint; None: the robot's data file.
        tip: tip frame; None: the robot's own.
    """

    label: str
    ref: str | None = None
    accel_deg: tuple[float, ...] | None = None
    tip: str | None = None


@dataclass(frozen=True)
class MountChoice:
    """A mount: a preset of :data:`robot_placement.mounts.MOUNTS` or an explicit base (task-file form).

    Attributes:
        name: how the rows name it.
        preset: the preset's name, or None for an explicit base.
        base: the explicit ``base`` mapping (mm, deg) that replaces the task's, or None.
    """

    name: str
    preset: str | None = None
    base: Mapping | None = None


@dataclass(frozen=True)
class Study:
    """A parsed study file.

    Attributes:
        path: the study file, or None.
        tasks: the task files (absolute), in order, each once.
        task_labels: how the rows name them (relative to the study file's folder where possible).
        robots: the robots; ``(RobotChoice("", None),)`` keeps each task's own.
        mounts: the mounts.
        methods: optimization methods (``global`` by default).
        seed: the global method's Sobol seed.
        n_seeds: the global method's number of Sobol seeds.
        reports: write a per-item HTML report (when the package has a report function: it draws maps and
            figures, seconds per item).
        name: a label.
        robust: optimize the certified worst case over each task's tolerance box (``optimize --robust``).
    """

    path: Path | None
    tasks: tuple[Path, ...]
    task_labels: tuple[str, ...]
    robots: tuple[RobotChoice, ...]
    mounts: tuple[MountChoice, ...]
    methods: tuple[str, ...] = ("global",)
    seed: int = 0
    n_seeds: int = 256
    reports: bool = False
    name: str = ""
    robust: bool = False

    def items(self) -> list[Item]:
        """Every combination task x robot x mount x method, in that order (task files read here)."""
        out = []
        for path, label in zip(self.tasks, self.task_labels, strict=True):
            spec, read_error, digest = _read_task(path)
            for robot in self.robots:
                for mount in self.mounts:
                    for method in self.methods:
                        item = Item(
                            key="",
                            task=label,
                            task_path=str(path),
                            spec=spec,
                            read_error=read_error,
                            robot=robot,
                            mount=mount,
                            method=method,
                            seed=self.seed,
                            n_seeds=self.n_seeds,
                            reports=self.reports,
                            robust=self.robust,
                        )
                        out.append(replace(item, key=item_key(item, digest)))
        return out


@dataclass(frozen=True)
class Item:
    """One combination of a study (everything a worker needs; pickles small).

    Attributes:
        key: stable hash of the task file (path and content), robot, mount, method, seed and n_seeds.
        task: the task's label; task_path: its file (absolute).
        spec: the task file's mapping as read, or None when it could not be read.
        read_error: why it could not be read, or None.
    """

    key: str
    task: str
    task_path: str
    spec: Mapping | None
    read_error: str | None
    robot: RobotChoice
    mount: MountChoice
    method: str
    seed: int
    n_seeds: int
    reports: bool = False
    robust: bool = False


def _read_task(path: Path) -> tuple[Mapping | None, str | None, str]:
    """The task file's mapping (or why it cannot be read) and a digest of its bytes."""
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        digest = "unreadable"
    try:
        return read_yaml(path, "task file", TaskError), None, digest
    except RobotPlacementError as e:
        return None, one_line(e, limit=None), digest


def item_key(item: Item, digest: str) -> str:
    """A stable hash (20 hex digits) of what an item's result depends on."""
    payload = {
        "v": FORMAT_VERSION,
        "task": item.task,
        "digest": digest,
        "robot": [item.robot.label, item.robot.ref, item.robot.accel_deg, item.robot.tip],
        "mount": [item.mount.name, item.mount.preset, item.mount.base],
        "method": item.method,
        "seed": item.seed,
        "n_seeds": item.n_seeds if item.method == "global" else None,
        **({"robust": True} if item.robust else {}),  # the keys of studies without it are unchanged
    }
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _names_list(value, where: str, what: str) -> list:
    if value is None:
        return []
    if isinstance(value, (str, Mapping)):
        value = [value]
    if not isinstance(value, Sequence) or isinstance(value, (bytes, bytearray)):
        raise TaskError(f"{where} must be a list of {what}, got {str(value)[:80]!r}")
    return list(value)


def _parse_tasks(raw, base_dir: Path) -> tuple[tuple[Path, ...], tuple[str, ...]]:
    entries = _names_list(raw, "tasks", "task file paths or globs")
    if not entries:
        raise TaskError("the study has no tasks; add tasks: [path/to/task.yaml, tasks/*.yaml] (relative to the file)")
    paths: list[Path] = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, (str, os.PathLike)):
            raise TaskError(f"tasks[{i}] must be a path or glob (a string), got {str(entry)[:80]!r}")
        text = os.path.expanduser(str(entry))
        full = text if os.path.isabs(text) else str(base_dir / text)
        if glob.has_magic(text):
            found = sorted(glob.glob(full, recursive=True))
            if not found:
                raise TaskError(f"tasks[{i}] {entry!r} matches no file (relative to {base_dir}); check the pattern")
            paths += [Path(p) for p in found]
        else:
            paths.append(Path(full))  # a missing file is an error row, not a failed study
    unique: list[Path] = []
    for p in paths:
        p = Path(os.path.abspath(p))
        if p not in unique:
            unique.append(p)
    labels = []
    for p in unique:
        rel = os.path.relpath(p, base_dir)
        labels.append(Path(rel).as_posix() if not rel.startswith("..") else p.as_posix())
    return tuple(unique), tuple(labels)


def _parse_robots(raw, base_dir: Path) -> tuple[RobotChoice, ...]:
    if raw is None:
        return (RobotChoice(label="", ref=None),)
    entries = _names_list(raw, "robots", "robot names, URDF paths or {robot: NAME, accel: deg/s^2}")
    if not entries:
        raise TaskError("robots is empty; leave it out to keep each task's robot, or name robots")
    out: list[RobotChoice] = []
    for i, entry in enumerate(entries):
        where = f"robots[{i}]"
        accel = tip = None
        if isinstance(entry, Mapping):
            unknown = set(entry) - ROBOT_KEYS
            if unknown:
                raise TaskError(
                    f"{where} has unknown key(s) {sorted(map(str, unknown))}; valid: {', '.join(sorted(ROBOT_KEYS))}"
                )
            if "robot" not in entry:
                raise TaskError(f"{where} has no robot; write {{robot: NAME, accel: deg/s^2}}")
            if "accel" in entry:
                a = entry["accel"]
                accel = tuple(number_list(a if isinstance(a, list) else [a], None, f"{where}.accel"))
                if not accel or any(v <= 0 for v in accel):
                    raise TaskError(f"{where}.accel must be accelerations > 0 (deg/s^2), got {a!r}")
            if "tip" in entry:
                if not isinstance(entry["tip"], str):
                    raise TaskError(f"{where}.tip must be a frame name, got {entry['tip']!r}")
                tip = entry["tip"]
            entry = entry["robot"]
        if not isinstance(entry, (str, os.PathLike)) or not str(entry):
            raise TaskError(f"{where} must be a robot name or a path to a .urdf file, got {str(entry)[:80]!r}")
        label = str(entry)
        ref = label
        if ref.lower().endswith(".urdf") and not os.path.isabs(os.path.expanduser(ref)):
            ref = str(base_dir / ref)
        choice = RobotChoice(label=label, ref=ref, accel_deg=accel, tip=tip)
        if any(c.label == label and (c.accel_deg, c.tip) == (accel, tip) for c in out):
            raise TaskError(f"{where} {label!r} is listed twice; list each robot once")
        if any(c.label == label for c in out):
            label = f"{label} #{sum(c.label.startswith(label) for c in out) + 1}"
            choice = replace(choice, label=label)
        out.append(choice)
    return tuple(out)


def _parse_mounts(raw) -> tuple[MountChoice, ...]:
    entries = _names_list(raw, "mounts", "mount presets or {name: ..., initial: ..., free: ..., bounds: ...}")
    if raw is None:
        entries = ["floor"]
    if not entries:
        raise TaskError("mounts is empty; leave it out for floor, or list presets: floor, wall, ceiling, free")
    allowed = {"name"} | set(BASE_KEYS)
    out: list[MountChoice] = []
    for i, entry in enumerate(entries):
        where = f"mounts[{i}]"
        if isinstance(entry, str):
            if entry not in MOUNTS:
                raise TaskError(
                    f"{where} {entry!r} is not a mount preset; use one of {', '.join(MOUNTS)} or an explicit "
                    "{name: ..., initial: {xyz: [..], wpr: [..]}, free: [..], bounds: {..}}"
                )
            choice = MountChoice(name=entry, preset=entry)
        elif isinstance(entry, Mapping):
            unknown = set(entry) - allowed
            if unknown:
                raise TaskError(
                    f"{where} has unknown key(s) {sorted(map(str, unknown))}; valid: {', '.join(sorted(allowed))}"
                )
            name = entry.get("name")
            if not isinstance(name, str) or not name:
                raise TaskError(f"{where} needs a name (a string), e.g. {{name: pedestal, initial: ...}}")
            if "initial" in entry and not isinstance(entry["initial"], Mapping):
                raise TaskError(f"{where}.initial must be a mapping like {{xyz: [x, y, z], wpr: [w, p, r]}} (mm, deg)")
            if "free" in entry and (
                not isinstance(entry["free"], list) or not all(isinstance(d, str) for d in entry["free"])
            ):
                raise TaskError(f"{where}.free must be a list of DOF names from x y z w p r, got {entry['free']!r}")
            if "bounds" in entry and not isinstance(entry["bounds"], Mapping):
                raise TaskError(f"{where}.bounds must map DOF names to [lower, upper] (mm or deg)")
            for dof, pair in (entry.get("bounds") or {}).items():
                number_list(pair, 2, f"{where}.bounds.{dof}")
            base = {k: v for k, v in entry.items() if k != "name"}
            choice = MountChoice(name=name, preset=None, base=json.loads(json.dumps(base, default=str)))
        else:
            raise TaskError(f"{where} must be a preset name or a mapping, got {str(entry)[:80]!r}")
        if any(c.name == choice.name for c in out):
            raise TaskError(f"{where}: the mount name {choice.name!r} is used twice; give each mount its own name")
        out.append(choice)
    return tuple(out)


def _int(value, where: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise TaskError(f"{where} must be a whole number >= {least}, got {value!r}")
    return int(value)


def study_from_dict(spec: Mapping, base_dir: Path | str = ".", path: Path | None = None) -> Study:
    """Build a :class:`Study` from a study file's mapping; paths are relative to ``base_dir``.

    Raises:
        TaskError: an unknown key or a value of the wrong type (the message says how to fix it).
    """
    if not isinstance(spec, Mapping):
        raise TaskError("a study file must be a YAML mapping with at least tasks: [...] (see docs/study.md)")
    unknown = set(spec) - STUDY_KEYS
    if unknown:
        raise TaskError(
            f"unknown study key(s) {sorted(map(str, unknown))}; valid keys: {', '.join(sorted(STUDY_KEYS))}"
        )
    if "tasks" not in spec:
        raise TaskError("the study has no tasks; add tasks: [path/to/task.yaml, tasks/*.yaml] (relative to the file)")
    base_dir = Path(os.path.abspath(base_dir))
    tasks, labels = _parse_tasks(spec["tasks"], base_dir)
    methods = _names_list(spec.get("methods", ["global"]), "methods", "method names")
    if not methods or any(m not in METHODS for m in methods) or len(set(methods)) != len(methods):
        raise TaskError(f"methods must list each of {', '.join(METHODS)} at most once, got {spec.get('methods')!r}")
    reports = spec.get("reports", False)
    if not isinstance(reports, bool):
        raise TaskError(f"reports must be true or false, got {reports!r}")
    robust = spec.get("robust", False)
    if not isinstance(robust, bool):
        raise TaskError(f"robust must be true or false, got {robust!r}")
    for key in ("name", "description"):
        if key in spec and not isinstance(spec[key], str):
            raise TaskError(f"{key} must be a string, got {spec[key]!r}")
    return Study(
        path=path,
        tasks=tasks,
        task_labels=labels,
        robots=_parse_robots(spec.get("robots"), base_dir),
        mounts=_parse_mounts(spec.get("mounts")),
        methods=tuple(methods),
        seed=_int(spec.get("seed", 0), "seed", 0),
        n_seeds=_int(spec.get("n_seeds", 256), "n_seeds", 1),
        reports=reports,
        name=str(spec.get("name", path.stem if path else "")),
        robust=robust,
    )


def load_study(path: str | Path) -> Study:
    """Read a study file (YAML, read like a task file: UTF-8, bounded, no duplicate keys).

    Raises:
        TaskError: unreadable file, unknown key, wrong type; the message names the file.
    """
    path = Path(path)
    spec = read_yaml(path, "study file", TaskError)
    try:
        return study_from_dict(spec, base_dir=path.parent, path=Path(os.path.abspath(path)))
    except RobotPlacementError as e:
        raise TaskError(f"study file {path}: {e}") from None
