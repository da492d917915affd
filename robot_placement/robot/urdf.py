"""URDF files: the checks Pinocchio's parser skips, the chain to the tip, and the visual meshes.

``package://NAME/...`` and relative mesh paths are looked up in the folders given, then in
``ROS_PACKAGE_PATH``, then beside the URDF (:func:`package_search_dirs`, :func:`resolve_mesh`);
meshes that are not found give one :class:`~robot_placement.exceptions.MeshNotFoundWarning`
and no visual model.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFoundError, MeshNotFoundWarning, RobotNotFoundError


def frame_names(model: pin.Model) -> list[str]:
    """Names of the frames a tip can be, in model order."""
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT)
    return [f.name for f in model.frames if f.type in kinds and f.name != "universe"]


def chain_model(model: pin.Model, tip: str, q_ref: np.ndarray, name: str, geom=None):
    """Reduce ``model`` to the joints that move ``tip``, locking the others at q_ref."""
    if not model.existFrame(tip):
        raise FrameNotFoundError(
            f"robot {name!r} has no frame {tip!r}; valid tip frames: {', '.join(frame_names(model))}"
        )
    chain = set(model.supports[model.frames[model.getFrameId(tip)].parentJoint])
    if chain <= {0}:
        raise FrameNotFoundError(
            f"robot {name!r}: no joint moves the frame {tip!r}; choose a tip at the end of the arm "
            f"(frames: {', '.join(frame_names(model))})"
        )
    lock = [j for j in range(1, model.njoints) if j not in chain]
    for j in chain:
        if j > 0 and model.joints[j].nq != model.joints[j].nv:
            kind = model.joints[j].shortname().removeprefix("JointModel")
            if kind.startswith("RUB"):  # Pinocchio's model of a URDF continuous joint: (cos, sin), no limits
                raise RobotNotFoundError(
                    f"robot {name!r}: joint {model.names[j]!r} on the chain to {tip!r} is a continuous joint "
                    '(no limits); write it in the URDF as type="revolute" with <limit lower=... upper=...> '
                    "(e.g. -6.2832 and 6.2832 rad for two turns)"
                )
            raise RobotNotFoundError(
                f"robot {name!r}: joint {model.names[j]!r} on the chain to {tip!r} is not a "
                "revolute/prismatic joint with limits; only fixed-base serial arms are supported"
            )
    if not lock:
        return model, geom
    if geom is not None:
        reduced, reduced_geom = pin.buildReducedModel(model, geom, lock, q_ref)
        return reduced, reduced_geom
    return pin.buildReducedModel(model, lock, q_ref), None


@contextlib.contextmanager
def captured_stderr():
    """Collect what C++ code (urdfdom) writes to file descriptor 2, so errors stay one line."""
    import tempfile  # here and ElementTree below: loading a robot needs them, `import robot_placement` does not

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        box: list[str] = []
        try:
            yield box
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            box.append(tmp.read().decode(errors="replace"))


def check_urdf_xml(urdf: Path) -> dict[str, str]:
    """What Pinocchio's URDF parser accepts silently: a link with two parents, a zero or
    non-numeric joint axis, a joint name used twice. Returns {joint: the joint it mimics}."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError, ValueError):
        return {}  # Pinocchio's parser reports it
    parent_of: dict[str, str] = {}
    mimics: dict[str, str] = {}
    names: set[str] = set()
    for joint in root.findall("joint"):
        jname = joint.get("name", "")
        if jname in names:
            raise RobotNotFoundError(f"URDF {urdf}: two joints are named {jname!r}; give each joint its own name")
        names.add(jname)
        child = joint.find("child")
        link = None if child is None else child.get("link")
        if link is not None and link in parent_of:
            raise RobotNotFoundError(
                f"URDF {urdf}: link {link!r} is the child of two joints, {parent_of[link]!r} and {jname!r}; "
                "a URDF is a tree (each link has one parent): give one of the joints another child link"
            )
        if link is not None:
            parent_of[link] = jname
        axis = joint.find("axis")
        if axis is not None and joint.get("type") in ("revolute", "continuous", "prismatic"):
            text = axis.get("xyz", "1 0 0")
            try:
                xyz = np.array([float(v) for v in text.split()])
            except ValueError:
                xyz = np.array([])
            if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
                raise RobotNotFoundError(f"URDF {urdf}: joint {jname!r} has axis xyz={text!r}; give three numbers")
            if np.linalg.norm(xyz) < 1e-9:
                raise RobotNotFoundError(
                    f"URDF {urdf}: joint {jname!r} has a zero-length axis (xyz={text!r}), so it cannot move; "
                    "give its direction, e.g. xyz='0 0 1'"
                )
        mimic = joint.find("mimic")
        if mimic is not None:
            mimics[jname] = mimic.get("joint", "?")
    return mimics


