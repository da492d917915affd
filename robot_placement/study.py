"""Placement studies: many tasks x robots x mounts x methods in one run, on Dask.

A study file (YAML, see docs/study.md) names task files, and optionally robots that replace
each task's robot, mounts (presets of :data:`robot_placement.mounts.MOUNTS` or explicit bases)
and optimization methods. Every combination is an *item*: one Dask task that builds the task,
optimizes the base (:func:`robot_placement.optimize.optimize`) and returns one result row.

:func:`run` starts a ``LocalCluster`` (one process per core, one thread each) unless given a
``distributed.Client`` (e.g. ``Client("tcp://scheduler:8786")`` for a real cluster). With an
output folder every finished item is written at once to ``items/<key>.json`` (a temporary file
and ``os.replace``), and ``results.csv`` and ``index.html`` are rebuilt from the item files at
the end; a re-run with the same folder computes only the items without a file. An item that
fails (a bad task file, an unreachable mount, any :class:`RobotPlacementError`) is a row with
status ``error`` and a one-line message; a worker that dies is replaced by its nanny and its
items run again elsewhere (up to ``distributed.scheduler.allowed-failures`` times).

Units: the rows are in mm, deg and s, as the task files; SI inside.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import html
import io
import json
import os
import sys
import time
import uuid
import warnings
from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .exceptions import BranchNotFoundError, RobotDataMissingError, RobotPlacementError, TaskError
from .files import read_yaml, write_atomic
from .optimize import METHODS
from .task import _number_list

STUDY_KEYS = {"tasks", "robots", "mounts", "methods", "seed", "n_seeds", "reports", "name", "description"}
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
)
FORMAT_VERSION = 1  # of the item files; part of every key
ROTATION_BOUND_DEG = 180.0  # a free rotation without a bound in the task moves within +-180 deg
HTML_REPORT_FUNCTIONS = (  # probed with hasattr at run time: per-item reports only if one exists
    ("robot_placement.report", "report_html"),
    ("robot_placement.report", "optimization_to_html"),
    ("robot_placement.html_report", "report_html"),
)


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


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _read_task(path: Path) -> tuple[Mapping | None, str | None, str]:
    """The task file's mapping (or why it cannot be read) and a digest of its bytes."""
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        digest = "unreadable"
    try:
        return read_yaml(path, "task file", TaskError), None, digest
    except RobotPlacementError as e:
        return None, _one_line(e), digest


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
                accel = tuple(_number_list(a if isinstance(a, list) else [a], None, f"{where}.accel"))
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
    from .mounts import MOUNTS
    from .task import BASE_KEYS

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
                _number_list(pair, 2, f"{where}.bounds.{dof}")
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


# -- one item ----------------------------------------------------------------------------------


def _robot_spec(spec: Mapping, robot: RobotChoice) -> dict:
    """The task mapping with the study's robot in place of the task's own (tip and accelerations with it)."""
    spec = dict(spec)
    if robot.ref is None:
        return spec
    spec["robot"] = robot.ref
    spec.pop("tip", None)
    if robot.tip is not None:
        spec["tip"] = robot.tip
    tm = spec.get("time_model")
    if isinstance(tm, Mapping):
        tm = {k: v for k, v in tm.items() if k != "accel"}
    elif tm is None:
        tm = {}
    if isinstance(tm, Mapping) and robot.accel_deg is not None:
        tm["accel"] = list(robot.accel_deg) if len(robot.accel_deg) > 1 else robot.accel_deg[0]
    if tm:
        spec["time_model"] = tm
    else:
        spec.pop("time_model", None)
    return spec


def _fill_bounds(task, free: Sequence[str], keep: Mapping) -> dict[str, tuple[float, float]]:
    """Bounds [m, rad] of the free DOFs: the task's, else the poses' extent +- the reach (x y z), +-180 deg (w p r)."""
    P = np.array([p.translation for p in task.poses])
    reach = float(task.robot.chain.reach)
    out = {}
    for dof in free:
        if dof in keep:
            out[dof] = tuple(keep[dof])
        elif dof in "xyz":
            i = "xyz".index(dof)
            out[dof] = (float(P[:, i].min() - reach), float(P[:, i].max() + reach))
        else:
            out[dof] = (-np.deg2rad(ROTATION_BOUND_DEG), np.deg2rad(ROTATION_BOUND_DEG))
    return out


