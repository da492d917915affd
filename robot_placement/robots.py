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
  base plane, orientation free);
* joint velocity limits ``[rad/s]`` from the URDF's ``<limit velocity=...>``.

Per-robot data lives in an optional YAML file beside its URDF (``urdf/*.yaml``).
A URDF whose meshes cannot be found still loads (one :class:`MeshNotFoundWarning`,
no visual model); ``package://NAME/...`` and relative mesh paths are looked up in
the ``package_dirs`` given, then in ``ROS_PACKAGE_PATH``, then beside the URDF.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import FrameNotFoundError, RobotNotFoundError, TaskError
from .kinematics import Chain, Frames, cross, joint_axis
from .task_space import SPACES

# shipped robots: a data file naming its URDF, or a URDF alone (its data, if any, in a .yaml beside it)
BUILTIN = {"planar2": "planar_2link.yaml", "s800": "fanuc_s800.yaml", "abb_irb2400": "abb_irb2400.urdf"}
TASK_SPACES = ("pose", "planar")
DATA_KEYS = {"name", "urdf", "tip", "task_space", "controller", "accel_deg_s2", "velocity_deg_s", "branches"}
CONTROLLER_KEYS = {"matrix", "lower_deg", "upper_deg", "j2_j3_interaction"}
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


# a default branch test whose value is below this fraction of the arm's reach (or its square) at most
# of DEGENERATE_SAMPLES random configurations is identically zero for this arm: it is left out
DEGENERATE_TEST = 1e-9
DEGENERATE_SAMPLES = 64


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


class MeshNotFoundWarning(UserWarning):
    """A URDF's visual meshes could not be found: the robot is loaded for kinematics and timing only."""


class RobotDataMissingError(TaskError):
    """A robot lacks data a task needs (accelerations, velocity limits); the message names the key and unit."""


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
        visual_model: Pinocchio geometry of the visual meshes, or None when they could not be found.
        velocity_limit: joint velocity limits [rad/s], shape (nv,), from the URDF's ``<limit velocity=...>``
            or ``velocity_deg_s`` of the data file; 0 where neither gives one.
        data_file: the robot data file it was read with (or where one would be read), or None.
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
        velocity_limit: np.ndarray | None = None,
        data_file: Path | None = None,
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
        self.branch_tests = default_branch_tests(model, self.chain) if branch_tests is None else tuple(branch_tests)
        self.urdf_path = urdf_path
        self.package_dirs = package_dirs
        self.visual_model = visual_model
        v = model.velocityLimit.copy() if velocity_limit is None else np.asarray(velocity_limit, float)
        self.velocity_limit = np.where(np.isfinite(v) & (v > 0), v, 0.0)
        self.data_file = data_file
        self.space = SPACES[task_space]
        self.task_dim = self.space.dim
        self._ik = None
        self._seeds: dict[str, np.ndarray] | None = None
        self._w_ref: float | None = None

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, tip={self.tip!r}, branches={len(self.branch_names)})"

    # -- data a time model needs ---------------------------------------------

    def missing_data(self, what: str, task_key: str | None = None) -> RobotDataMissingError:
        """The error for data this robot lacks, naming the key to add and its unit.

        Args:
            what: ``"accel"`` (default accelerations) or ``"velocity"`` (velocity limits).
            task_key: the task-file key that would give it (default ``time_model.accel`` for accelerations,
                none for velocities).

        Returns:
            a :class:`RobotDataMissingError` to raise.
        """
        side = self.data_file or (self.urdf_path.with_suffix(".yaml") if self.urdf_path else None)
        if what == "accel":
            task_key = task_key or "time_model.accel"
            where = f" or accel_deg_s2 (one per joint) in a data file beside the URDF ({side})" if side else ""
            return RobotDataMissingError(
                f"robot {self.name!r} has no default accelerations; give {task_key} (deg/s^2) in the task{where}"
            )
        if what == "velocity":
            names = [self.model.names[int(j) + 1] for j in np.flatnonzero(self.velocity_limit <= 0)] or ["(none)"]
            task = f"{task_key} (deg/s) in the task, " if task_key else ""
            where = f"velocity_deg_s (deg/s, one per joint) in a data file beside the URDF ({side}), or "
            where = where if side else ""
            return RobotDataMissingError(
                f"robot {self.name!r} has no velocity limit for joint(s) {', '.join(names)} (the URDF's "
                f"<limit velocity=...> is 0 or missing); give {task}{where}velocity= (rad/s) in the URDF's <limit>"
            )
        raise ValueError(f"unknown robot data {what!r}; use 'accel' or 'velocity'")

    def require_accel(self) -> np.ndarray:
        """The default joint accelerations [rad/s^2], shape (nv,); :meth:`missing_data` raised when there are none."""
        if self.default_accel is None:
            raise self.missing_data("accel")
        return self.default_accel

    def require_velocity(self, task_key: str | None = None) -> np.ndarray:
        """The joint velocity limits [rad/s], shape (nv,); :meth:`missing_data` raised when one is missing."""
        if np.any(self.velocity_limit <= 0):
            raise self.missing_data("velocity", task_key)
        return self.velocity_limit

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


def default_branch_tests(model: pin.Model, chain: Chain | None = None) -> tuple[BranchTest, ...]:
    """Shoulder, elbow and wrist tests for 6-joint arms, the joint signs of SRS 7-joint arms; none otherwise.

    Used for arms without a data file; the labels are neutral (``sp``/``sn`` for
    the positive/negative sign of the shoulder test, ``ep``/``en``, ``wp``/``wn``)
    because their meaning depends on the arm's zero pose. A test that is zero at
    every configuration of this arm (its geometry is not the one the test assumes,
    e.g. a humanoid arm whose elbow is joint 4) is left out: its sign would be
    rounding noise (:data:`DEGENERATE_TEST`).

    Args:
        chain: the model's chain (built here when None).
    """
    if model.nv == 7:  # an SRS arm (iiwa, SIA): the signs of sin(u2), sin(u4), sin(u6); else none
        from .ik.srs import srs_branch_tests

        return srs_branch_tests(model)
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
    tests = (
        BranchTest("shoulder", "shoulder", (1, 2), 6 if ur_like else 5, "sp", "sn"),
        BranchTest("elbow", "elbow", (2, 3), point, "ep", "en"),
        BranchTest("wrist", "joint_sign", (5,), None, "wp", "wn"),
    )
    chain = Chain(model, model.nframes - 1) if chain is None else chain
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    U = lo + np.random.default_rng(0).random((DEGENERATE_SAMPLES, model.nv)) * (hi - lo)
    f = chain.frames(U)
    scale = max(chain.reach, 1e-300)
    keep = []
    for t in tests:
        # shoulder values are lengths [m], elbow values areas [m^2]; a joint's sine is never degenerate
        unit = {"shoulder": scale, "elbow": scale * scale}.get(t.type)
        if unit is None or np.median(np.abs(Robot._branch_value(t, U, f))) > DEGENERATE_TEST * unit:
            keep.append(t)
    return tuple(keep)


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


def _visual_model(model: pin.Model, urdf: Path, dirs: tuple[str, ...], name: str) -> pin.GeometryModel | None:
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
        with _captured_stderr() as native:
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


def _controller(ctrl, model: pin.Model, name: str, where: str, data: dict):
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
    lower = _degrees(data, "controller.lower_deg", ctrl.get("lower_deg"), model.nv, name)
    upper = _degrees(data, "controller.upper_deg", ctrl.get("upper_deg"), model.nv, name)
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


def _robot_from_urdf(
    urdf: Path,
    tip: str | None,
    data: dict,
    name: str,
    package_dirs: Sequence[str | Path] = (),
    controller: Mapping | None = None,
    data_file: Path | None = None,
) -> Robot:
    mimics = _check_urdf_xml(urdf)
    with _captured_stderr() as native:
        try:
            model = pin.buildModelFromUrdf(str(urdf))
            error = None
        except Exception as e:  # pinocchio raises plain ValueError/RuntimeError on malformed URDF
            error = e
    if error is not None:
        detail = " ".join((str(error) + " " + (native[0] if native else "")).split())[:300]
        raise RobotNotFoundError(f"cannot load URDF {urdf}: {detail}; check that the file is a valid URDF")
    dirs = package_search_dirs(urdf, package_dirs)
    visual = _visual_model(model, urdf, dirs, name)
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
    if unknown:
        raise RobotNotFoundError(f"robot data file for {name!r}: unknown key(s) {sorted(unknown)}")
    ctrl = data.get("controller") or {}
    if controller:
        ctrl = _merge_controller(ctrl, controller)
    matrix, lower, upper = _controller(ctrl, model, name, "controller" if controller else "robot data file", data)
    accel = _degrees(data, "accel_deg_s2", data.get("accel_deg_s2"), model.nv, name)
    velocity = _degrees(data, "velocity_deg_s", data.get("velocity_deg_s"), model.nv, name)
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
        package_dirs=dirs,
        visual_model=visual,
        velocity_limit=velocity,
        data_file=data_file,
    )


def _merge_controller(data_ctrl, task_ctrl: Mapping) -> dict:
    """A task's ``controller`` over the data file's: per key, and a task's matrix or j2_j3_interaction replaces both."""
    if not isinstance(data_ctrl, Mapping):
        return dict(task_ctrl)  # reported by _controller
    merged = dict(data_ctrl)
    if "matrix" in task_ctrl or "j2_j3_interaction" in task_ctrl:
        merged.pop("matrix", None)
        merged.pop("j2_j3_interaction", None)
    merged.update(task_ctrl)
    return merged


def _default_tip(model: pin.Model) -> str:
    """``tool0`` (the ROS-Industrial flange frame) when the model has it, else the last frame a joint moves."""
    names = frame_names(model)
    if not names:
        raise FrameNotFoundError("the URDF has no frames that could be a tip")
    if "tool0" in names:
        return "tool0"
    moved = [n for n in names if model.frames[model.getFrameId(n)].parentJoint > 0]
    return moved[-1] if moved else names[-1]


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
        data = _load_data_file(data_file)
        return _robot_from_urdf(data_dir() / data["urdf"], tip, data, key, package_dirs, controller, data_file)
    path = Path(key).expanduser()
    if path.suffix.lower() == ".urdf" or path.is_file():
        if not path.is_file():
            raise RobotNotFoundError(f"URDF file {key!r} does not exist; give a path to a .urdf file")
        side = path.with_suffix(".yaml")
        data = _load_data_file(side) if side.is_file() else {}
        return _robot_from_urdf(path, tip, data, data.get("name", path.stem), package_dirs, controller, side)
    names = _erd_names()
    if key in names:
        return _robot_from_erd(key, tip, controller)
    raise RobotNotFoundError(
        f"unknown robot {key!r}; use {', '.join(BUILTIN)}, a path to a .urdf file, or an example-robot-data "
        f"name: {', '.join(names)}"
    )


def _robot_from_erd(name: str, tip: str | None, controller: Mapping | None = None) -> Robot:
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
    matrix, lower, upper = _controller(controller or {}, model, name, "controller", {})
    return Robot(
        name, model, tip, visual_model=visual, urdf_path=urdf, controller_matrix=matrix, lower=lower, upper=upper
    )
