"""What an evaluation returns: the moves, the task at one base (:class:`Evaluation`) and at many."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class Move:
    """One move between two tip poses.

    Attributes:
        start, end: pose indices (0-based).
        dq: controller joint motion q_end - q_start [rad], shape (nv,).
        joint_times: t_i of eq. 1 (or of the task's time model) [s], shape (nv,).
        limiting_joint: index of the slowest joint (0-based; J1 is 0).
        time: move time, eq. 2: ``max_i t_i + time_model.move_overhead_s`` [s].
    """

    start: int
    end: int
    dq: np.ndarray
    joint_times: np.ndarray
    limiting_joint: int
    time: float


@dataclass(frozen=True)
class Evaluation:
    """The task evaluated at one base pose.

    Attributes:
        time: task time, the sum of the move times [s].
        branch: the IK branch used for every pose (``mixed`` when each pose has its own).
        base: base pose in the world frame.
        base_vector: (x, y, z, w, p, r) [m, rad], shape (6,).
        moves: the moves in order.
        q: URDF joint values at each pose [rad], shape (N, nv).
        q_controller: controller joint angles at each pose [rad], shape (N, nv).
        gradient: d time / d (x, y, z, w, p, r) [s/m, s/rad], shape (6,), or None.
        joint_jacobians: d q_c / d x_b at each pose [rad/m, rad/rad], shape (N, nv, 6),
            computed with the gradient (eq. 12), or None.
        branch_times: task time of every branch that reaches all poses [s].
        pose_branches: the branch of each pose (all equal unless ``branch`` is ``mixed``).
        singular_poses: poses (0-based) whose configuration is singular (manipulability
            below 1e-6 of the arm's largest): their solution is one of a continuum and
            the gradient there is not meaningful.
        mixed_time: with ``branch: auto``, the time with each pose on its own branch when
            that is faster by more than 0.1 % [s], else None.
        ik: the IK solver used (``planar2r``, ``opw``, ``ur``, ``srs``, ``panda`` or ``damped``).
        time_model: the task's time model (:mod:`robot_placement.timing`), or None.
        arm_angles: the arm angle of each pose [rad], shape (N,), for a redundant arm solved with its
            arm angle as parameter (``srs``; optimized with the base, :mod:`.redundancy`), or joint 7's value for
            the ``panda`` closed form (its parameter, optimized the same way), else None.
    """

    time: float
    branch: str
    base: pin.SE3
    base_vector: np.ndarray
    moves: tuple[Move, ...]
    q: np.ndarray
    q_controller: np.ndarray
    gradient: np.ndarray | None = None
    joint_jacobians: np.ndarray | None = None
    branch_times: dict[str, float] = field(default_factory=dict)
    pose_branches: tuple[str, ...] = ()
    singular_poses: tuple[int, ...] = ()
    mixed_time: float | None = None
    ik: str = "damped"
    time_model: object = None
    arm_angles: np.ndarray | None = None

    @property
    def notes(self) -> tuple[str, ...]:
        """Warnings for the user, as sentences: a faster mixed-branch solution, singular poses."""
        notes = []
        if self.mixed_time is not None:
            notes.append(
                f"poses on different branches would take {self.mixed_time:.4f} s instead of {self.time:.4f} s "
                "(branch: mixed allows it)"
            )
        if self.singular_poses:
            notes.append(
                "pose(s) " + ", ".join(str(k + 1) for k in self.singular_poses) + " are at a singularity: the joint "
                "solution there is not unique (the one closest to the neighbouring poses is used) and the gradient "
                "is not meaningful; move the base a little or relax the pose"
            )
        return tuple(notes)


@dataclass(frozen=True)
class Evaluations:
    """The task at M base poses (:func:`evaluate_many`).

    Attributes:
        bases: (x, y, z, w, p, r) [m, rad], shape (M, 6).
        time: task time [s], shape (M,); inf where unreachable.
        reachable: every pose reached within the joint limits, shape (M,).
        branch: the branch used, shape (M,) (``""`` where unreachable, ``mixed`` for mixed).
        pose_branches: the branch of each pose, shape (M, N).
        limiting_joint: slowest joint of each move (0-based), shape (M, n_moves); -1 where unreachable.
        move_times: time of each move [s], shape (M, n_moves).
        singular: a pose is at a singularity, shape (M,).
        ik: the IK solver used.
        branch_names: the branches of ``branch_times``' columns.
        branch_times: task time on each single branch [s], shape (M, B) (inf where that branch
            does not reach every pose); for ``mixed``, shape (M, 0). For an ``srs`` arm, a branch more than
            5 % slower than the fastest has an upper bound here (its arm angles are not fully polished).
        arm_angles: the arm angle of each pose [rad], shape (M, N) (NaN where unreachable), for an
            ``srs`` arm (q7 for a ``panda`` one), else None.
    """

    bases: np.ndarray
    time: np.ndarray
    reachable: np.ndarray
    branch: np.ndarray
    pose_branches: np.ndarray
    limiting_joint: np.ndarray
    move_times: np.ndarray
    singular: np.ndarray
    ik: str
    branch_names: tuple[str, ...] = ()
    branch_times: np.ndarray | None = None
    arm_angles: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Option:
    """One way of choosing the poses' solutions (a branch, or mixed) for M bases: the selection stage's result."""

    time: np.ndarray  # (M,) [s]
    q: np.ndarray  # (M, N, nv) URDF [rad]
    labels: np.ndarray  # (M, N) branch index per pose
    singular: np.ndarray  # (M, N) bool
    suspect: np.ndarray  # (M,) bool: unchecked solutions that need the checked path


OPTION_FIELDS = ("time", "q", "labels", "singular", "suspect")
