"""Closed-form inverse kinematics of 7R SRS arms (spherical shoulder, revolute elbow, spherical wrist), vectorized.

Reference: M. Shimizu, H. Kakuya, W.-K. Yoon, K. Kitagaki, K. Kosuge, "Analytical inverse kinematic
computation for 7-DOF redundant manipulators with joint limits and its application to redundancy
resolution", IEEE Transactions on Robotics 24(5), 2008 (below: Shimizu). KUKA LBR iiwa, Motoman SIA,
and most 7-axis industrial arms are of this family.

Geometry (all in the robot's base frame at u = 0, so that the URDF joint values are the
product-of-exponentials angles of the axes ``z_j``):

* axes 1, 2, 3 meet in the shoulder point ``S``; axes 3, 4, 5 meet in the elbow point ``E``;
  axes 5, 6, 7 meet in the wrist point ``W``; axis 4 is perpendicular to the upper arm ``E - S``
  and to the forearm ``W - E``. With ``a = |E - S|``, ``b = |W - E|``:

      E(u) = S + R_1 R_2 R_3 (E_0 - S)
      W(u) = E(u) + R_1 R_2 R_3 R_4 (W_0 - E_0)
      T(u) = W(u) + R_1 ... R_7 (p_0 - W_0),   R(u) = R_1 ... R_7 R_0        (R_j = exp(z_j^ u_j))

* **Arm angle** (Shimizu's psi): with ``v = (W - S) / |W - S|``, the elbow lies on a circle about
  the shoulder-wrist line, ``E = C + rho (cos(psi) r + sin(psi) v x r)``, where
  ``C = S + a cos(alpha) v``, ``rho = a sin(alpha)``, ``cos(alpha) = (a^2 + D^2 - b^2) / (2 a D)``,
  ``D = |W - S|``, and ``r`` is the unit component of axis 1 perpendicular to ``v``: psi = 0 is the
  elbow in the plane of axis 1 and the shoulder-wrist line, on axis 1's positive side (Shimizu's
  reference plane: the arm with joint 3 at 0). ``r`` is undefined when the wrist point is on
  axis 1 (a fixed direction perpendicular to axis 1 is used there).

For one psi, the 8 solutions follow from Paden-Kahan subproblems (signs of Shimizu's GC2, GC4, GC6):

1. elbow: ``D^2 = a^2 + b^2 + 2 a b cos(u_4 + phi_0)`` (``phi_0`` the angle of the straight/bent arm at
   u_4 = 0 about axis 4), two signs;
2. shoulder: ``R_1 R_2 e_u = (E - S) / a`` (subproblem 2, two solutions), then u_3 from
   ``R_3 R_4 f = (R_1 R_2)^T (W - E)`` (subproblem 1);
3. wrist: ``R_5 R_6 z_7 = (R_1 .. R_4)^T R R_0^T z_7`` (subproblem 2, two solutions), then u_7
   (subproblem 1).

Arms whose axes miss these points by a little (the kuka_experimental iiwa's URDF has 0.44 mm
offsets at joints 2 and 4) are solved on the nearest SRS geometry, then a few Newton steps on the
real chain solve ``pose(u) = target`` together with ``psi(u) = psi`` (7 equations, 7 unknowns), so
that every returned solution reaches its target to 1e-9 of the reach at the requested arm angle.

Above 500 lines on purpose: the SRS family's detection, closed form and solver belong together (one
family, one module, like :mod:`.opw` and :mod:`.ur`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..kinematics import cross, joint_axis, sample_configurations, wrap_angles
from .lm_rules import POSITION_TOL, ROTATION_TOL
from .solutions import IKSolutions, manipulability_of_frames, same_at_parameter

__all__ = ["SRSParameters", "arm_angle_rows", "arm_angles", "detect_srs", "solve_srs", "solve_srs_at"]

ANGLE_TOL = 1e-9  # [rad] exact structural angle conditions
LENGTH_TOL = 1e-9  # [-] exact structural distances, relative to the arm's size
NEAR_TOL = 2e-3  # [-] an arm whose axes miss the SRS points by at most this (relative to its size) is polished
NEWTON_STEPS = 5
NEWTON_DONE = 1e-13  # [m, rad] residual below which the Newton steps stop
STRETCHED = np.deg2rad(5.0)  # [rad] verification leaves out |u4 + phi0| below this on polished arms
SOLVE_BATCH = 4096  # solutions per batch of solve_many
ARM_ANGLES = 24  # arm angle samples of solve_srs (slots: 8 per sample)


@dataclass(frozen=True)
class SRSParameters:
    """Geometry of an SRS arm at u = 0, in the robot's base frame.

    Attributes:
        z: unit joint axes at u = 0, shape (7, 3).
        S, E0, W0: shoulder, elbow and wrist points [m], shape (3,) each.
        a, b: upper arm |E0 - S| and forearm |W0 - E0| [m].
        phi0: angle from the upper arm direction to the forearm about axis 4 at u = 0 [rad].
        w_tip: the wrist point in the tip frame [m], shape (3,).
        R0: tip rotation at u = 0, shape (3, 3).
        e_local: the elbow point in joint 3's frame [m], shape (3,).
        offset: largest miss of an axis from its SRS point [m] (0 for an exact SRS arm).
        polish: True when the offset needs the Newton steps.
    """

    z: np.ndarray
    S: np.ndarray
    E0: np.ndarray
    W0: np.ndarray
    a: float
    b: float
    phi0: float
    w_tip: np.ndarray
    R0: np.ndarray
    e_local: np.ndarray
    offset: float
    polish: bool


def _nearest_point(P: list[np.ndarray], Z: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """The point nearest (least squares) to the lines P_i + t Z_i, and its largest distance to one of them."""
    A = np.zeros((3, 3))
    y = np.zeros(3)
    for p, z in zip(P, Z, strict=True):
        M = np.eye(3) - np.outer(z, z)
        A += M
        y += M @ p
    x = np.linalg.lstsq(A, y, rcond=None)[0]
    miss = max(float(np.linalg.norm((np.eye(3) - np.outer(z, z)) @ (x - p))) for p, z in zip(P, Z, strict=True))
    return x, miss


def _angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two directions [rad], in [0, pi] (atan2 form)."""
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), float(u @ v)))


