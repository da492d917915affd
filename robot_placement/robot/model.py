"""The robot model: a Pinocchio model of a serial arm, its tip, limits and controller map.

Beside the Pinocchio model it carries:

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

It holds no IK solver: the solvers (:mod:`robot_placement.ik`) read it, and
:class:`robot_placement.robot.Robot` joins the two.
"""

from __future__ import annotations

import itertools
import os
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFoundError, RobotDataMissingError, RobotNotFoundError, TaskError
from ..kinematics import Chain, Frames
from ..task_space import SPACES
from .branches import BranchTest, branch_names, branch_value, default_branch_tests
from .urdf import frame_names

TASK_SPACES = ("pose", "planar")
WRAP_TURNS = 2  # wrap_candidates tries a joint at most 2 turns either side (covers +-720 deg ranges)
MAX_WRAP_CANDIDATES = 729  # 3^6: above this product the window shrinks (see Robot.wrap_candidates)


class RobotModel:
    """A fixed-base serial arm with its tip frame: the model, its limits and controller map (no IK solver).

    :class:`robot_placement.robot.Robot` adds the solver; the IK families read this class only.

    Attributes:
        name: short name (``"s800"``, ``"ur5"``, a URDF stem).
        model: Pinocchio model of the arm chain, nq = nv revolute/prismatic joints.
        data: Pinocchio data, scratch space for this robot, one per thread.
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
        # Long on purpose: one validation per attribute, each with its own fix-it message.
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
        self._local = threading.local()  # Pinocchio data per thread (see data)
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

    @property
    def data(self) -> pin.Data:
        """Pinocchio data, scratch space of this robot for the calling thread (each thread has its own).

        FK and Jacobians write into it; one per thread, so that threads sharing a robot (a threaded
        Dask worker, a notebook's background view) do not overwrite each other's kinematics.
        """
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_local"]  # thread-local scratch: made anew where the robot is unpickled
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.name!r}, nv={self.nv}, tip={self.tip!r}, branches={len(self.branch_names)})"
        )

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
        if side is not None and _installed(Path(side)):  # never suggest writing into an installed package
            side = None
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
                f"<limit velocity=...> is 0 or missing); give {task}{where}velocity= (rad/s) in the URDF's <limit>",
                what="velocity",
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
        """All branch names, e.g. ``front-up-noflip``; ``("any",)`` without tests.

        Kept with the tests they were made from (every evaluation reads them several times).
        """
        tests, names = self.__dict__.get("_branch_names", (None, None))
        if tests is not self.branch_tests:
            tests, names = self.branch_tests, branch_names(self.branch_tests)
            self._branch_names = (tests, names)
        return names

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
            index = 2 * index + (branch_value(t, u, f) < 0)
        return index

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


def _installed(path: Path) -> bool:
    """True for a file inside an installed package (site-packages, dist-packages) or a folder one cannot write."""
    parts = set(path.parts)
    return bool(parts & {"site-packages", "dist-packages"}) or not os.access(path.parent, os.W_OK)