def mounted_task(task, spec_base: Mapping | None, preset: str):
    """The task with a mount preset applied (see docs/study.md, "Mounts"), SI inside.

    Args:
        task: the task as its file gives it (with the study's robot).
        spec_base: the task file's ``base`` mapping (None: none), to see whether it gives ``free``.
        preset: a name of :data:`robot_placement.mounts.MOUNTS`.

    Raises:
        TaskError: a preset a planar robot cannot take.
    """
    from .mounts import MOUNTS, PLANAR_MOUNTS
    from .poses import BASE_DOFS, pose_from_vector, vector_from_pose

    mount = MOUNTS[preset]
    spec_base = spec_base if isinstance(spec_base, Mapping) else {}
    if task.planar and preset not in PLANAR_MOUNTS and preset != "free":
        raise TaskError(f"mount {preset!r}: a planar robot's base moves in its plane only (x, y, r); use floor or free")
    if preset == "floor" and ("free" in spec_base or "mount" in spec_base):
        return task  # the task's own base, free DOFs and bounds
    x0 = vector_from_pose(task.base)
    if task.planar:
        free = [d for d in mount.free if d in ("x", "y", "r")]
    else:
        free = list(mount.free)
    if preset not in ("floor", "free"):  # the preset's orientation, on its mounting plane
        x0[3:] = np.deg2rad(mount.wpr_deg)
        # the translation that is not free is the mounting plane's: on the side the base's z axis
        # points away from, at the task's bound when it lies beyond every pose, else half a reach beyond
        d = pose_from_vector(x0).rotation[:, 2]
        P = np.array([p.translation for p in task.poses])
        reach = float(task.robot.chain.reach)
        for i, dof in enumerate("xyz"):
            if dof in free or abs(d[i]) < 1e-9:
                continue
            if d[i] < 0:
                b = task.bounds.get(dof, (None, None))[1]
                x0[i] = b if b is not None and b >= P[:, i].max() else P[:, i].max() + reach / 2
            else:
                b = task.bounds.get(dof, (None, None))[0]
                x0[i] = b if b is not None and b <= P[:, i].min() else P[:, i].min() - reach / 2
    bounds = _fill_bounds(task, free, task.bounds)
    for dof in free:
        i = BASE_DOFS.index(dof)
        lo, hi = bounds[dof]
        x0[i] = min(max(x0[i], lo), hi)
    return replace(task, base=pose_from_vector(x0), free=tuple(free), bounds=bounds)


def item_task(item: Item):
    """The task of an item: its file with the study's robot and mount (what the worker optimizes).

    Raises:
        RobotPlacementError: a bad task file, robot or mount.
    """
    from .task import task_from_dict

    if item.read_error is not None:
        raise TaskError(item.read_error)
    spec = item.spec
    if not isinstance(spec, Mapping):
        raise TaskError(f"task file {item.task_path} must be a YAML mapping with at least robot and poses")
    spec = _robot_spec(spec, item.robot)
    if item.mount.base is not None:
        spec["base"] = dict(item.mount.base)
    base_dir = Path(item.task_path).parent
    name = Path(item.task_path).stem

    def build(s):
        try:
            return task_from_dict(s, base_dir=base_dir, name=name)
        except BranchNotFoundError:
            # a branch named for the task's own robot: the study's robot tries all of its own
            if item.robot.ref is not None and s.get("branch") not in (None, "auto"):
                return task_from_dict({**s, "branch": "auto"}, base_dir=base_dir, name=name)
            raise

    try:
        task = build(spec)
    except RobotDataMissingError as e:
        if item.robot.ref is not None and item.robot.accel_deg is None and e.what == "accel":
            fix = f"in the study give robots: [{{robot: {item.robot.label}, accel: deg/s^2}}]"
            raise e.reworded(f"{e}; {fix}") from None
        raise
    if item.mount.preset is not None:
        task = mounted_task(task, item.spec.get("base"), item.mount.preset)
    return task


def _row(item: Item, **values) -> dict:
    row = dict.fromkeys(COLUMNS)
    robot = item.robot.label or (str(item.spec.get("robot", "")) if isinstance(item.spec, Mapping) else "")
    row.update(task=item.task, robot=robot, mount=item.mount.name, method=item.method, error="")
    row.update(values)
    return row