def detect_srs(model: pin.Model, tip_id: int) -> SRSParameters:
    """SRS parameters of a 7R arm, from its geometry at u = 0.

    Long on purpose: one test per geometric condition of an SRS arm, each with its own reason for the note.

    Conditions (lengths relative to the arm's size, the polyline through the joint origins and the tip):
    seven revolute joints in one chain with the tip after joint 7; axes 1, 2, 3 meet in one point S,
    axes 3, 4, 5 in E, axes 5, 6, 7 in W, each to ``NEAR_TOL`` (to ``LENGTH_TOL`` the arm is exact, else it is
    polished by Newton steps); axes 1 and 2, 5 and 6, 6 and 7 not parallel; axis 4 perpendicular to E - S and
    W - E (to 1e-6 rad); S, E, W distinct.

    Raises:
        ValueError: the arm is not of this family; the message names the failed condition.
    """
    n = model.njoints - 1
    if model.nq != 7 or model.nv != 7 or n != 7:
        raise ValueError(f"the model has {n} joints (nq = {model.nq}); an SRS arm has exactly 7 revolute joints")
    for j in range(1, 8):
        joint = model.joints[j]
        kind = joint.shortname().removeprefix("JointModel")
        if joint.nq != 1 or not kind.startswith("R"):
            raise ValueError(f"joint {j} ({model.names[j]!r}) is not a revolute joint ({joint.shortname()})")
        if model.parents[j] != j - 1:
            raise ValueError(f"the joints are not one serial chain: joint {j}'s parent is joint {model.parents[j]}")
    if model.frames[tip_id].parentJoint != 7:
        raise ValueError(f"the tip frame moves with joint {model.frames[tip_id].parentJoint}, not after joint 7")
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(7))
    T_tip = pin.updateFramePlacement(model, data, tip_id)
    P = [data.oMi[j].translation.copy() for j in range(1, 8)]
    Z = np.array([data.oMi[j].rotation @ joint_axis(model.joints[j]) for j in range(1, 8)])
    Z /= np.linalg.norm(Z, axis=1)[:, None]
    pts = [*P, T_tip.translation]
    size = max(sum(float(np.linalg.norm(b - a)) for a, b in zip(pts[:-1], pts[1:], strict=True)), 1e-300)
    S, miss_s = _nearest_point(P[0:3], list(Z[0:3]))
    E0, miss_e = _nearest_point(P[2:5], list(Z[2:5]))
    W0, miss_w = _nearest_point(P[4:7], list(Z[4:7]))
    offset = max(miss_s, miss_e, miss_w)
    for name, miss in (("axes 1, 2, 3 (shoulder)", miss_s), ("axes 3, 4, 5 (elbow)", miss_e)):
        if miss > NEAR_TOL * size:
            raise ValueError(f"{name} do not meet in one point (miss {1e3 * miss:.4g} mm)")
    if miss_w > NEAR_TOL * size:
        raise ValueError(f"axes 5, 6, 7 do not meet in one point (miss {1e3 * miss_w:.4g} mm): no spherical wrist")
    for i, j in ((0, 1), (4, 5), (5, 6)):
        if min(_angle_between(Z[i], Z[j]), np.pi - _angle_between(Z[i], Z[j])) < 1e-6:
            raise ValueError(f"axes {i + 1} and {j + 1} are parallel")
    a, b = float(np.linalg.norm(E0 - S)), float(np.linalg.norm(W0 - E0))
    if min(a, b) <= 1e-6 * size:
        raise ValueError("the shoulder, elbow and wrist points are not distinct")
    e_u, f = (E0 - S) / a, (W0 - E0) / b
    for name, d in (("upper arm", e_u), ("forearm", f)):
        if abs(np.pi / 2 - _angle_between(Z[3], d)) > 1e-6:
            raise ValueError(f"axis 4 is not perpendicular to the {name}")
    phi0 = float(np.arctan2(Z[3] @ np.cross(e_u, f), e_u @ f))
    R0 = T_tip.rotation.copy()
    e_local = data.oMi[3].rotation.T @ (E0 - data.oMi[3].translation)
    return SRSParameters(
        z=Z,
        S=S,
        E0=E0,
        W0=W0,
        a=a,
        b=b,
        phi0=phi0,
        w_tip=R0.T @ (W0 - T_tip.translation),
        R0=R0,
        e_local=e_local,
        offset=offset,
        polish=offset > LENGTH_TOL * size,
    )


