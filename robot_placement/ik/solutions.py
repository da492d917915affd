"""What every IK solver returns (:class:`IKSolutions`), and the manipulability of batched configurations."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
