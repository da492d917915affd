"""Poses: conversions between ``pin.SE3`` and the vendor's x, y, z, W, P, R.

Inside the package poses are ``pin.SE3`` in SI units (m, rad). At input and
output they are written as FANUC writes them: position in mm and orientation
as W, P, R in degrees, fixed axes, ``R = Rz(r) Ry(p) Rx(w)`` (this is
Pinocchio's roll-pitch-yaw convention, so ``pin.rpy`` does the work).

A base pose vector ``x_b = (x, y, z, w, p, r)`` (m, rad) is the paper's
``^w x_b`` (eq. 6).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

BASE_DOFS = ("x", "y", "z", "w", "p", "r")
MM = 1e-3  # [m/mm]
DEG = np.pi / 180.0  # [rad/deg]


def dof_unit(dof: str) -> float:
    """SI size of one user unit of a base DOF: [m/mm] for x y z, [rad/deg] for w p r."""
    return MM if dof in ("x", "y", "z") else DEG


def dof_unit_name(dof: str) -> str:
    """``"mm"`` for x y z, ``"deg"`` for w p r."""
    return "mm" if dof in ("x", "y", "z") else "deg"


def pose_from_vector(x_b: np.ndarray) -> pin.SE3:
    """T(x_b) of eq. 6.

    Args:
        x_b: (x, y, z, w, p, r) [m, rad], shape (6,).
    """
    x_b = np.asarray(x_b, dtype=float)
    return pin.SE3(pin.rpy.rpyToMatrix(x_b[3], x_b[4], x_b[5]), x_b[:3].copy())


def vector_from_pose(T: pin.SE3) -> np.ndarray:
    """Inverse of :func:`pose_from_vector`: (x, y, z, w, p, r) [m, rad], shape (6,)."""
    return np.concatenate([T.translation, pin.rpy.matrixToRpy(T.rotation)])


def pose_from_mm_deg(xyz_mm, wpr_deg=(0.0, 0.0, 0.0)) -> pin.SE3:
    """A pose from x, y, z [mm] and W, P, R [deg]."""
    xyz = np.asarray(xyz_mm, dtype=float) * MM
    wpr = np.asarray(wpr_deg, dtype=float) * DEG
    return pose_from_vector(np.concatenate([xyz, wpr]))


def pose_to_mm_deg(T: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """x, y, z [mm] and W, P, R [deg] of a pose."""
    x_b = vector_from_pose(T)
    return x_b[:3] / MM, x_b[3:] / DEG


def vector_to_mm_deg(x_b: np.ndarray) -> np.ndarray:
    """(x, y, z, w, p, r) from [m, rad] to [mm, deg]."""
    return np.asarray(x_b, dtype=float) / np.array([MM] * 3 + [DEG] * 3)


def vector_from_mm_deg(x_b_mm_deg) -> np.ndarray:
    """(x, y, z, w, p, r) from [mm, deg] to [m, rad]."""
    return np.asarray(x_b_mm_deg, dtype=float) * np.array([MM] * 3 + [DEG] * 3)


def base_twist_jacobian(x_b: np.ndarray) -> np.ndarray:
    """d xi_b / d x_b: the base's body twist per unit change of (x, y, z, w, p, r).

    With ``T_b = T(x_b)`` moved to ``T_b exp(xi_b)``, the linear part is
    ``R^T dp`` and the angular part the body-frame rate of the fixed-axis
    W, P, R angles.

    Returns:
        shape (6, 6), [v; omega] in the base frame per [m, rad].
    """
    x_b = np.asarray(x_b, dtype=float)
    R = pin.rpy.rpyToMatrix(x_b[3], x_b[4], x_b[5])
    M = np.zeros((6, 6))
    M[:3, :3] = R.T
    M[3:, 3:] = pin.rpy.computeRpyJacobian(x_b[3:], pin.LOCAL)
    return M


def rotation_entries(X: np.ndarray) -> list[list[np.ndarray]]:
    """The entries ``E[i][j]`` [shape (M,)] of R = Rz(r) Ry(p) Rx(w) of base vectors X (x, y, z, w, p, r) [m, rad]."""
    cw, sw = np.cos(X[:, 3]), np.sin(X[:, 3])
    cp, sp = np.cos(X[:, 4]), np.sin(X[:, 4])
    cr, sr = np.cos(X[:, 5]), np.sin(X[:, 5])
    return [
        [cr * cp, cr * sp * sw - sr * cw, cr * sp * cw + sr * sw],
        [sr * cp, sr * sp * sw + cr * cw, sr * sp * cw - cr * sw],
        [-sp, cp * sw, cp * cw],
    ]


def base_rotations(X: np.ndarray) -> np.ndarray:
    """R = Rz(r) Ry(p) Rx(w) of base vectors X (x, y, z, w, p, r) [m, rad], shape (M, 6) -> (M, 3, 3)."""
    E = rotation_entries(X)
    R = np.empty((len(X), 3, 3))
    for i in range(3):
        for j in range(3):
            R[:, i, j] = E[i][j]
    return R


def targets_in_base(task, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4-5 for M bases: ``bT = (wT_b)^-1 wT`` of every pose, rotations (M, N, 3, 3), positions (M, N, 3) [m].

    Args:
        task: a :class:`~robot_placement.task.Task` (its ``poses`` in the world frame are read).
        X: base vectors (x, y, z, w, p, r) [m, rad], shape (M, 6).
    """
    M, N = len(X), len(task.poses)
    E = rotation_entries(X)
    Rw = np.array([P.rotation for P in task.poses])
    pw = np.array([P.translation for P in task.poses])
    # Rb^T Rw_n as one (3M, 3) @ (3, 3) product per pose: a stack of 3x3 products costs 5x more
    RbT = np.empty((3 * M, 3))
    for i in range(3):
        for j in range(3):
            RbT[j::3, i] = E[i][j]
    R = np.empty((M, N, 3, 3))
    for n in range(N):
        R[:, n] = (RbT @ Rw[n]).reshape(M, 3, 3)
    # p = Rb^T (p_w - x) over (M,) columns, the three terms summed in order (as einsum does,
    # the same bits; 2x faster than the (M, N, 3) broadcasts)
    p = np.empty((M, N, 3))
    x = [X[:, j].copy() for j in range(3)]
    for n in range(N):
        d = [pw[n, j] - x[j] for j in range(3)]
        for i in range(3):
            p[:, n, i] = (E[0][i] * d[0] + E[1][i] * d[1]) + E[2][i] * d[2]
    return R, p


