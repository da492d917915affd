"""Loading a robot: by name (shipped, example-robot-data) or from a URDF file with its data file."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import pinocchio as pin

from ..exceptions import RobotNotFoundError
from .branches import parse_branch_tests
from .data_file import BUILTIN, DATA_KEYS, controller_options, data_dir, degrees, load_data_file, merge_controller
from .robot import Robot
from .urdf import captured_stderr, chain_model, check_urdf_xml, default_tip, package_search_dirs, visual_model


def _robot_from_urdf(
    urdf: Path,
    tip: str | None,
    data: dict,
    name: str,
    package_dirs: Sequence[str | Path] = (),
    controller: Mapping | None = None,
    data_file: Path | None = None,
) -> Robot:
    # Long on purpose: one check per URDF property the toolkit relies on, each with its own fix-it message.
    mimics = check_urdf_xml(urdf)
    with captured_stderr() as native:
        try:
            model = pin.buildModelFromUrdf(str(urdf))
            error = None
        except Exception as e:  # pinocchio raises plain ValueError/RuntimeError on malformed URDF
            error = e
    if error is not None:
        detail = " ".join((str(error) + " " + (native[0] if native else "")).split())[:300]
        raise RobotNotFoundError(f"cannot load URDF {urdf}: {detail}; check that the file is a valid URDF")
    dirs = package_search_dirs(urdf, package_dirs)
    visual = visual_model(model, urdf, dirs, name)
    tip = tip or data.get("tip") or default_tip(model)
    model, visual = chain_model(model, tip, pin.neutral(model), name, visual)
    for j in range(1, model.njoints):
        joint = model.names[j]
        if joint in mimics:
            raise RobotNotFoundError(
                f"robot {name!r}: joint {joint!r} mimics joint {mimics[joint]!r} (a URDF <mimic>); coupled "
                "joints are not supported (they would be solved as independent): remove the coupling or "
                "choose a tip whose chain has none"
            )
        if not model.joints[j].shortname().removeprefix("JointModel").startswith("R"):
            raise RobotNotFoundError(
                f"robot {name!r}: joint {joint!r} is prismatic; only revolute joints are supported "
                "(motions, limits and accelerations are in degrees): make it fixed or choose an earlier tip"
            )
        if model.lowerPositionLimit[j - 1] > model.upperPositionLimit[j - 1]:
            raise RobotNotFoundError(
                f"robot {name!r}: joint {joint!r} has lower limit {model.lowerPositionLimit[j - 1]:g} above its "
                f"upper limit {model.upperPositionLimit[j - 1]:g} rad; swap them in the URDF"
            )
    unknown = set(map(str, data)) - DATA_KEYS
    if unknown:
        raise RobotNotFoundError(f"robot data file for {name!r}: unknown key(s) {sorted(unknown)}")
    ctrl = data.get("controller") or {}
    if controller:
        ctrl = merge_controller(ctrl, controller)
    matrix, lower, upper = controller_options(
        ctrl, model, name, "controller" if controller else "robot data file", data
    )
    accel = degrees(data, "accel_deg_s2", data.get("accel_deg_s2"), model.nv, name)
    velocity = degrees(data, "velocity_deg_s", data.get("velocity_deg_s"), model.nv, name)
    tests = parse_branch_tests(data.get("branches"), str(urdf)) if "branches" in data else None
    for t in tests or ():
        if any(not 1 <= j <= model.nv for j in t.joints + ((t.point,) if t.point is not None else ())):
            raise RobotNotFoundError(f"{urdf}: branch test {t.name!r} names a joint outside 1..{model.nv}")
    return Robot(
        name,
        model,
        tip,
        task_space=data.get("task_space", "pose"),
        controller_matrix=matrix,
        lower=lower,
        upper=upper,
        default_accel=accel,
        branch_tests=tests,
        urdf_path=urdf,
        package_dirs=dirs,
        visual_model=visual,
        velocity_limit=velocity,
        data_file=data_file,
    )


def _erd_names() -> list[str]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency of the package
        return []
    return sorted(ROBOTS)


def load_robot(
    name_or_path: str | Path,
    tip: str | None = None,
    *,
    package_dirs: Sequence[str | Path] = (),
    controller: Mapping | None = None,
) -> Robot:
    """Load a robot by name or from a URDF file.

    Args:
        name_or_path: ``"planar2"``, ``"s800"``, ``"abb_irb2400"`` (:data:`BUILTIN`), a name that
            ``example_robot_data.load`` knows (``"ur5"``, ``"panda"``, ...), or a
            path to a ``.urdf`` file (a ``.yaml`` data file with the same stem
            beside it is read too, if there is one).
        tip: tip frame name; defaults to the robot's own (the data file's, else
            ``tool0`` when the model has it, else the last frame a joint moves).
        package_dirs: folders to find ``package://NAME/...`` and relative meshes in
            (before ``ROS_PACKAGE_PATH`` and the URDF's folder). Meshes that are not
            found give one :class:`MeshNotFoundWarning` and no visual model.
        controller: controller options over the data file's (``j2_j3_interaction``,
            ``matrix``, ``lower_deg``, ``upper_deg``; see docs/task-format.md).

    Raises:
        RobotNotFoundError: unknown name or unreadable file (lists valid names).
        FrameNotFoundError: unknown tip frame (lists valid frames).
    """
    key = str(name_or_path)
    if key in BUILTIN and BUILTIN[key].endswith(".urdf"):
        key = str(data_dir() / BUILTIN[key])  # then loaded as a URDF path
    elif key in BUILTIN:
        data_file = data_dir() / BUILTIN[key]
        data = load_data_file(data_file)
        return _robot_from_urdf(data_dir() / data["urdf"], tip, data, key, package_dirs, controller, data_file)
    path = Path(key).expanduser()
    if path.suffix.lower() == ".urdf" or path.is_file():
        if not path.is_file():
            raise RobotNotFoundError(f"URDF file {key!r} does not exist; give a path to a .urdf file")
        side = path.with_suffix(".yaml")
        data = load_data_file(side) if side.is_file() else {}
        return _robot_from_urdf(path, tip, data, data.get("name", path.stem), package_dirs, controller, side)
    names = _erd_names()
    if key in names:
        return _robot_from_erd(key, tip, controller)
    close = close_names(key, [*BUILTIN, *names])
    hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
    raise RobotNotFoundError(
        f"unknown robot {key!r}; {hint}use {', '.join(BUILTIN)}, a path to a .urdf file, or one of the "
        f"{len(names)} example-robot-data names, such as ur5, ur10 or panda"
    )


def close_names(key: str, names) -> list[str]:
    """At most three of ``names`` close to ``key``: equal but for case, ``_`` and ``-`` first, then by difflib."""
    import difflib

    def norm(s: str) -> str:
        return s.lower().replace("_", "").replace("-", "")

    same = [n for n in names if norm(n) == norm(key)]
    near = difflib.get_close_matches(key.lower(), names, n=3, cutoff=0.6)
    return list(dict.fromkeys(same + near))[:3]


def _robot_from_erd(name: str, tip: str | None, controller: Mapping | None = None) -> Robot:
    import example_robot_data

    try:
        wrapper = example_robot_data.load(name)
    except Exception as e:  # the loader raises a variety of errors for missing files
        raise RobotNotFoundError(f"example-robot-data could not load {name!r}: {e}") from None
    model = wrapper.model
    tip = tip or ("tool0" if model.existFrame("tool0") else default_tip(model))
    q_ref = getattr(wrapper, "q0", None)
    q_ref = pin.neutral(model) if q_ref is None else q_ref
    model, visual = chain_model(model, tip, q_ref, name, wrapper.visual_model)
    urdf = Path(wrapper.urdf) if hasattr(wrapper, "urdf") and wrapper.urdf else None
    matrix, lower, upper = controller_options(controller or {}, model, name, "controller", {})
    return Robot(
        name, model, tip, visual_model=visual, urdf_path=urdf, controller_matrix=matrix, lower=lower, upper=upper
    )
