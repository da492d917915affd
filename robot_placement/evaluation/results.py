"""What an evaluation returns: the moves, the task at one base (:class:`Evaluation`) and at many."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

MIXED = "mixed"  # branch option: each pose on whichever branch makes the task fastest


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


def moves_of(pairs, dq: np.ndarray, joint_times: np.ndarray, limits: list[int], overhead: float) -> tuple[Move, ...]:
    """The task's moves ``pairs`` ((start, end) per move) as :class:`Move` values.

    Args:
        dq: the moves' controller joint motions [rad], shape (nm, nv); joint_times: their t_i [s], shape (nm, nv);
        limits: each move's limiting joint; overhead: the time model's ``move_overhead_s`` [s] (eq. 2: a move's
        time is its limiting joint's time plus it).
    """
    return tuple(
        Move(i, j, dq[m], joint_times[m], li, float(joint_times[m, li]) + overhead)
        for m, ((i, j), li) in enumerate(zip(pairs, limits, strict=True))
    )


@dataclass(frozen=True)
class CollisionSummary:
    """The collision checks of one evaluation (a task with obstacles or self-collision on).

    Attributes:
        free: no checked pair collides or comes closer than the clearance (always True for a returned
            evaluation: a colliding choice is not a solution).
        min_clearance: the least distance over the checked pairs at the poses, and along the moves when
            ``checked`` is ``"paths"`` [m].
        closest: (link, obstacle or link) of that distance.
        checked: ``"poses"`` or ``"paths"``.
        pose_clearance: the least distance at each pose [m], shape (N,).
        clearance: the task's clearance [m].
        note: how the robot's geometry was made when it is not the URDF's (capsules), else "".
    """

    free: bool
    min_clearance: float
    closest: tuple[str, str]
    checked: str
    pose_clearance: tuple[float, ...]
    clearance: float = 0.0
    note: str = ""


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
        collision: the collision checks (:class:`CollisionSummary`) for a task with obstacles or
            self-collision on, else None.
        order: with ``order: free``, the poses in visiting order (0-based; ``moves`` follow it), else None.
        order_solver: ``held-karp`` (exact) or ``lkh`` (heuristic) with ``order: free``, else None.
        order_gap: ``(time - bound) / time`` with a lower bound over every order, 0 when the order is
            proven fastest (:mod:`.order`), else None.
        listed_time: with ``order: free``, the time of the listed order at this base [s] (None where it
            does not reach every pose), else None.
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
    collision: CollisionSummary | None = None
    order: tuple[int, ...] | None = None
    order_solver: str | None = None
    order_gap: float | None = None
    listed_time: float | None = None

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


def status_labels(reachable: np.ndarray, collides: np.ndarray | None, limited: np.ndarray | None = None) -> np.ndarray:
    """``reachable``, ``collides``, ``joint limit`` or ``unreachable`` per base, an object array of reachable's shape.

    Args:
        reachable: the task is reachable there; collides: every choice of solutions collides there (or None);
        limited: only joint limits stop it there (or None).
    """
    out = np.where(reachable, "reachable", "unreachable").astype(object)
    if collides is not None:
        out[collides & ~reachable] = "collides"
    if limited is not None:
        out[limited & ~reachable] = "joint limit"
    return out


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
        collides: for a task with obstacles or self-collision on, the bases where the poses are reachable but
            every choice of solutions collides, shape (M,); else None. With collisions checked, ``branch_times``
            of branches slower than the chosen one are not checked (docs/collisions.md).
        orders: with ``order: free``, each base's poses in visiting order (0-based), shape (M, N), -1
            where unreachable; ``move_times`` and ``limiting_joint`` follow it. Else None.
        order_solvers: the order solver of each base (``held-karp``, ``lkh``), shape (M,), or None.
        order_gaps: each base's gap to a lower bound over every order, shape (M,) (NaN where unreachable),
            or None.
        limited: the bases where every pose has an IK solution (on the branches searched) but no choice of them
            is inside the joint limits, shape (M,) (``status`` says ``joint limit`` there); None where not
            computed (the compiled core, ``order: free``).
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
    collides: np.ndarray | None = None

    @property
    def status(self) -> np.ndarray:
        """``reachable``, ``collides``, ``joint limit`` or ``unreachable`` per base, shape (M,)."""
        return status_labels(self.reachable, self.collides, self.limited)

    orders: np.ndarray | None = None
    order_solvers: np.ndarray | None = None
    order_gaps: np.ndarray | None = None
    limited: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Option:
    """One way of choosing the poses' solutions (a branch, or mixed) for M bases: the selection stage's result."""

    time: np.ndarray  # (M,) [s]
    q: np.ndarray  # (M, N, nv) URDF [rad]
    labels: np.ndarray  # (M, N) branch index per pose
    singular: np.ndarray  # (M, N) bool
    suspect: np.ndarray  # (M,) bool: unchecked solutions that need the checked path


OPTION_FIELDS = ("time", "q", "labels", "singular", "suspect")
