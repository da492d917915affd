"""Robot models: a Pinocchio model of a serial arm, its tip frame and the data URDF cannot hold.

A robot is loaded from a name or a URDF path with :func:`load_robot`. Beside
the Pinocchio model it carries:

* the controller map ``q_c = C u`` from URDF joint values ``u`` to the
  controller's joint angles ``q_c`` (identity for most robots; the S-800's J3 is
  the forearm angle from the horizontal, ``q3 = u3 - u2``). Timing, joint
  limits and reports use controller angles;
* controller joint limits ``[rad]``, shape (nv,);
* default joint accelerations ``[rad/s^2]``, shape (nv,), when known;
* the branch tests that split the inverse kinematics into discrete families;
* the task space: ``"pose"`` (6-D tip pose) or ``"planar"`` (tip x, y in the
  base plane, orientation free).

Per-robot data lives in a YAML file beside its URDF (``urdf/*.yaml``).
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import FrameNotFoundError, RobotNotFoundError, TaskError
from .kinematics import Chain, Frames, cross, joint_axis
from .task_space import SPACES

BUILTIN = {"planar2": "planar_2link.yaml", "s800": "fanuc_s800.yaml"}
TASK_SPACES = ("pose", "planar")
DATA_KEYS = {"name", "urdf", "tip", "task_space", "controller", "accel_deg_s2", "branches"}
WRAP_TURNS = 2  # wrap_candidates tries a joint at most 2 turns either side (covers +-720 deg ranges)
MAX_WRAP_CANDIDATES = 729  # 3^6: above this product the window shrinks (see Robot.wrap_candidates)


def data_dir() -> Path:
    """Directory of the shipped URDF and robot data files.

    In a wheel they are package data (``robot_placement/urdf``); in a source
    checkout they are the top-level ``urdf/`` folder.
    """
    packaged = Path(str(resources.files("robot_placement"))) / "urdf"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[1] / "urdf"


@dataclass(frozen=True)
class BranchTest:
    """One sign test that splits IK solutions in two families.

    Types (joints numbered from 1 along the chain, ``o_j``/``z_j`` the origin and
    rotation axis of joint j in the base frame, ``c`` the origin of joint ``point``):

    * ``joint_sign``: sign of ``sin(u_joint)`` (wrist flip, planar elbow);
    * ``shoulder``: sign of ``(c - o_a) . (z_a x z_b)``, whether the wrist point
      is in front of or behind the first axis;
    * ``elbow``: sign of ``((o_b - o_a) x (c - o_b)) . z_a``, which side of the
      shoulder-wrist line the elbow is on.
    """

    name: str
    type: str
    joints: tuple[int, ...]
    point: int | None
    pos: str
    neg: str


class Robot:
    """A fixed-base serial arm with its tip frame (cached Pinocchio state).

    Attributes:
        name: short name (``"s800"``, ``"ur5"``, a URDF stem).
        model: Pinocchio model of the arm chain, nq = nv revolute/prismatic joints.
        data: Pinocchio data, scratch space for this robot (not thread safe).
        tip: name of the tip frame.
        tip_id: Pinocchio frame id of the tip.
        task_space: ``"pose"`` or ``"planar"``.
        C: controller map, shape (nv, nv): ``q_c = C @ u``.
        lower, upper: controller joint limits [rad], shape (nv,).
        default_accel: default joint accelerations [rad/s^2], shape (nv,), or None.
        branch_tests: sign tests defining the IK branches.
        urdf_path: the URDF the model came from (for visualization), or None.
        package_dirs: mesh search folders for that URDF.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        tip: str,
        *,
        task_space: str = "pose",
        controller_matrix: np.ndarray | None = None,
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
        default_accel: np.ndarray | None = None,
        branch_tests: tuple[BranchTest, ...] | None = None,
        urdf_path: Path | None = None,
        package_dirs: tuple[str, ...] = (),
        visual_model: pin.GeometryModel | None = None,
    ):
        if model.nq != model.nv:
            raise RobotNotFoundError(
                f"robot {name!r} has joints with nq != nv (continuous or free-flyer joints); "
                "only fixed-base arms of revolute/prismatic joints are supported: give the URDF joints limits"
            )
        if task_space not in TASK_SPACES:
            raise TaskError(f"robot {name!r}: task_space {task_space!r} is not one of {TASK_SPACES}")
        if not model.existFrame(tip):
            raise FrameNotFoundError(
                f"robot {name!r} has no frame {tip!r}; valid tip frames: {', '.join(frame_names(model))}"
            )
        self.name = name
        self.model = model
        self.data = model.createData()
        self.tip = tip
        self.tip_id = model.getFrameId(tip)
        self.task_space = task_space
        self.nv = model.nv
        try:
            self.C = np.eye(self.nv) if controller_matrix is None else np.asarray(controller_matrix, float)
        except (TypeError, ValueError):
            self.C = np.zeros((0, 0))
        if self.C.shape != (self.nv, self.nv) or not np.all(np.isfinite(self.C)) or abs(np.linalg.det(self.C)) < 1e-9:
            raise TaskError(f"robot {name!r}: the controller matrix must be an invertible {self.nv}x{self.nv} matrix")
        self.C_inv = np.linalg.inv(self.C)
        self.urdf_lower = model.lowerPositionLimit.copy()
        self.urdf_upper = model.upperPositionLimit.copy()
        self.lower = self.C @ self.urdf_lower if lower is None else np.asarray(lower, float)
        self.upper = self.C @ self.urdf_upper if upper is None else np.asarray(upper, float)
        if lower is None and not np.allclose(self.C, np.eye(self.nv)):
            raise TaskError(f"robot {name!r}: a controller matrix needs controller limits lower_deg/upper_deg")
        self.default_accel = None if default_accel is None else np.asarray(default_accel, float)
        try:
            self.chain = Chain(model, self.tip_id)
        except ValueError as e:
            raise RobotNotFoundError(f"robot {name!r}: {e}; only fixed-base serial arms are supported") from None
        self.revolute = self.chain.revolute
        self.axes = self.chain.axes
        self.branch_tests = default_branch_tests(model) if branch_tests is None else tuple(branch_tests)
        self.urdf_path = urdf_path
        self.package_dirs = package_dirs
        self.visual_model = visual_model
        self.space = SPACES[task_space]
        self.task_dim = self.space.dim
        self._ik = None
        self._seeds: dict[str, np.ndarray] | None = None
        self._w_ref: float | None = None

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, tip={self.tip!r}, branches={len(self.branch_names)})"

    # -- kinematics ---------------------------------------------------------

    def tip_pose(self, u: np.ndarray) -> pin.SE3:
        """Forward kinematics: the tip frame in the base frame for URDF joint values u [rad]."""
        pin.forwardKinematics(self.model, self.data, u)
        return pin.updateFramePlacement(self.model, self.data, self.tip_id).copy()

    def to_controller(self, u: np.ndarray) -> np.ndarray:
        """Controller angles ``q_c = C u`` [rad]; u shape (..., nv)."""
        return np.asarray(u) @ self.C.T

    def from_controller(self, q_c: np.ndarray) -> np.ndarray:
        """URDF joint values ``u = C^-1 q_c`` [rad]."""
        return np.asarray(q_c) @ self.C_inv.T

    def within_limits(self, u: np.ndarray, tol: float = 1e-9) -> bool:
        """True when u [rad] is inside both URDF and controller limits."""
        q_c = self.to_controller(u)
        return bool(
            np.all(u >= self.urdf_lower - tol)
            and np.all(u <= self.urdf_upper + tol)
            and np.all(q_c >= self.lower - tol)
            and np.all(q_c <= self.upper + tol)
        )

    # -- branches -----------------------------------------------------------

    @property
    def branch_names(self) -> tuple[str, ...]:
        """All branch names, e.g. ``front-up-noflip``; ``("any",)`` without tests."""
        if not self.branch_tests:
            return ("any",)
        return tuple("-".join(c) for c in itertools.product(*[(t.pos, t.neg) for t in self.branch_tests]))

    def branch_of(self, u: np.ndarray) -> str:
        """The branch name of configuration u [rad] (evaluates the sign tests)."""
        return self.branch_names[int(self.branch_index(np.asarray(u, dtype=float)))]

    def branch_index(self, u: np.ndarray, frames: Frames | None = None) -> np.ndarray:
        """Index into :attr:`branch_names` of configurations u [rad], shape (..., nv) -> (...).

        Args:
            frames: ``self.chain.frames(u)`` when the caller has it already.
        """
        u = np.asarray(u, dtype=float)
        if not self.branch_tests:
            return np.zeros(u.shape[:-1], dtype=int)
        needs_frames = any(t.type != "joint_sign" for t in self.branch_tests)
        f = self.chain.frames(u) if frames is None and needs_frames else frames
        index = np.zeros(u.shape[:-1], dtype=int)
        for t in self.branch_tests:
            index = 2 * index + (self._branch_value(t, u, f) < 0)
        return index

    @staticmethod
    def _branch_value(t: BranchTest, u: np.ndarray, f: Frames | None) -> np.ndarray:
        if t.type == "joint_sign":
            return np.sin(u[..., t.joints[0] - 1])
        a, b = t.joints[0] - 1, t.joints[1] - 1
        c = f.p[..., t.point - 1, :]
        if t.type == "shoulder":
            v1, v2, v3 = c - f.p[..., a, :], f.z[..., a, :], f.z[..., b, :]
        else:  # elbow
            v1, v2, v3 = f.p[..., b, :] - f.p[..., a, :], c - f.p[..., b, :], f.z[..., a, :]
        return np.einsum("...i,...i->...", cross(v1, v2), v3)

    # -- cached solvers and scales ----------------------------------------

    @property
    def ik(self):
        """The IK solver chosen for this robot (closed form when a family fits, else damped)."""
        if self._ik is None:
            from .ik import select_solver

            self._ik = select_solver(self)
        return self._ik

    @property
    def ik_name(self) -> str:
        """``"planar2r"``, ``"opw"``, ``"ur"`` or ``"damped"``."""
        return self.ik.name

    @property
    def ik_note(self) -> str:
        """Why this solver was chosen (for damped: why no closed form fits)."""
        return self.ik.note

    @property
    def seeds(self) -> dict[str, np.ndarray]:
        """Multi-start seeds of the damped IK by branch (read-only arrays), see :func:`ik.damped.make_seeds`."""
        if self._seeds is None:
            from .ik.damped import make_seeds

            self._seeds = make_seeds(self)
        return self._seeds

    @property
    def reference_manipulability(self) -> float:
        """The largest manipulability over the IK seeds: the scale that singularity tests are relative to."""
        if self._w_ref is None:
            from .sensitivity import manipulability_index

            self._w_ref = max(manipulability_index(self, u) for g in self.seeds.values() for u in g)
        return self._w_ref

    # -- joint wrapping -----------------------------------------------------

    def wrap_candidates(self, u: np.ndarray) -> np.ndarray:
        """Every 2-pi-equivalent of u [rad] inside all limits, shape (K, nv); may be empty.

        Shifting a revolute joint by 2 pi gives the same physical pose; where a
        joint's range spans more than 2 pi (J4, J6 at +-360 deg) several
        representations are valid and the caller picks the fastest.

        The search is capped: a joint is tried at most ``WRAP_TURNS`` (2) turns
        either side of the equivalent of u nearest its principal value clipped
        into the limits (a URDF limit of +-1e5 rad would give 31,831 values per
        joint), and when the product over the joints exceeds
        ``MAX_WRAP_CANDIDATES`` (729) the window shrinks to one turn, then to
        that one angle. Ranges within +-720 deg are never capped.
        """
        tol = 1e-9
        two_pi = 2 * np.pi
        for turns in range(WRAP_TURNS, -1, -1):
            per_joint = []
            for j in range(self.nv):
                lo, hi = self.urdf_lower[j] - tol, self.urdf_upper[j] + tol
                if self.revolute[j]:
                    k_lo, k_hi = np.ceil((lo - u[j]) / two_pi), np.floor((hi - u[j]) / two_pi)
                    centre = np.clip(np.angle(np.exp(1j * u[j])), lo, hi)  # principal value, into the limits
                    k0 = np.round((centre - u[j]) / two_pi)
                    k = np.arange(max(k_lo, k0 - turns), min(k_hi, k0 + turns) + 1)
                    values = u[j] + two_pi * k
                else:
                    values = np.array([u[j]]) if lo <= u[j] <= hi else np.array([])
                if values.size == 0:
                    return np.empty((0, self.nv))
                per_joint.append(values)
            if np.prod([v.size for v in per_joint], dtype=float) <= MAX_WRAP_CANDIDATES:
                break
        cand = np.array(list(itertools.product(*per_joint)))
        q_c = cand @ self.C.T
        ok = np.all(q_c >= self.lower - tol, axis=1) & np.all(q_c <= self.upper + tol, axis=1)
        return cand[ok]