def _html_report(task, result) -> str | None:
    """A per-item HTML page when the package has a report function (probed at run time), else None."""
    import importlib
    import inspect

    for module, name in HTML_REPORT_FUNCTIONS:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        if not hasattr(mod, name):
            continue
        fn = getattr(mod, name)
        try:
            kwargs = {"view": False} if "view" in inspect.signature(fn).parameters else {}
            page = fn(task, result, **kwargs)
        except Exception:  # noqa: BLE001 - a report is optional: the row stands without it
            return None
        return page if isinstance(page, str) else None
    return None


def run_item(item: Item) -> tuple[dict, str | None]:
    """Optimize one item (on a worker); never raises for a bad input.

    Returns:
        the result row (mm, deg, s; status ``ok`` or ``error`` with a one-line message) and the
        item's HTML report or None.
    """
    from .optimize import optimize
    from .parallel import single_blas_thread
    from .poses import pose_to_mm_deg

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(), single_blas_thread():  # the same numbers in any process
            warnings.simplefilter("ignore")
            task = item_task(item)
            result = optimize(task, item.method, seed=item.seed, n_seeds=item.n_seeds)
            page = _html_report(task, result) if item.reports else None
    except RobotPlacementError as e:
        return _row(item, status="error", wall_s=time.perf_counter() - t0, error=_one_line(e)), None
    except Exception as e:  # noqa: BLE001 - a bug must not stop the study; the row says so
        msg = _one_line(f"internal error ({type(e).__name__}: {e}); this is a bug, please report it")
        return _row(item, status="error", wall_s=time.perf_counter() - t0, error=msg), None
    xyz, wpr = pose_to_mm_deg(result.base)
    row = _row(
        item,
        status="ok",
        initial_time_s=None if result.initial is None else float(result.initial.time),
        time_s=float(result.optimal.time),
        gain_pct=None if result.improvement_pct is None else float(result.improvement_pct),
        branch=result.branch,
        evaluations=int(result.evaluations),
        wall_s=time.perf_counter() - t0,
    )
    for k, v in zip(("x_mm", "y_mm", "z_mm"), xyz, strict=True):
        row[k] = float(v) + 0.0
    for k, v in zip(("w_deg", "p_deg", "r_deg"), wpr, strict=True):
        row[k] = float(v) + 0.0
    return row, page


# -- files -------------------------------------------------------------------------------------


def _read_item(path: Path, key: str) -> dict | None:
    """The row of an item file, or None when it is missing or not a complete item file of ``key``."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != key or not isinstance(data.get("row"), dict):
        return None
    row = data["row"]
    if set(row) != set(COLUMNS):
        return None
    if data.get("report"):
        row = {**row, "_report": data["report"]}
    return row


def _write_item(out: Path, item: Item, row: dict, page: str | None) -> dict:
    report = None
    if page is not None:
        report = f"items/{item.key}.html"
        write_atomic(out / report, page)
    clean = {k: row[k] for k in COLUMNS}
    write_atomic(out / "items" / f"{item.key}.json", json.dumps({"key": item.key, "row": clean, "report": report}))
    return {**clean, "_report": report} if report else clean


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def results_csv(rows: Sequence[Mapping]) -> str:
    """The text of ``results.csv``: a header of :data:`COLUMNS`, one line per row (floats in full)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_csv_value(r.get(c)) for c in COLUMNS])
    return buf.getvalue()


def _fmt(v, nd: int) -> str:
    return "" if v is None else f"{v:.{nd}f}"


