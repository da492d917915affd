"""One item of a study, run on a worker: its task, its optimization, its result row."""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..exceptions import BranchNotFoundError, RobotDataMissingError, RobotPlacementError, TaskError, one_line
from ..mounts import MOUNTS, PLANAR_MOUNTS
from ..optimize import optimize
from ..parallel import single_blas_thread
from ..poses import BASE_DOFS, pose_from_vector, pose_to_mm_deg, vector_from_pose
from ..task import task_from_dict
from .spec import COLUMNS, ROTATION_BOUND_DEG, Item, RobotChoice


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


def _item_report(task, result) -> tuple[str | None, str]:
    """The item's HTML report (:func:`robot_placement.html_report.report_html`, without the 3D view)
    and, when it could not be made, why (the row keeps its result and says so)."""
    from ..views.html_report import report_html  # matplotlib: imported where a report is asked for

    try:
        return report_html(task, result, view=False), ""
    except RobotPlacementError as e:
        return None, one_line(f"report not written: {e}", limit=None)
    except Exception as e:  # noqa: BLE001 - a bug in the report must not lose the item's result; the row says so
        return None, one_line(f"report not written (internal error {type(e).__name__}: {e}; a bug)", limit=None)


def _robust_columns(result) -> dict:
    """worst_time_s (the certified worst case over the tolerance box, None when not every base of it is usable)
    and robust_feasible of a result."""
    rb = result.robustness
    if rb is None:
        return {}
    return {
        "worst_time_s": float(rb.worst_time) if np.isfinite(rb.worst_time) else None,
        "robust_feasible": bool(rb.feasible),
    }


def run_item(item: Item) -> tuple[dict, str | None]:
    """Optimize one item (on a worker); never raises for a bad input.

    Returns:
        the result row (mm, deg, s; status ``ok`` or ``error`` with a one-line message) and the
        item's HTML report or None.
    """
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(), single_blas_thread():  # the same numbers in any process
            warnings.simplefilter("ignore")
            task = item_task(item)
            result = optimize(task, item.method, seed=item.seed, n_seeds=item.n_seeds, robust=item.robust or None)
            page, report_error = _item_report(task, result) if item.reports else (None, "")
    except RobotPlacementError as e:
        error = study_terms(one_line(e, limit=None))
        return _row(item, status="error", wall_s=time.perf_counter() - t0, error=error), None
    except Exception as e:  # noqa: BLE001 - a bug must not stop the study; the row says so
        msg = one_line(f"internal error ({type(e).__name__}: {e}); this is a bug, please report it", limit=None)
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
        error=report_error,
        **_robust_columns(result),
    )
    for k, v in zip(("x_mm", "y_mm", "z_mm"), xyz, strict=True):
        row[k] = float(v) + 0.0
    for k, v in zip(("w_deg", "p_deg", "r_deg"), wpr, strict=True):
        row[k] = float(v) + 0.0
    return row, page


def study_terms(message: str) -> str:
    """An error's fix in the study file's words: ``--method global`` -> ``methods: [global]`` and so on.

    The messages of the optimizer are written for the command line; a study sets the same things
    with its own keys (docs/study.md).
    """
    import re

    message = re.sub(r"(?:use |try )?--method (\w+)", r"add \1 to the study's methods (methods: [\1])", message)
    message = message.replace("give a --base", "move base.initial in the task file")
    return message.replace("--min-manipulability", "the task's singularity margin")