def frame_names(model: pin.Model) -> list[str]:
    """Names of the frames a tip can be, in model order."""
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT)
    return [f.name for f in model.frames if f.type in kinds and f.name != "universe"]


def default_branch_tests(model: pin.Model) -> tuple[BranchTest, ...]:
    """Shoulder, elbow and wrist tests for 6-joint arms; none otherwise.

    Used for arms without a data file; the labels are neutral (``sp``/``sn`` for
    the positive/negative sign of the shoulder test, ``ep``/``en``, ``wp``/``wn``)
    because their meaning depends on the arm's zero pose.
    """
    if model.nv != 6:
        return ()
    # The elbow's far end is the wrist centre (joint 5) for a spherical wrist,
    # or joint 4 where its axis is parallel to joints 2 and 3 (UR-like arms,
    # whose first three parallel axes form a planar 3R chain).
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    axes = [data.oMi[j].rotation @ joint_axis(model.joints[j]) for j in (2, 4)]
    ur_like = abs(abs(float(axes[0] @ axes[1])) - 1.0) < 1e-9
    point = 4 if ur_like else 5
    # the shoulder test needs a point whose side of axis 1 tells the two J1 solutions apart: the
    # wrist centre (joint 5) of a spherical wrist; joint 6 of a UR-like arm (joint 5's origin there
    # gave both shoulder solutions of 132 in 1000 random UR5 targets one label)
    return (
        BranchTest("shoulder", "shoulder", (1, 2), 6 if ur_like else 5, "sp", "sn"),
        BranchTest("elbow", "elbow", (2, 3), point, "ep", "en"),
        BranchTest("wrist", "joint_sign", (5,), None, "wp", "wn"),
    )


