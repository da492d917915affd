"""Sensitivity: how the joints and the move time change when the base moves (eq. 9-14).

The tip stays at its world pose while the base moves, so (eq. 10-11)

    dq/dx_b = -(dx_n/dq)^-1 (dx_n/dx_b).

Here both sides are written in the base frame. With the base's body twist
``xi_b = (v_b, w_b) = B(x_b) dx_b`` (:func:`poses.base_twist_jacobian`), the
tip, seen from the base, moves with linear velocity ``-(v_b + w_b x p)`` and
angular velocity ``-w_b`` (``p`` the tip position in the base frame). This is
eq. 13-14 expressed in the base instead of the tool frame. The robot moves the
tip with the base-aligned frame Jacobian ``J(u)`` (Pinocchio's
``LOCAL_WORLD_ALIGNED``), hence

    du/dx_b = -pinv(S J) S [[I, -[p]x], [0, I]] B(x_b),

with ``S`` the task rows (all six for a pose task; x and y of the position for
the planar arm, whose 6-row Jacobian is cut to a square 2x2 one). A redundant
arm (more joints than task rows) gets the pseudo-inverse, i.e. the
minimum-norm joint motion, which is not what its IK follows: its gradient is
not checked and is not used for optimization claims. Controller angles follow
with ``dq_c = C du``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .poses import base_twist_jacobian

if TYPE_CHECKING:
    from .robot.model import RobotModel as Robot  # the model is what these functions read


def joint_sensitivity(robot: Robot, u: np.ndarray, tip_in_base: pin.SE3, x_b: np.ndarray) -> np.ndarray:
    """d q_c / d x_b for one tip pose: controller joints per base (x, y, z, w, p, r).

    Args:
        u: URDF joint values at the IK solution [rad], shape (nv,).
        tip_in_base: the tip pose in the base frame (eq. 4-5) [m].
        x_b: base pose (x, y, z, w, p, r) [m, rad], shape (6,).

    Returns:
        shape (nv, 6), [rad/m] for x, y, z and [rad/rad] for w, p, r.
    """
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, u)
    J = pin.getFrameJacobian(model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)
    p = tip_in_base.translation
    A = np.eye(6)
    A[:3, 3:] = -pin.skew(p)
    rhs = A @ base_twist_jacobian(x_b)
    J, rhs = J[robot.space.rows], rhs[robot.space.rows]
    # the singularity test on this J (what is_singular computes again from u: the same floats)
    if J.shape[0] == J.shape[1] and not _manipulability(J) < SINGULAR_RATIO * robot.reference_manipulability:
        du = -np.linalg.solve(J, rhs)
    else:  # redundant, or singular (the evaluation flags the pose: the result is not meaningful there)
        du = -np.linalg.pinv(J) @ rhs
    return robot.C @ du


def joint_sensitivities(robot: Robot, u: np.ndarray, tips_in_base, x_b: np.ndarray) -> np.ndarray:
    """:func:`joint_sensitivity` of every pose at once, bit for bit: d q_c / d x_b, shape (N, nv, 6).

    One Pinocchio Jacobian per pose (``computeJointJacobians``, then the tip's column block); the rest of
    eq. 12-14 as stacked products (``B(x_b)`` once, every pose's ``-pinv(S J) S A B`` in one solve), the same
    floats as the per-pose function (tests/test_sensitivity_batch.py) in a fraction of its numpy calls.

    Args:
        u: URDF joint values at each pose's IK solution [rad], shape (N, nv).
        tips_in_base: the N tip poses in the base frame (eq. 4-5), ``pin.SE3``.
        x_b: base pose (x, y, z, w, p, r) [m, rad], shape (6,).

    Returns:
        shape (N, nv, 6), [rad/m] for x, y, z and [rad/rad] for w, p, r.
    """
    model, data, tip, rows = robot.model, robot.data, robot.tip_id, robot.space.rows
    N = len(u)
    J = np.empty((N, 6, robot.nv))
    A = np.zeros((N, 6, 6))
    A[:] = np.eye(6)
    for k in range(N):
        pin.computeJointJacobians(model, data, u[k])
        J[k] = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)
        A[k, :3, 3:] = -pin.skew(tips_in_base[k].translation)
    rhs = (A @ base_twist_jacobian(x_b))[:, rows]
    J = J[:, rows]
    m, n = J.shape[1:]
    if m != n:  # redundant: the minimum-norm motion of every pose (see joint_sensitivity)
        return np.array([robot.C @ (-np.linalg.pinv(J[k]) @ rhs[k]) for k in range(N)])
    w = np.sqrt(np.maximum(np.linalg.det(J @ np.swapaxes(J, -1, -2)), 0.0))  # _manipulability of each J
    regular = ~(w < SINGULAR_RATIO * robot.reference_manipulability)
    du = np.empty((N, robot.nv, 6))
    if regular.all():
        du[:] = -np.linalg.solve(J, rhs)
    else:  # a singular pose: the pseudo-inverse there, as joint_sensitivity
        for k in range(N):
            du[k] = -np.linalg.solve(J[k], rhs[k]) if regular[k] else -np.linalg.pinv(J[k]) @ rhs[k]
    return robot.C @ du


def move_time_gradient(time_model, dq: np.ndarray, limiting: int, S_start: np.ndarray, S_end: np.ndarray):
    """d t / d x_b of one move (eq. 9), along its limiting joint.

    Args:
        time_model: the task's time model.
        dq: controller joint motion q_end - q_start [rad], shape (nv,).
        limiting: index of the slowest joint (0-based).
        S_start, S_end: :func:`joint_sensitivity` at the two poses, shape (nv, 6).

    Returns:
        shape (6,), [s/m] and [s/rad].
    """
    slope = time_model.joint_time_slopes(dq)[limiting]
    return slope * (S_end[limiting] - S_start[limiting])


def task_jacobian(robot: Robot, u: np.ndarray) -> np.ndarray:
    """The base-aligned tip Jacobian restricted to the task rows, shape (m, nv)."""
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, u)
    J = pin.getFrameJacobian(model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)
    return J[robot.space.rows]


def manipulability_index(robot: Robot, u: np.ndarray) -> float:
    """Yoshikawa's manipulability sqrt(det(J J^T)) of the task Jacobian at u [rad] (no derivative)."""
    return _manipulability(task_jacobian(robot, u))


def _manipulability(J: np.ndarray) -> float:
    """sqrt(det(J J^T)) of a task Jacobian J, shape (m, nv)."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


SINGULAR_RATIO = 1e-6  # manipulability below this fraction of the reference: a singular configuration


def reference_manipulability(robot: Robot) -> float:
    """The largest manipulability over the IK seeds: the scale singularity tests are relative to."""
    return robot.reference_manipulability


def is_singular(robot: Robot, u: np.ndarray) -> bool:
    """True when u's manipulability is below ``SINGULAR_RATIO`` of the arm's reference."""
    return manipulability_index(robot, u) < SINGULAR_RATIO * reference_manipulability(robot)


def manipulability_gradient(robot: Robot, u: np.ndarray) -> tuple[float, np.ndarray]:
    """Yoshikawa's manipulability w = sqrt(det(J J^T)) of the task Jacobian, and dw/du.

    w is zero on a singularity (e.g. the stretched planar arm, where
    w = l1 l2 |sin q2|). Its derivative is ``dw/du_j = w tr(J^T (J J^T)^-1 dJ/du_j)``
    with ``dJ/du_j`` from Pinocchio's Jacobian time variation at ``v = e_j``.

    Args:
        u: URDF joint values [rad], shape (nv,).

    Returns:
        w [m^k] (k translation rows of the task), dw/du [per rad], shape (nv,).
    """
    model, data = robot.model, robot.data
    J = task_jacobian(robot, u)
    A = J @ J.T
    w = float(np.sqrt(max(np.linalg.det(A), 0.0)))
    if w < 1e-14:
        return w, np.zeros(robot.nv)
    AiJ = np.linalg.solve(A, J)
    grad = np.zeros(robot.nv)
    rows = robot.space.rows
    for j in range(robot.nv):
        v = np.zeros(robot.nv)
        v[j] = 1.0
        pin.computeJointJacobiansTimeVariation(model, data, u, v)
        dJ = pin.getFrameJacobianTimeVariation(model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)[rows]
        grad[j] = w * float(np.sum(AiJ * dJ))
    return w, grad