def quaternions(E) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices given by their entries ``E[i][j]`` (each shape (K,)).

    Shepperd's method, vectorized: each row takes the branch of its largest of ``trace, R00, R11, R22`` (no
    division by a small number). Scipy's ``Rotation.from_matrix`` does the same at ~30x the cost per call here.
    """
    r00, r11, r22 = E[0][0], E[1][1], E[2][2]
    tr = r00 + r11 + r22
    K = len(tr)
    q = np.empty((K, 4))
    case = np.argmax(np.stack([tr, r00, r11, r22]), axis=0)
    for c in range(4):
        m = case == c
        if not m.any():
            continue
        e = [[E[i][j][m] for j in range(3)] for i in range(3)]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[m])
            q[m] = np.stack([(e[2][1] - e[1][2]) / s, (e[0][2] - e[2][0]) / s, (e[1][0] - e[0][1]) / s, s / 4], 1)
        elif c == 1:
            s = 2.0 * np.sqrt(1.0 + e[0][0] - e[1][1] - e[2][2])
            q[m] = np.stack([s / 4, (e[0][1] + e[1][0]) / s, (e[0][2] + e[2][0]) / s, (e[2][1] - e[1][2]) / s], 1)
        elif c == 2:
            s = 2.0 * np.sqrt(1.0 + e[1][1] - e[0][0] - e[2][2])
            q[m] = np.stack([(e[0][1] + e[1][0]) / s, s / 4, (e[1][2] + e[2][1]) / s, (e[0][2] - e[2][0]) / s], 1)
        else:
            s = 2.0 * np.sqrt(1.0 + e[2][2] - e[0][0] - e[1][1])
            q[m] = np.stack([(e[0][2] + e[2][0]) / s, (e[1][2] + e[2][1]) / s, s / 4, (e[1][0] - e[0][1]) / s], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def base_configurations(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The cell model's configurations, shape (7 + nv, K): free flyer (x, y, z, quaternion xyzw), then the arm.

    Args:
        X: base vectors (x, y, z, w, p, r) [m, rad], shape (K, 6).
        U: URDF joint values [rad], shape (K, nv).
    """
    return np.ascontiguousarray(np.hstack([base_parts(X), U]).T)


def base_parts(X: np.ndarray) -> np.ndarray:
    """The free flyer's part of the cell model's configurations (x, y, z, quaternion xyzw), shape (K, 7).

    Args:
        X: base vectors (x, y, z, w, p, r) [m, rad], shape (K, 6).
    """
    X = np.asarray(X, dtype=float)
    return np.hstack([X[:, :3], quaternions(rotation_entries(X))])