_BRANCH_TEST_KEYS = {
    "joint_sign": {"name", "type", "joint", "pos", "neg"},
    "shoulder": {"name", "type", "joints", "point", "pos", "neg"},
    "elbow": {"name", "type", "joints", "point", "pos", "neg"},
}


def _parse_branch_tests(raw, where: str) -> tuple[BranchTest, ...]:
    """The ``branches`` list of a robot data file; every problem is a RobotNotFoundError naming the test."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise RobotNotFoundError(f"{where}: branches must be a list of branch tests, got {str(raw)[:60]!r}")
    tests = []
    for i, item in enumerate(raw):
        try:
            tests.append(_parse_branch_test(item, where))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise RobotNotFoundError(
                f"{where}: branch test {i + 1}: {e}; a test needs name, type, pos, neg and joint (joint_sign) "
                "or joints: [a, b] and point (shoulder, elbow)"
            ) from None
    names = [t.name for t in tests]
    if len(set(names)) != len(names):
        raise RobotNotFoundError(f"{where}: two branch tests are named alike ({names}); give each its own name")
    branch_names = ["-".join(c) for c in itertools.product(*[(t.pos, t.neg) for t in tests])] if tests else []
    clash = sorted({b for b in branch_names if branch_names.count(b) > 1 or b in ("auto", "mixed")})
    if clash:
        raise RobotNotFoundError(
            f"{where}: the branch labels give the branch name(s) {clash} twice or as a keyword (auto, mixed); "
            "use other pos/neg labels"
        )
    return tuple(tests)


def _parse_branch_test(item, where: str) -> BranchTest:
    if not isinstance(item, dict):
        raise ValueError(f"it must be a mapping, got {str(item)[:60]!r}")
    kind = item.get("type")
    if kind not in _BRANCH_TEST_KEYS:
        raise ValueError(f"type {kind!r} is not joint_sign, shoulder or elbow")
    missing = _BRANCH_TEST_KEYS[kind] - set(item)
    unknown = set(item) - _BRANCH_TEST_KEYS[kind]
    if missing or unknown:
        parts = [f"no {', '.join(sorted(missing))}"] if missing else []
        parts += [f"unknown key(s) {sorted(map(str, unknown))}"] if unknown else []
        raise ValueError(f"a {kind} test has {' and '.join(parts)}")

    def joint_number(v, key: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{key} must be a joint number (1 for the first joint), got {v!r}")
        return v

    if kind == "joint_sign":
        joints, point = (joint_number(item["joint"], "joint"),), None
    else:
        raw = item["joints"]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ValueError(f"a {kind} test takes joints: [a, b], two joint numbers, got {str(raw)[:40]}")
        joints = tuple(joint_number(j, "joints") for j in raw)
        if joints[0] == joints[1]:
            raise ValueError(f"a {kind} test needs two different joints, got {list(joints)}")
        point = joint_number(item["point"], "point")
    labels = [item[k] for k in ("name", "pos", "neg")]
    if not all(isinstance(v, (str, int)) and not isinstance(v, bool) and str(v) for v in labels):
        raise ValueError(f"name, pos and neg must be words, got {labels}")
    if str(item["pos"]) == str(item["neg"]):
        raise ValueError(f"pos and neg must differ, both are {str(item['pos'])!r}")
    return BranchTest(str(item["name"]), kind, joints, point, str(item["pos"]), str(item["neg"]))


def _chain_model(model: pin.Model, tip: str, q_ref: np.ndarray, name: str, geom=None):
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


def _load_data_file(path: Path) -> dict:
    """A robot data file, read as strictly as a task file (size, aliases, depth, duplicate keys)."""
    from .task import read_yaml  # task imports this module

    data = read_yaml(path, "robot data file", RobotNotFoundError)
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise RobotNotFoundError(f"robot data file {path} must be a YAML mapping (see urdf/fanuc_s800.yaml)")
    for key in ("name", "urdf", "tip", "task_space"):
        if key in data and not isinstance(data[key], str):
            raise RobotNotFoundError(f"robot data file {path}: {key} must be a string, got {str(data[key])[:60]!r}")
    return data


@contextlib.contextmanager
def _captured_stderr():
    """Collect what C++ code (urdfdom) writes to file descriptor 2, so errors stay one line."""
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


def _degrees(data: dict, key: str, value, n: int, name: str) -> np.ndarray | None:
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


def _check_urdf_xml(urdf: Path) -> dict[str, str]:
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


def _robot_from_urdf(urdf: Path, tip: str | None, data: dict, name: str) -> Robot:
    mimics = _check_urdf_xml(urdf)
    with _captured_stderr() as native:
        try:
            model, _, visual = pin.buildModelsFromUrdf(str(urdf), package_dirs=[str(urdf.parent)])
            error = None
        except Exception as e:  # pinocchio raises plain ValueError/RuntimeError on malformed URDF
            error = e
    if error is not None:
        detail = " ".join((str(error) + " " + (native[0] if native else "")).split())[:300]
        raise RobotNotFoundError(f"cannot load URDF {urdf}: {detail}; check that the file is a valid URDF")
    tip = tip or data.get("tip") or _default_tip(model)
    model, visual = _chain_model(model, tip, pin.neutral(model), name, visual)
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
    ctrl = data.get("controller") or {}
    if not isinstance(ctrl, dict):
        raise RobotNotFoundError(f"robot data file for {name!r}: controller must be a mapping")
    unknown |= {f"controller.{k}" for k in set(map(str, ctrl)) - {"matrix", "lower_deg", "upper_deg"}}
    if unknown:
        raise RobotNotFoundError(f"robot data file for {name!r}: unknown key(s) {sorted(unknown)}")
    lower = _degrees(data, "controller.lower_deg", ctrl.get("lower_deg"), model.nv, name)
    upper = _degrees(data, "controller.upper_deg", ctrl.get("upper_deg"), model.nv, name)
    if lower is not None and upper is not None and np.any(lower > upper):
        j = int(np.argmax(lower > upper))
        raise RobotNotFoundError(
            f"robot data file for {name!r}: joint {j + 1} has controller.lower_deg {np.rad2deg(lower[j]):g} above "
            f"upper_deg {np.rad2deg(upper[j]):g}; swap them"
        )
    accel = _degrees(data, "accel_deg_s2", data.get("accel_deg_s2"), model.nv, name)
    matrix = ctrl.get("matrix")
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
                f"robot data file for {name!r}: controller.matrix must be a {model.nv}x{model.nv} list of lists "
                "of finite numbers"
            )
    tests = _parse_branch_tests(data.get("branches"), str(urdf)) if "branches" in data else None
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
        package_dirs=(str(urdf.parent),),
        visual_model=visual,
    )


def _default_tip(model: pin.Model) -> str:
    names = frame_names(model)
    if not names:
        raise FrameNotFoundError("the URDF has no frames that could be a tip")
    return names[-1]


def _erd_names() -> list[str]:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency of the package
        return []
    return sorted(ROBOTS)


def load_robot(name_or_path: str | Path, tip: str | None = None) -> Robot:
    """Load a robot by name or from a URDF file.

    Args:
        name_or_path: ``"planar2"``, ``"s800"``, a name that
            ``example_robot_data.load`` knows (``"ur5"``, ``"panda"``, ...), or a
            path to a ``.urdf`` file (a ``.yaml`` data file with the same stem
            beside it is read too).
        tip: tip frame name; defaults to the robot's own (``tool0`` for the
            S-800 and UR arms, the last frame of the URDF otherwise).

    Raises:
        RobotNotFoundError: unknown name or unreadable file (lists valid names).
        FrameNotFoundError: unknown tip frame (lists valid frames).
    """
    key = str(name_or_path)
    if key in BUILTIN:
        data_file = data_dir() / BUILTIN[key]
        data = _load_data_file(data_file)
        return _robot_from_urdf(data_dir() / data["urdf"], tip, data, key)
    path = Path(key).expanduser()
    if path.suffix.lower() == ".urdf" or path.is_file():
        if not path.is_file():
            raise RobotNotFoundError(f"URDF file {key!r} does not exist; give a path to a .urdf file")
        side = path.with_suffix(".yaml")
        data = _load_data_file(side) if side.is_file() else {}
        return _robot_from_urdf(path, tip, data, data.get("name", path.stem))
    names = _erd_names()
    if key in names:
        return _robot_from_erd(key, tip)
    raise RobotNotFoundError(
        f"unknown robot {key!r}; use planar2, s800, a path to a .urdf file, or an example-robot-data "
        f"name: {', '.join(names)}"
    )


def _robot_from_erd(name: str, tip: str | None) -> Robot:
    import example_robot_data

    try:
        wrapper = example_robot_data.load(name)
    except Exception as e:  # the loader raises a variety of errors for missing files
        raise RobotNotFoundError(f"example-robot-data could not load {name!r}: {e}") from None
    model = wrapper.model
    tip = tip or ("tool0" if model.existFrame("tool0") else _default_tip(model))
    q_ref = getattr(wrapper, "q0", None)
    q_ref = pin.neutral(model) if q_ref is None else q_ref
    model, visual = _chain_model(model, tip, q_ref, name, wrapper.visual_model)
    urdf = Path(wrapper.urdf) if hasattr(wrapper, "urdf") and wrapper.urdf else None
    return Robot(name, model, tip, visual_model=visual, urdf_path=urdf)
