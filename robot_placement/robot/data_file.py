"""Robot data files: what a URDF cannot hold (controller map and limits, accelerations, branch tests).

A YAML file beside the URDF (``urdf/*.yaml`` for the shipped robots), read as strictly as a task
file. Units as vendors write them: degrees, deg/s, deg/s^2.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import RobotNotFoundError
from ..files import read_yaml
from ..kinematics import joint_axis

# shipped robots: a data file naming its URDF, or a URDF alone (its data, if any, in a .yaml beside it)
BUILTIN = {"planar2": "planar_2link.yaml", "s800": "fanuc_s800.yaml", "abb_irb2400": "abb_irb2400.urdf"}
DATA_KEYS = {"name", "urdf", "tip", "task_space", "controller", "accel_deg_s2", "velocity_deg_s", "branches"}
CONTROLLER_KEYS = {"matrix", "lower_deg", "upper_deg", "j2_j3_interaction"}


def data_dir() -> Path:
    """Directory of the shipped URDF and robot data files.

    In a wheel they are package data (``robot_placement/urdf``); in a source
    checkout they are the top-level ``urdf/`` folder.
    """
    from importlib import resources  # here: it loads tempfile and shutil, a twentieth of the package's import

    packaged = Path(str(resources.files("robot_placement"))) / "urdf"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "urdf"


def load_data_file(path: Path) -> dict:
    """A robot data file, read as strictly as a task file (size, aliases, depth, duplicate keys)."""
    data = read_yaml(path, "robot data file", RobotNotFoundError)
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise RobotNotFoundError(f"robot data file {path} must be a YAML mapping (see urdf/fanuc_s800.yaml)")
    for key in ("name", "urdf", "tip", "task_space"):
        if key in data and not isinstance(data[key], str):
            raise RobotNotFoundError(f"robot data file {path}: {key} must be a string, got {str(data[key])[:60]!r}")
    return data


def degrees(data: dict, key: str, value, n: int, name: str) -> np.ndarray | None:
    """A list of n numbers [deg] of a robot data file, in rad."""
    if value is None:
        return None
    ok = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    unit = "deg/s^2" if key.startswith("accel") else "deg"
    try:
        values = np.array(value, dtype=float) if ok else None
    except OverflowError:  # an integer beyond the float range
        values = None
    if values is None or not np.all(np.isfinite(values)):
        raise RobotNotFoundError(f"robot data file for {name!r}: {key} must be a list of finite numbers ({unit})")
    if len(value) != n:
        hint = " (a tip short of the arm's end leaves fewer joints: use the data file's tip)" if "tip" in data else ""
        raise RobotNotFoundError(f"robot data file for {name!r}: {key} has {len(value)} values for {n} joints{hint}")
    if key.startswith("accel") and np.any(values <= 0):
        j = int(np.argmax(values <= 0))
        raise RobotNotFoundError(
            f"robot data file for {name!r}: {key} must be > 0 (deg/s^2), joint {j + 1} has {value[j]}"
        )
    return np.deg2rad(values)


def j2_j3_matrix(model: pin.Model, name: str = "robot") -> np.ndarray:
    """The controller map of the J2/J3 interaction: ``q3 = u3 + s u2``, the other joints unchanged.

    The controller's J3 is then the forearm's angle from the horizontal (FANUC; ABB arms with a parallel
    linkage, abb_driver's ``J23_coupled``), while the URDF's joint 3 turns relative to link 2 (as in
    ROS-Industrial URDFs). ``s`` is +1 when joints 2 and 3 turn about the same direction at u = 0 and -1 when
    about opposite ones (ROS-Industrial FANUC URDFs: ``0 1 0`` and ``0 -1 0``), so that moving J2 alone
    keeps the forearm level.

    Raises:
        RobotNotFoundError: fewer than 3 joints, or joints 2 and 3 not revolute about parallel axes.
    """
    if model.nv < 3:
        raise RobotNotFoundError(f"robot {name!r}: j2_j3_interaction needs at least 3 joints, it has {model.nv}")
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    axes = [data.oMi[j].rotation @ joint_axis(model.joints[j]) for j in (2, 3)]
    axes = [a / np.linalg.norm(a) for a in axes]
    c = float(axes[0] @ axes[1])
    revolute = all(model.joints[j].shortname().removeprefix("JointModel").startswith("R") for j in (2, 3))
    if not revolute or abs(abs(c) - 1.0) > 1e-6:
        angle = np.rad2deg(np.arccos(np.clip(abs(c), -1.0, 1.0)))
        raise RobotNotFoundError(
            f"robot {name!r}: j2_j3_interaction couples two parallel revolute joints 2 and 3, but joints "
            f"{model.names[2]!r} and {model.names[3]!r} are {angle:.3g} deg apart; give controller.matrix instead"
        )
    C = np.eye(model.nv)
    C[2, 1] = np.sign(c)
    return C


def controller_options(ctrl, model: pin.Model, name: str, where: str, data: dict):
    """(matrix or None, lower [rad] or None, upper [rad] or None) of a ``controller`` mapping.

    ``j2_j3_interaction: true`` gives :func:`j2_j3_matrix`; without ``lower_deg``/``upper_deg`` its
    controller limits are then the range of ``C u`` over the URDF's limit box (no limit beyond the URDF's).
    """
    if not isinstance(ctrl, Mapping):
        raise RobotNotFoundError(f"{where} for {name!r}: controller must be a mapping")
    unknown = {f"controller.{k}" for k in set(map(str, ctrl)) - CONTROLLER_KEYS}
    if unknown:
        raise RobotNotFoundError(
            f"{where} for {name!r}: unknown key(s) {sorted(unknown)}; valid: {', '.join(sorted(CONTROLLER_KEYS))}"
        )
    lower = degrees(data, "controller.lower_deg", ctrl.get("lower_deg"), model.nv, name)
    upper = degrees(data, "controller.upper_deg", ctrl.get("upper_deg"), model.nv, name)
    if (lower is None) != (upper is None):
        raise RobotNotFoundError(f"{where} for {name!r}: give both controller.lower_deg and upper_deg, or neither")
    if lower is not None and np.any(lower > upper):
        j = int(np.argmax(lower > upper))
        raise RobotNotFoundError(
            f"{where} for {name!r}: joint {j + 1} has controller.lower_deg {np.rad2deg(lower[j]):g} above "
            f"upper_deg {np.rad2deg(upper[j]):g}; swap them"
        )
    coupled = ctrl.get("j2_j3_interaction", False)
    if not isinstance(coupled, bool):
        raise RobotNotFoundError(f"{where} for {name!r}: controller.j2_j3_interaction must be true or false")
    matrix = ctrl.get("matrix")
    if coupled and matrix is not None:
        raise RobotNotFoundError(
            f"{where} for {name!r}: give controller.matrix or controller.j2_j3_interaction, not both"
        )
    if matrix is not None:
        ok = isinstance(matrix, list) and all(
            isinstance(row, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)
            for row in matrix
        )
        try:
            matrix = np.array(matrix, dtype=float) if ok else None
        except (OverflowError, ValueError):  # a huge integer, ragged rows
            matrix = None
        if matrix is None or matrix.shape != (model.nv, model.nv) or not np.all(np.isfinite(matrix)):
            raise RobotNotFoundError(
                f"{where} for {name!r}: controller.matrix must be a {model.nv}x{model.nv} list of lists "
                "of finite numbers"
            )
    if coupled:
        matrix = j2_j3_matrix(model, name)
        if lower is None:  # the interval hull of C times the URDF's box
            lo, hi = model.lowerPositionLimit, model.upperPositionLimit
            lower = np.minimum(matrix * lo, matrix * hi).sum(axis=1)
            upper = np.maximum(matrix * lo, matrix * hi).sum(axis=1)
    return matrix, lower, upper


def merge_controller(data_ctrl, task_ctrl: Mapping) -> dict:
    """A task's ``controller`` over the data file's: per key, and a task's matrix or j2_j3_interaction replaces both."""
    if not isinstance(data_ctrl, Mapping):
        return dict(task_ctrl)  # reported by controller_options
    merged = dict(data_ctrl)
    if "matrix" in task_ctrl or "j2_j3_interaction" in task_ctrl:
        merged.pop("matrix", None)
        merged.pop("j2_j3_interaction", None)
    merged.update(task_ctrl)
    return merged