def index_html(rows: Sequence[Mapping], title: str = "placement study") -> str:
    """A self-contained page: per task, the items sorted by time, the fastest highlighted."""
    tasks: dict[str, list[Mapping]] = {}
    for r in rows:
        tasks.setdefault(r["task"], []).append(r)
    n_ok = sum(r["status"] == "ok" for r in rows)
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>",
        "body{font-family:system-ui,sans-serif;margin:2em;color:#222}table{border-collapse:collapse;margin:0 0 2em}"
        "th,td{padding:3px 8px;border-bottom:1px solid #ddd;text-align:right;font-variant-numeric:tabular-nums}"
        "th{background:#f4f4f4}td.l,th.l{text-align:left}td{white-space:nowrap}tr.best td{background:#e3f4e1;"
        "font-weight:600}tr.error td{color:#999}td.err{color:#a00;text-align:left;white-space:normal;min-width:30em}"
        ".muted{color:#777}",
        "</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p class='muted'>{len(rows)} items over {len(tasks)} tasks: {n_ok} ok, {len(rows) - n_ok} error. "
        "Per task the items are sorted by task time; the fastest is highlighted. Base in mm and deg.</p>",
    ]
    head = ["robot", "mount", "method", "time [s]", "initial [s]", "gain %", "x", "y", "z", "w", "p", "r", "branch",
            "evals", "wall [s]", "error"]  # fmt: skip
    for task, group in tasks.items():
        group = sorted(group, key=lambda r: (r["status"] != "ok", r["time_s"] if r["time_s"] is not None else 0.0))
        parts.append(f"<h2>{html.escape(task)}</h2><table><tr>")
        parts += [f"<th class='{'l' if h in ('robot', 'mount', 'method', 'branch', 'error') else ''}'>{h}</th>"
                  for h in head]  # fmt: skip
        parts.append("</tr>")
        for i, r in enumerate(group):
            cls = "best" if i == 0 and r["status"] == "ok" else ("error" if r["status"] != "ok" else "")
            method = html.escape(str(r["method"]))
            if r.get("_report"):
                method = f"<a href='{html.escape(r['_report'])}'>{method}</a>"
            cells = [
                f"<td class='l'>{html.escape(str(r['robot']))}</td>",
                f"<td class='l'>{html.escape(str(r['mount']))}</td>",
                f"<td class='l'>{method}</td>",
                f"<td>{_fmt(r['time_s'], 4)}</td>",
                f"<td>{_fmt(r['initial_time_s'], 4)}</td>",
                f"<td>{_fmt(r['gain_pct'], 1)}</td>",
            ]
            cells += [f"<td>{_fmt(r[c], 1)}</td>" for c in ("x_mm", "y_mm", "z_mm", "w_deg", "p_deg", "r_deg")]
            cells += [
                f"<td class='l'>{html.escape(str(r['branch'] or ''))}</td>",
                f"<td>{'' if r['evaluations'] is None else r['evaluations']}</td>",
                f"<td>{_fmt(r['wall_s'], 2)}</td>",
                f"<td class='err'>{html.escape(str(r['error'] or ''))}</td>",
            ]
            parts.append(f"<tr class='{cls}'>{''.join(cells)}</tr>")
        parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts)


