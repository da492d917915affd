"""What every IK solver returns (:class:`IKSolutions`), and the manipulability of batched configurations."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lm_rules import POSITION_TOL, ROTATION_TOL


@dataclass(frozen=True)
class IKSolutions:
    """Every IK solution of N targets.

    Attributes:
        u: URDF joint values [rad], shape (N, S, nv) (S solution slots per target).
        valid: True where slot s is a solution reaching the target to 1e-9 m / 1e-9 rad, shape (N, S).
        branch: index into ``robot.branch_names`` of each slot, shape (N, S) (-1 where not valid).
        manipulability: Yoshikawa's sqrt(det(J J^T)) of the task Jacobian at each slot, shape (N, S),
            or None when the solver did not compute it.
        checked: False when the solutions were neither verified by FK nor labelled by the branch
            tests (a closed form's fast mode: labels from its learned slot -> branch map); the
            caller then checks the solutions it uses.
    """

    u: np.ndarray
    valid: np.ndarray
    branch: np.ndarray
    manipulability: np.ndarray | None = None
    checked: bool = True

    @property
    def reachable(self) -> np.ndarray:
        """True where a target has at least one solution, shape (N,)."""
        return self.valid.any(axis=1)


def manipulability_of_frames(robot, frames) -> np.ndarray:
    """Yoshikawa's sqrt(det(J J^T)) of the task rows of the tip Jacobian, for batched frames, shape (...)."""
    J = robot.chain.jacobians(frames)[..., robot.space.rows, :]
    if J.shape[-1] == J.shape[-2] == 2:  # written out: LAPACK per 2x2 matrix costs 10x more
        return np.abs(J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0])
    if J.shape[-1] == J.shape[-2]:
        return np.abs(np.linalg.det(J))
    return np.sqrt(np.maximum(np.linalg.det(J @ np.swapaxes(J, -1, -2)), 0.0))


PARAMETER_MATCH = 10.0  # [-] same_at_parameter: a difference explained by this many FK tolerances is none


def same_at_parameter(robot, frames, u: np.ndarray, sols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """True where a solution at u's own redundancy parameter is the configuration u again, shape (N, S).

    For a redundant arm solved at a fixed parameter (the SRS arm angle, the Panda's q7) the map from the
    joints to (pose, parameter) is locally invertible, with the Jacobian ``A = [J / reach; rows]`` (the task
    Jacobian's position rows divided by the reach, the parameter's rows below). The difference
    ``d = sols - u`` (modulo 2 pi for revolute joints) is split along A's right singular vectors ``v_k``; a
    solution counts as u when ``|v_k . d| <= PARAMETER_MATCH tol / sigma_k`` in every direction, ``tol`` the
    FK tolerance relative to the reach (1e-9 m / reach, 1e-9 rad): the difference is what reaching the
    pose to the IK's tolerance leaves, and no absolute joint tolerance enters. Another solution of the same
    pose and parameter differs along directions that move the tip or the parameter by far more.

    Args:
        frames: ``robot.chain.frames(u)``; u: configurations [rad], shape (N, nv).
        sols: candidate solutions, shape (N, S, nv); rows: the parameter's Jacobian rows, shape (N, r, nv).
    """
    d = sols - u[:, None, :]
    d = np.where(robot.revolute, np.angle(np.exp(1j * d)), d)
    J = robot.chain.jacobians(frames)[..., robot.space.rows, :]
    position = np.arange(6)[robot.space.rows] < 3
    J = np.where(position[:, None], J / robot.chain.reach, J)
    A = np.concatenate([J, rows], axis=1)
    _, sigma, Vt = np.linalg.svd(A)
    sigma = np.concatenate([sigma, np.zeros((len(u), robot.nv - sigma.shape[1]))], axis=1)
    tol = np.hypot(POSITION_TOL / robot.chain.reach, ROTATION_TOL)
    with np.errstate(divide="ignore"):
        bound = PARAMETER_MATCH * tol / sigma  # (N, nv); inf along a direction neither moves
    c = np.einsum("nkj,nsj->nsk", Vt, d)
    return np.all(np.abs(c) <= bound[:, None, :], axis=2)


TEST_KINDS = {"joint_sign": 0, "shoulder": 1, "elbow": 2}  # the kernels' codes (ik/srs_kernel._branch_label)


def branch_test_table(tests) -> np.ndarray | None:
    """The branch tests as the kernels' table (B, 4) of (kind, a, b, point), 0-based joints; None for another kind."""
    rows = []
    for t in tests:
        if t.type not in TEST_KINDS:
            return None
        a = t.joints[0] - 1
        b = t.joints[1] - 1 if len(t.joints) > 1 else a
        rows.append((TEST_KINDS[t.type], a, b, a if t.point is None else t.point - 1))
    return np.array(rows, dtype=np.int64).reshape(len(rows), 4)