# -- subproblems (vectorized over leading axes) -------------------------------------------------------


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _rot(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues rotation about a fixed unit axis (3,), angles (...) -> (..., 3, 3)."""
    K = pin.skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _sp1(w: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Paden-Kahan subproblem 1: theta with exp(w^ theta) p = q (w fixed unit (3,), p, q (..., 3))."""
    pp = p - _dot(p, w)[..., None] * w
    qq = q - _dot(q, w)[..., None] * w
    return np.arctan2(_dot(w, cross(pp, qq)), _dot(pp, qq))


def _sp2(w1: np.ndarray, w2: np.ndarray, p: np.ndarray, q: np.ndarray, sign: np.ndarray):
    """Paden-Kahan subproblem 2: exp(w1^ t1) exp(w2^ t2) p = q, the root of the given sign.

    ``c = exp(w2^ t2) p = exp(-w1^ t1) q = alpha w1 + beta w2 + gamma w1 x w2`` with
    ``alpha = (k (w2.p) - w1.q) / (k^2 - 1)``, ``beta = (k (w1.q) - w2.p) / (k^2 - 1)``, ``k = w1.w2``,
    ``gamma = sign sqrt((|p|^2 - alpha^2 - beta^2 - 2 alpha beta k) / |w1 x w2|^2)``.

    Returns:
        t1, t2 of shape (...), and ok (...) where a solution exists.
    """
    k = float(w1 @ w2)
    n = np.cross(w1, w2)
    n2 = float(n @ n)
    wp, wq = _dot(p, w2), _dot(q, w1)
    alpha = (k * wp - wq) / (k * k - 1.0)
    beta = (k * wq - wp) / (k * k - 1.0)
    pp = _dot(p, p)
    g2 = (pp - alpha**2 - beta**2 - 2.0 * alpha * beta * k) / n2
    ok = g2 >= -1e-12 * np.maximum(pp, 1e-300)
    g = sign * np.sqrt(np.maximum(g2, 0.0))
    c = alpha[..., None] * w1 + beta[..., None] * w2 + g[..., None] * n
    return _sp1(w1, c, q), _sp1(w2, p, c), ok


def _reference(params: SRSParameters, v: np.ndarray) -> np.ndarray:
    """Unit reference direction r of the arm angle, perpendicular to v (..., 3)."""
    z1 = params.z[0]
    r = z1 - _dot(v, z1)[..., None] * v
    nr = np.linalg.norm(r, axis=-1)
    # wrist point on axis 1: a fixed direction perpendicular to axis 1
    alt = np.eye(3)[int(np.argmin(np.abs(z1)))]
    alt = alt - (alt @ z1) * z1
    r2 = alt - _dot(v, alt)[..., None] * v
    bad = nr < 1e-12
    r = np.where(bad[..., None], r2, r)
    return r / np.linalg.norm(r, axis=-1)[..., None]


def _elbow_circle(params: SRSParameters, W: np.ndarray):
    """Circle of elbow points for wrist points W (..., 3): centre C, radius rho, axis v, reference r, D, ok."""
    a, b = params.a, params.b
    d = W - params.S
    D = np.linalg.norm(d, axis=-1)
    v = d / np.maximum(D, 1e-300)[..., None]
    # an arm polished by Newton steps reaches a little beyond its nearest SRS geometry: clamped there
    eps = 8 * np.finfo(float).eps * (a + b) ** 2 + (8.0 * params.offset * (a + b) if params.polish else 0.0)
    f_out = (a + b) ** 2 - D * D
    f_in = D * D - (a - b) ** 2
    ok = (f_out >= -eps) & (f_in >= -eps) & (D > 0)
    cos_al = np.clip((a * a + D * D - b * b) / (2.0 * a * np.maximum(D, 1e-300)), -1.0, 1.0)
    rho = a * np.sqrt(np.maximum(1.0 - cos_al * cos_al, 0.0))
    C = params.S + (a * cos_al)[..., None] * v
    return C, rho, v, _reference(params, v), D, ok


# -- inverse kinematics -----------------------------------------------------------------------------------


def solve_srs_at(
    params: SRSParameters, R: np.ndarray, p: np.ndarray, psi: np.ndarray, chain=None, family=None, newton: bool = True
):
    """Solutions of tip poses at given arm angles (Shimizu's closed form; no loop over the poses).

    Long on purpose: Shimizu et al.'s closed form step for step (shoulder, elbow, wrist subproblems).

    Args:
        params: from :func:`detect_srs`.
        R, p: tip rotations (..., 3, 3) and positions (..., 3) [m] in the robot's base frame.
        psi: arm angles [rad], broadcastable with the poses' leading shape.
        chain: the robot's :class:`~robot_placement.kinematics.Chain`; needed when ``params.polish``.
        family: None for all 8 solutions, else the solution index (0-7) of each pose, broadcastable.
        newton: False leaves out the Newton steps of a near-SRS arm (``params.polish``): the solutions of its
            nearest SRS geometry, off their targets by about the offsets (the redundancy's grid).

    Returns:
        u: URDF joint values [rad] in (-pi, pi], shape (..., 8, 7) (family None; slot
            ``4 i_shoulder + 2 i_elbow + i_wrist``, i = 0 for the + root of each subproblem) or (..., 7);
            NaN where no solution exists.
        valid: shape (..., 8) or (...), the geometry admits the solution (the caller checks it by FK).
    """
    R = np.asarray(R, float)
    p = np.asarray(p, float)
    psi = np.asarray(psi, float)
    if family is None:
        fam = np.arange(8)
        psi = np.asarray(psi)[..., None]
        return solve_srs_at(params, R[..., None, :, :], p[..., None, :], psi, chain, fam, newton)
    fam = np.asarray(family)
    shape = np.broadcast_shapes(p.shape[:-1], psi.shape, fam.shape)
    R = np.broadcast_to(R, shape + (3, 3))
    p = np.broadcast_to(p, shape + (3,))
    psi = np.broadcast_to(psi, shape)
    ss = np.where(np.broadcast_to(fam, shape) & 4, -1.0, 1.0)
    se = np.where(np.broadcast_to(fam, shape) & 2, -1.0, 1.0)
    sw = np.where(np.broadcast_to(fam, shape) & 1, -1.0, 1.0)
    z = params.z
    a, b = params.a, params.b
    with np.errstate(invalid="ignore", divide="ignore"):
        W = p + np.einsum("...ij,j->...i", R, params.w_tip)
        C, rho, v, r, D, ok = _elbow_circle(params, W)
        ok &= np.isfinite(W).all(axis=-1) & np.isfinite(R).all(axis=(-1, -2))
        E = C + rho[..., None] * (np.cos(psi)[..., None] * r + np.sin(psi)[..., None] * cross(v, r))
        # 1. elbow: D^2 = a^2 + b^2 + 2 a b cos(u4 + phi0)
        f_out = np.maximum((a + b) ** 2 - D * D, 0.0)
        f_in = np.maximum(D * D - (a - b) ** 2, 0.0)
        c4 = (D * D - a * a - b * b) / (2.0 * a * b)
        s4 = np.sqrt(f_out * f_in) / (2.0 * a * b)
        u4 = np.arctan2(se * s4, c4) - params.phi0
        # 2. shoulder: R1 R2 e_u = (E - S) / a, then u3 from R3 R4 f = (R1 R2)^T (W - E)
        e_u = (params.E0 - params.S) / a
        q = (E - params.S) / a
        u1, u2, ok_s = _sp2(z[0], z[1], np.broadcast_to(e_u, q.shape), q, ss)
        R12 = _rot(z[0], u1) @ _rot(z[1], u2)
        R4j = _rot(z[3], u4)
        x = R4j @ (params.W0 - params.E0)
        y = np.einsum("...ji,...j->...i", R12, W - E)
        u3 = _sp1(z[2], x, y)
        R14 = R12 @ _rot(z[2], u3) @ R4j
        # 3. wrist: R5 R6 z7 = Rw z7 with Rw = R1..4^T R R0^T, then u7
        Rw = np.swapaxes(R14, -1, -2) @ (R @ params.R0.T)
        u5, u6, ok_w = _sp2(z[4], z[5], np.broadcast_to(z[6], shape + (3,)), Rw @ z[6], sw)
        R56 = _rot(z[4], u5) @ _rot(z[5], u6)
        xr = np.cross(z[6], z[5])
        xr = xr / np.linalg.norm(xr)
        target = np.einsum("...ji,...j->...i", R56, Rw @ xr)
        u7 = _sp1(z[6], np.broadcast_to(xr, target.shape), target)
    u = wrap_angles(np.stack([u1, u2, u3, u4, u5, u6, u7], axis=-1))
    valid = ok & ok_s & ok_w & np.isfinite(u).all(axis=-1)
    if params.polish and newton:
        if chain is None:
            raise ValueError("an SRS arm with offsets needs the chain for the Newton steps")
        u, valid = _newton(params, chain, u, valid, R, p, psi)
    u = np.where(valid[..., None], u, np.nan)
    return u, valid


def solve_srs(
    params: SRSParameters, R: np.ndarray, p: np.ndarray, chain=None, n_psi: int = ARM_ANGLES, newton: bool = True
):
    """Every solution at ``n_psi`` arm angles ``psi_i = -pi + 2 pi (i + 1/2) / n_psi``: shape (N, 8 n_psi, 7).

    Slot ``8 i + k`` is solution k (:func:`solve_srs_at`) at arm angle ``psi_i``.
    """
    psi = arm_angle_grid(n_psi)
    u, valid = solve_srs_at(params, R[:, None], p[:, None], psi[None, :], chain, None, newton)  # (N, n_psi, 8, ...)
    n = len(p)
    return u.reshape(n, 8 * n_psi, 7), valid.reshape(n, 8 * n_psi)


def arm_angle_grid(n_psi: int) -> np.ndarray:
    """The sampled arm angles [rad], shape (n_psi,), cell centres of (-pi, pi]."""
    return -np.pi + 2.0 * np.pi * (np.arange(n_psi) + 0.5) / n_psi


def _elbow_points(params: SRSParameters, f) -> np.ndarray:
    """The elbow point of configurations from their frames: fixed in joint 3's frame, shape (..., 3)."""
    return f.p[..., 2, :] + np.einsum("...ij,j->...i", f.R[..., 2, :, :], params.e_local)


def arm_angles(params: SRSParameters, chain, u: np.ndarray) -> np.ndarray:
    """The arm angle psi [rad] of configurations u (..., 7) (the elbow point about the shoulder-wrist line)."""
    f = chain.frames(np.asarray(u, float))
    E = _elbow_points(params, f)
    W = f.tip_p + np.einsum("...ij,j->...i", f.tip_R, params.w_tip)
    return _angle_of(params, E, W)


def arm_angle_rows(params: SRSParameters, f) -> np.ndarray:
    """d psi / d u at configurations with frames f, the wrist point held (the Newton steps' 7th row), (..., 1, 7).

    psi is the angle of the elbow point E about the shoulder-wrist line; with W fixed (the pose fixes it) only
    joints 1-3 move E: ``d psi / d u_j = grad_E psi . (z_j x (E - o_j))``.
    """
    E = _elbow_points(params, f)
    W = f.tip_p + np.einsum("...ij,j->...i", f.tip_R, params.w_tip)
    d = W - params.S
    v = d / np.linalg.norm(d, axis=-1)[..., None]
    r = _reference(params, v)
    s_dir = cross(v, r)
    e = E - params.S
    x, y = _dot(e, r), _dot(e, s_dir)
    grad_E = (x[..., None] * s_dir - y[..., None] * r) / np.maximum(x * x + y * y, 1e-300)[..., None]
    rows = np.zeros(E.shape[:-1] + (1, 7))
    dE = cross(f.z[..., :3, :], E[..., None, :] - f.p[..., :3, :])
    rows[..., 0, :3] = _dot(dE, grad_E[..., None, :])
    return rows


def _angle_of(params: SRSParameters, E: np.ndarray, W: np.ndarray) -> np.ndarray:
    d = W - params.S
    v = d / np.linalg.norm(d, axis=-1)[..., None]
    r = _reference(params, v)
    e = E - params.S
    return np.arctan2(_dot(e, cross(v, r)), _dot(e, r))


def _newton(params, chain, u, valid, R, p, psi):
    """Newton steps on the real chain: pose(u) = (R, p) and psi(u) = psi, shapes (..., 8, 7) -> same."""
    W = p + np.einsum("...ij,j->...i", R, params.w_tip)  # the wrist point the target fixes
    d = W - params.S
    v = d / np.linalg.norm(d, axis=-1)[..., None]
    r = _reference(params, v)
    s_dir = cross(v, r)
    u = np.where(valid[..., None], u, 0.0)
    for _ in range(NEWTON_STEPS):
        f = chain.frames(u)
        ep = p - f.tip_p
        A = R @ np.swapaxes(f.tip_R, -1, -2)
        er = 0.5 * np.stack([A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0], A[..., 1, 0] - A[..., 0, 1]], -1)
        E = _elbow_points(params, f)
        e = E - params.S
        x, y = _dot(e, r), _dot(e, s_dir)
        epsi = wrap_angles(psi - np.arctan2(y, x))
        grad_E = (x[..., None] * s_dir - y[..., None] * r) / np.maximum(x * x + y * y, 1e-300)[..., None]
        J = np.zeros(u.shape[:-1] + (7, 7))
        J[..., :6, :] = chain.jacobians(f)
        dE = cross(f.z[..., :3, :], E[..., None, :] - f.p[..., :3, :])  # (..., 3 joints, 3)
        J[..., 6, :3] = _dot(dE, grad_E[..., None, :])
        rhs = np.concatenate([ep, er, epsi[..., None]], axis=-1)
        if not np.any(valid & (np.abs(rhs).max(axis=-1) > NEWTON_DONE)):  # quadratic convergence: 2-3 steps
            break
        with np.errstate(invalid="ignore"):
            ok = np.abs(np.linalg.det(J)) > 1e-14
            Jsafe = np.where(ok[..., None, None], J, np.eye(7))
            du = np.linalg.solve(Jsafe, rhs[..., None])[..., 0]
        u = u + np.where(ok[..., None], du, 0.0)
    return wrap_angles(u), valid & np.isfinite(u).all(axis=-1)