# -- the run -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class StudyResult:
    """Outcome of :func:`run`.

    Attributes:
        rows: one dict per item in study order (task, robot, mount, method), keys :data:`COLUMNS`
            (mm, deg, s; None where a value does not apply).
        out: the output folder, or None.
        done: items with status ``ok``.
        error: items with status ``error``.
        skipped: items found done in ``out`` and not computed again.
        computed: items computed in this run.
        wall_s: wall time of the run [s].
    """

    rows: list[dict] = field(default_factory=list)
    out: Path | None = None
    done: int = 0
    error: int = 0
    skipped: int = 0
    computed: int = 0
    wall_s: float = 0.0

    @property
    def dataframe(self):
        """The rows as a ``pandas.DataFrame`` (columns :data:`COLUMNS`); ImportError without pandas."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(COLUMNS))


def _killed_message(e: BaseException) -> str:
    import dask

    allowed = dask.config.get("distributed.scheduler.allowed-failures", 3)
    return _one_line(
        f"the item's worker died {allowed + 1} times ({type(e).__name__}; distributed.scheduler.allowed-failures "
        f"= {allowed}): it may exhaust a worker's memory or crash it; run it alone with robot-placement optimize"
    )


def run(
    study_or_path,
    client=None,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    progress: bool | None = None,
    on_item=None,
) -> StudyResult:
    """Run a study: every item on Dask, results in ``out``.

    Args:
        study_or_path: a :class:`Study` or the path of a study file.
        client: a ``distributed.Client``; None starts a ``LocalCluster`` of ``workers`` processes
            (one thread each) for the run and closes it afterwards (none when nothing is left to do).
        out: output folder (created): ``items/<key>.json``, ``results.csv``, ``index.html``; items
            with a file there are not computed again. None: nothing is written and all are computed.
        workers: worker processes of the local cluster; None for the cores.
        progress: a tqdm bar on stderr (items done / total and the estimate); None on a terminal.
        on_item: called with each row as it completes (in this process), or None.

    Returns:
        a :class:`StudyResult`.

    Raises:
        TaskError: a bad study file or output folder (items that fail are rows, not errors).
    """
    t0 = time.perf_counter()
    study = study_or_path if isinstance(study_or_path, Study) else load_study(study_or_path)
    items = study.items()
    rows: dict[str, dict] = {}
    out_dir = None
    if out is not None:
        out_dir = Path(out)
        try:
            (out_dir / "items").mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise TaskError(
                f"cannot create the output folder {out_dir}: {e.strerror or e}; give a writable --out"
            ) from None
        for it in items:
            row = _read_item(out_dir / "items" / f"{it.key}.json", it.key)
            if row is not None:
                rows[it.key] = row
    skipped = len(rows)
    todo = [it for it in items if it.key not in rows]
    computed = 0
    try:
        if todo:
            from .parallel import local_client

            context = nullcontext(client) if client is not None else local_client(workers or 0)
            with context as c:
                computed = _compute(c, todo, rows, out_dir, len(items), skipped, progress, on_item)
    finally:
        ordered = [rows[it.key] for it in items if it.key in rows]
        if out_dir is not None:
            public = [{k: r[k] for k in COLUMNS} for r in ordered]
            write_atomic(out_dir / "results.csv", results_csv(public))
            write_atomic(out_dir / "index.html", index_html(ordered, study.name or "placement study"))
    clean = [{k: r[k] for k in COLUMNS} for r in ordered]
    return StudyResult(
        rows=clean,
        out=out_dir,
        done=sum(r["status"] == "ok" for r in clean),
        error=sum(r["status"] != "ok" for r in clean),
        skipped=skipped,
        computed=computed,
        wall_s=time.perf_counter() - t0,
    )


def _compute(client, todo, rows, out_dir, total, skipped, progress, on_item) -> int:
    """Submit the items, collect them as they complete (each written at once); returns how many completed."""
    from distributed import KilledWorker, as_completed

    run_id = uuid.uuid4().hex[:8]
    futures = [client.submit(run_item, it, key=f"placement-{it.key}-{run_id}", retries=0) for it in todo]
    by_key = {f.key: it for f, it in zip(futures, todo, strict=True)}
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=skipped, desc="study", unit="item", file=sys.stderr, dynamic_ncols=True)
    n = 0
    try:
        for f in as_completed(futures):
            it = by_key[f.key]
            try:
                row, page = f.result()
            except KilledWorker as e:
                row, page = _row(it, status="error", error=_killed_message(e)), None
            if out_dir is not None:
                row = _write_item(out_dir, it, row, page)
            rows[it.key] = row
            n += 1
            f.release()
            if bar is not None:
                bar.update(1)
            if on_item is not None:
                on_item({k: row[k] for k in COLUMNS})
    finally:
        if bar is not None:
            bar.close()
        client.cancel(futures)
    return n


def run_cli(study: str, out: str, workers: int | None = None, scheduler: str | None = None) -> int:
    """``robot-placement study STUDY.yaml --out DIR [--workers N] [--scheduler ADDRESS]``; returns 0.

    Raises:
        TaskError: a bad study file, output folder, worker count or scheduler address.
    """
    from .parallel import local_client

    spec = load_study(study)  # a bad file fails before any cluster starts
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise TaskError(f"--workers {workers} must be >= 1 worker processes; leave it out for one per core")
    if scheduler is not None:
        with local_client(workers, scheduler) as client:  # both given: an error
            result = run(spec, client=client, out=out)
    else:
        result = run(spec, out=out, workers=workers)
    print(
        f"wrote {Path(out) / 'results.csv'} and {Path(out) / 'index.html'}: {len(result.rows)} items, "
        f"{result.done} ok, {result.error} error, {result.skipped} already done, {result.computed} computed "
        f"in {result.wall_s:.1f} s"
    )
    return 0