def package_search_dirs(urdf: Path | None, package_dirs: Sequence[str | Path] = ()) -> tuple[str, ...]:
    """The folders that ``package://NAME/...`` and relative mesh paths are looked up in, in order.

    Args:
        urdf: the URDF file (its folder is searched last), or None.
        package_dirs: folders given by the caller (a task's ``robot_package_dirs``), searched first.

    Returns:
        the given folders, then the entries of ``ROS_PACKAGE_PATH``, then the URDF's folder; each once.
    """
    dirs = [str(Path(d).expanduser()) for d in package_dirs]
    dirs += [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    if urdf is not None:
        dirs.append(str(Path(urdf).resolve().parent))
    return tuple(dict.fromkeys(dirs))


def resolve_mesh(filename: str, urdf: Path, dirs: Sequence[str]) -> Path | None:
    """The file a URDF mesh reference names, or None when it is not found.

    ``package://NAME/rest`` is ``D/NAME/rest`` for the first folder D of ``dirs`` that has it (or ``D/rest``
    when D is the package folder NAME itself, or the URDF lies inside a folder NAME); ``file://path`` and
    plain paths are taken as they are when absolute, else relative to the URDF's folder, then to each of ``dirs``.
    """
    urdf_dir = Path(urdf).resolve().parent
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        candidates = [Path(d) / package / rest for d in dirs]
        candidates += [Path(d) / rest for d in dirs if Path(d).name == package]  # D is the package folder
        candidates += [a / rest for a in (urdf_dir, *urdf_dir.parents) if a.name == package]  # URDF inside it
    else:
        path = Path(filename.removeprefix("file://"))
        candidates = [path] if path.is_absolute() else [urdf_dir / path] + [Path(d) / path for d in dirs]
    return next((c for c in candidates if c.is_file()), None)


def visual_model(model: pin.Model, urdf: Path, dirs: tuple[str, ...], name: str) -> pin.GeometryModel | None:
    """The URDF's visual geometry with every mesh resolved by :func:`resolve_mesh`, or None (one warning).

    A URDF whose meshes are not all found is still a valid robot for kinematics and timing, so this warns
    once (:class:`MeshNotFoundWarning`, naming the first missing mesh and how to point at it) instead of failing.
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError, ValueError):
        return None  # Pinocchio has read it; nothing more to show
    missing = []
    for mesh in (m for visual in root.iter("visual") for m in visual.iter("mesh")):  # collision meshes are not used
        ref = mesh.get("filename", "")
        found = resolve_mesh(ref, urdf, dirs)
        if found is None:
            missing.append(ref)
        else:
            mesh.set("filename", str(found.resolve()))
    problem = None
    if missing:
        packages = sorted({m[len("package://") :].split("/")[0] for m in missing if m.startswith("package://")})
        hint = f" (folders that hold the package folder {', '.join(map(repr, packages))})" if packages else ""
        problem = (
            f"{len(missing)} mesh file(s) not found, e.g. {missing[0]!r}; give robot_package_dirs in the task "
            f"file{hint} or set ROS_PACKAGE_PATH"
        )
    else:
        with captured_stderr() as native:
            try:
                text = ET.tostring(root, encoding="unicode")
                return pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, package_dirs=list(dirs))
            except Exception as e:  # a mesh that the mesh loader cannot read
                detail = " ".join((str(e) + " " + (native[0] if native else "")).split())[:200]
                problem = f"its visual meshes could not be read ({detail})"
    warnings.warn(
        f"robot {name!r} (URDF {Path(urdf).resolve()}): {problem}; loaded for kinematics and timing without a "
        "visual model (the 3D view draws simple shapes)",
        MeshNotFoundWarning,
        stacklevel=4,
    )
    return None


def default_tip(model: pin.Model) -> str:
    """``tool0`` (the ROS-Industrial flange frame) when the model has it, else the last frame a joint moves."""
    names = frame_names(model)
    if not names:
        raise FrameNotFoundError("the URDF has no frames that could be a tip")
    if "tool0" in names:
        return "tool0"
    moved = [n for n in names if model.frames[model.getFrameId(n)].parentJoint > 0]
    return moved[-1] if moved else names[-1]