# -- the solver ---------------------------------------------------------------------------------------------


class ParameterSolver:
    """What the closed forms with a redundancy parameter (the SRS arm angle, the Panda's q7) share."""

    batched = True
    redundant = True
    label_map = None

    def _check(self, u, valid, R, p):
        """The solutions u (..., 7) [rad] zeroed where not ``valid``, valid & FK within 1e-9 m / 1e-9 rad, frames."""
        robot = self.robot
        u = np.where(valid[..., None], u, 0.0)
        f = robot.chain.frames(u)
        dp, dR = robot.space.errors(f.tip_R, f.tip_p, R, p)
        ok = valid & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL)
        return u, ok, f


class SRSSolver(ParameterSolver):
    """The SRS closed form as an :class:`~robot_placement.ik.IKSolver`: 8 solutions at each sampled arm angle.

    ``solve_many`` returns ``S = 8 n_psi`` slots per target (slot ``8 i + k``: solution k at
    ``arm_angle_grid(n_psi)[i]``), each checked by FK (1e-9 m / 1e-9 rad) and labelled by the robot's branch
    tests; :meth:`solve_at` gives the 8 solutions at any arm angles (the continuous polish of the redundancy,
    :mod:`robot_placement.evaluation.redundancy`).
    """

    name = "srs"

    def __init__(self, robot, params: SRSParameters, note: str = "", n_psi: int = ARM_ANGLES):
        self.robot = robot
        self.params = params
        self.note = note
        self.n_psi = n_psi

    def solve_at(self, R: np.ndarray, p: np.ndarray, psi: np.ndarray, family=None):
        """Solutions at arm angles psi [rad] (:func:`solve_srs_at`), FK checked: u, ok, frames."""
        u, valid = solve_srs_at(self.params, R, p, psi, self.robot.chain, family)
        R, p = np.asarray(R), np.asarray(p)
        if family is None:
            R, p = R[..., None, :, :], p[..., None, :]
        return self._check(u, valid, R, p)

    def solve_many(self, R, p, warm=None, wanted=None, checked: bool = True):
        """See :meth:`robot_placement.ik.IKSolver.solve_many`.

        With ``checked`` False (the redundancy's grid, :mod:`robot_placement.evaluation.redundancy`): no FK check, no
        manipulability, branches from the joint signs, and on a near-SRS arm the solutions of its nearest SRS
        geometry (no Newton steps; off their targets by about the offsets); the caller solves and checks the
        configurations it uses.
        """
        R, p = np.asarray(R, float), np.asarray(p, float)
        n, S = len(p), 8 * self.n_psi
        u, ok = np.zeros((n, S, 7)), np.zeros((n, S), dtype=bool)
        branch, w = np.full((n, S), -1), np.zeros((n, S))
        step = max(1, SOLVE_BATCH // S)  # FK of large stacks is slower per configuration (cache)
        if not checked:  # compiled (redundancy_kernel.grid_solutions), the arithmetic of solve_srs
            from . import srs_kernel as redundancy_kernel  # numba: compiled on first use

            geo = geometry_arrays(self.params)
            redundancy_kernel.grid_solutions(geo, np.ascontiguousarray(R), np.ascontiguousarray(p), self.n_psi, u, ok)
            return IKSolutions(u, ok, np.where(ok, self.robot.branch_index(u), -1), None, False)
        for a in range(0, n, step):
            sl = slice(a, a + step)
            uc, valid = solve_srs(self.params, R[sl], p[sl], self.robot.chain, self.n_psi)
            u[sl], ok[sl], f = self._check(uc, valid, R[sl, None], p[sl, None])
            branch[sl] = np.where(ok[sl], self.robot.branch_index(u[sl], f), -1)
            w[sl] = manipulability_of_frames(self.robot, f)
        return IKSolutions(u, ok, branch, w)

    def arm_angles(self, u: np.ndarray) -> np.ndarray:
        """Arm angle [rad] of configurations u (..., 7) (:func:`arm_angles`)."""
        return arm_angles(self.params, self.robot.chain, u)

    def verify(self, n: int = 200, seed: int = 0) -> str:
        """ "" when the FK of n random in-limit configurations are found again at their own arm angles, else why.

        Found means a solution at the configuration's arm angle equals it up to what reaching the pose to the
        FK tolerance explains (:func:`~robot_placement.ik.solutions.same_at_parameter`, with
        :func:`arm_angle_rows` as the parameter's rows).

        Configurations near a singularity (manipulability below 1e-4 of the samples' largest) are left out, and on
        an arm polished by Newton steps those within ``STRETCHED`` of the stretched elbow too (there the offsets
        move the solution across the elbow sign of the nearest SRS geometry).
        """
        robot = self.robot
        U = sample_configurations(robot.urdf_lower, robot.urdf_upper, n, seed)
        f = robot.chain.frames(U)
        w = manipulability_of_frames(robot, f)
        regular = w > 1e-4 * w.max()
        if self.params.polish:
            regular &= np.abs(wrap_angles(U[:, 3] + self.params.phi0)) > STRETCHED
        u, ok, _ = self.solve_at(f.tip_R, f.tip_p, self.arm_angles(U))
        # found: equal to what the FK tolerance explains, the arm angle's row beside the task Jacobian's (no
        # absolute joint tolerance: near a wrist singularity a correct solution differs by more than 1e-7 rad)
        found = (same_at_parameter(robot, f, U, u, arm_angle_rows(self.params, f)) & ok).any(axis=1)
        missed = regular & ~found
        if missed.any():
            i = int(np.argmax(missed))
            return (
                f"{int(missed.sum())} of {int(regular.sum())} random configurations were not found at their arm angle "
                f"(e.g. u = {np.round(np.rad2deg(U[i]), 3).tolist()} deg)"
            )
        return ""


def make_srs_solver(robot) -> tuple[SRSSolver | None, str]:
    """The verified SRS solver of a robot, or (None, why not)."""
    try:
        params = detect_srs(robot.model, robot.tip_id)
    except ValueError as e:
        return None, f"srs: {e}"
    how = f", polished by Newton steps for offsets of {1e3 * params.offset:.3g} mm" if params.polish else ""
    solver = SRSSolver(robot, params, note=f"srs closed form (Shimizu et al. 2008){how}, verified by FK")
    problem = solver.verify()
    if problem:
        return None, f"srs: detected but FK verification failed: {problem}"
    return solver, ""


def geometry_arrays(params) -> tuple:
    """An SRS arm's geometry as the kernels' arguments: (Z, P, R0, sc) (:mod:`robot_placement.ik.srs_kernel`)."""
    P = np.ascontiguousarray([params.S, params.E0, params.W0, params.w_tip, params.e_local], dtype=float)
    sc = np.array([params.a, params.b, params.phi0, params.offset, 1.0 if params.polish else 0.0])
    return (np.ascontiguousarray(params.z, dtype=float), P, np.ascontiguousarray(params.R0, dtype=float), sc)
