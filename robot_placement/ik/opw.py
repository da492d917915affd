"""Closed-form inverse kinematics of OPW arms (ortho-parallel basis, spherical wrist), vectorized.

Reference: M. Brandstötter, A. Angerer, M. Hofbaur, "An analytical solution of the inverse kinematics
problem of industrial serial manipulators with an ortho-parallel basis and a spherical wrist",
Austrian Robotics Workshop 2014 (below: "the paper"); the ROS package opw_kinematics implements the
same equations.

The OPW model (the paper's forward kinematics, its zero pose has the arm pointing up along z):

    psi3 = atan2(a2, c3),   k = sqrt(a2^2 + c3^2)
    cx1  = c2 sin(th2) + k sin(th2 + th3 + psi3) + a1
    cy1  = b
    cz1  = c2 cos(th2) + k cos(th2 + th3 + psi3)
    c    = Rz(th1) (cx1, cy1, cz1) + (0, 0, c1)                  wrist centre
    R_0c = Rz(th1) Ry(th2 + th3),  R_ce = Rz(th4) Ry(th5) Rz(th6),  R_0e = R_0c R_ce
    u_e  = c + c4 R_0e e_z                                        flange origin

with the OPW angles ``th`` and the URDF joint values ``u`` related by ``u = offsets + signs * th``.

:func:`detect_opw` finds these parameters from the geometry of any URDF of the family at u = 0,
whatever axis each joint turns about, and the fixed transforms between the robot's base / tip frames
and the OPW base / flange frames. :func:`solve_opw` returns the 8 OPW solutions for a batch of tip
poses at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..kinematics import joint_axis, wrap_angles

__all__ = ["OPWParameters", "detect_opw", "solve_opw"]

ANGLE_TOL = 1e-9  # [rad] structural angle conditions (perpendicular / parallel axes)
LENGTH_TOL = 1e-9  # [-] structural distance conditions, relative to the arm's size
_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class OPWParameters:
    """Kinematic parameters of an OPW arm and its frames.

    The geometric parameters are those of the paper (see its figure of the zero pose): ``a1`` offset of axis 2
    from axis 1, ``c1`` height of axis 2, ``c2`` upper arm, ``a2`` and ``c3`` the elbow-to-wrist-centre
    offsets (perpendicular to / along axis 4), ``b`` the lateral offset of the arm plane, ``c4`` wrist
    centre to flange along axis 6.

    Attributes:
        a1, a2, b, c1, c2, c3, c4: OPW lengths [m]. :func:`detect_opw` gives c2 > 0, c3 >= 0 and a1 >= 0.
        offsets: shape (6,) [rad], URDF joint values of the OPW zero pose: ``u = offsets + signs * th``.
        signs: shape (6,), +1.0 or -1.0, whether each URDF joint turns the same way as the OPW joint.
        T_base_opw: shape (4, 4), pose of the OPW base frame in the robot's base frame.
        T_flange_tip: shape (4, 4), pose of the robot's tip frame in the OPW flange frame.
    """

    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    offsets: np.ndarray
    signs: np.ndarray
    T_base_opw: np.ndarray
    T_flange_tip: np.ndarray


# -- geometry helpers --------------------------------------------------------------------------------


def _line_angle(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two lines of unit directions u, v [rad], in [0, pi/2] (atan2 form: exact near 0 and pi/2)."""
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), abs(float(u @ v))))


def _closest_points(p1, z1, p2, z2) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of the non-parallel lines p1 + t z1 and p2 + s z2 (unit directions)."""
    d = p2 - p1
    c = float(z1 @ z2)
    den = 1.0 - c * c
    t = (float(d @ z1) - c * float(d @ z2)) / den
    s = (c * float(d @ z1) - float(d @ z2)) / den
    return p1 + t * z1, p2 + s * z2


def _foot(point, p, z) -> np.ndarray:
    """Orthogonal projection of a point on the line p + t z (unit z)."""
    return p + float((point - p) @ z) * z


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _wrap(a):
    """Angles wrapped into (-pi, pi], strictly: :func:`wrap_angles` gives -pi where mod rounds up to 2 pi."""
    w = wrap_angles(a)
    return np.where(w <= -np.pi, w + 2.0 * np.pi, w)


def _homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _check_model(model: pin.Model, tip_id: int) -> None:
    """Structural checks that need no geometry: six revolute joints in one chain, tip after joint 6."""
    n = model.njoints - 1
    if model.nq != 6 or model.nv != 6 or n != 6:
        raise ValueError(
            f"the model has {n} joints (nq = {model.nq}, nv = {model.nv}); an OPW arm has exactly 6 revolute joints"
        )
    for j in range(1, 7):
        joint = model.joints[j]
        kind = joint.shortname().removeprefix("JointModel")
        if joint.nq != 1 or joint.nv != 1 or not kind.startswith("R"):
            raise ValueError(f"joint {j} ({model.names[j]!r}) is not a revolute joint ({joint.shortname()})")
        if model.parents[j] != j - 1:
            raise ValueError(f"the joints are not one serial chain: joint {j}'s parent is joint {model.parents[j]}")
    if not 0 <= tip_id < model.nframes:
        raise ValueError(f"tip frame id {tip_id} is not a frame of the model ({model.nframes} frames)")
    parent = model.frames[tip_id].parentJoint
    if parent != 6:
        raise ValueError(f"the tip frame {model.frames[tip_id].name!r} moves with joint {parent}, not after joint 6")


# -- detection ----------------------------------------------------------------------------------------


def detect_opw(model: pin.Model, tip_id: int) -> OPWParameters:
    """OPW parameters of a 6R arm, from its geometry at u = 0.

    Long on purpose: one test per geometric condition of the OPW family, in the paper's order, each with its own
    reason for the note.

    Structural conditions (each checked with ANGLE_TOL [rad] for angles and LENGTH_TOL times the arm's size
    for distances; the size is the length of the polyline through the joint origins and the tip):
    axis 1 perpendicular to axis 2, axes 2 and 3 parallel and distinct, axis 4 perpendicular to axis 3,
    axes 4 and 5 perpendicular and intersecting (wrist centre C), axis 6 perpendicular to axis 5 and through
    C, and C not on axis 3.

    Conventions chosen (any OPW arm is described by them):

    - OPW base frame: z along axis 1 (pointing to the robot base's +z half space when not horizontal),
      origin at the foot of the robot base origin on axis 1, x along the common perpendicular from axis 1
      to axis 2 at u = 0 (so a1 >= 0 and th1 = 0 at u = 0), y = z x x.
    - Axis 4 is oriented from the elbow towards C (c3 >= 0); the signs of joints 5, 6 give
      |th4|, |th5| <= pi/2 at u = 0; th6 = 0 at u = 0 (offset 0) defines the OPW flange frame.
    - c4 is the distance from C to the foot of the tip origin on axis 6 (the paper's flange), the rest of
      the tool is T_flange_tip.

    Args:
        model: Pinocchio model, 6 revolute joints in one chain (joint ids 1..6).
        tip_id: id of the tip frame, attached after joint 6.

    Returns:
        The parameters; solve_opw with them is exact for this model's tip frame.

    Raises:
        ValueError: the arm is not of this family; the message is one line naming the failed condition.
    """
    _check_model(model, tip_id)
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(6))
    T_tip = pin.updateFramePlacement(model, data, tip_id).homogeneous.copy()
    P = [None] + [data.oMi[j].translation.copy() for j in range(1, 7)]  # points on the axes, base frame
    Z = [None] + [data.oMi[j].rotation @ joint_axis(model.joints[j], normalized=True) for j in range(1, 7)]  # unit axes
    if not (np.isfinite(T_tip).all() and np.isfinite(np.array(P[1:] + Z[1:])).all()):
        raise ValueError("the joint placements at u = 0 are not finite")
    pts = [*P[1:], T_tip[:3, 3]]
    size = sum(float(np.linalg.norm(b - a)) for a, b in zip(pts[:-1], pts[1:], strict=True))
    tol = LENGTH_TOL * max(size, np.finfo(float).tiny)

    def deg(a: float) -> str:
        return f"{np.degrees(a):.4g} deg"

    def mm(d: float) -> str:
        return f"{1e3 * d:.4g} mm"

    def perpendicular(i: int, j: int, extra: str = "") -> None:
        a = _line_angle(Z[i], Z[j])
        if np.pi / 2 - a > ANGLE_TOL:
            raise ValueError(f"joints {i} and {j} are not perpendicular (angle {deg(a)}){extra}")

    perpendicular(1, 2)
    a23 = _line_angle(Z[2], Z[3])
    if a23 > ANGLE_TOL:
        raise ValueError(f"joints 2 and 3 are not parallel (angle {deg(a23)})")
    a34 = _line_angle(Z[3], Z[4])
    ur = "; axes 2, 3 and 4 are parallel, as in a UR-type arm without a spherical wrist" if a34 <= ANGLE_TOL else ""
    perpendicular(3, 4, ur)
    perpendicular(4, 5)
    perpendicular(5, 6)
    k4, k5 = _closest_points(P[4], Z[4], P[5], Z[5])
    d45 = float(np.linalg.norm(k5 - k4))
    if d45 > tol:
        raise ValueError(f"axes of joints 4 and 5 do not intersect (distance {mm(d45)}): no spherical wrist")
    C = 0.5 * (k4 + k5)  # wrist centre
    d6 = float(np.linalg.norm(C - _foot(C, P[6], Z[6])))
    if d6 > tol:
        raise ValueError(f"axis of joint 6 misses the intersection of axes 4 and 5 by {mm(d6)}: no spherical wrist")

    # OPW base frame (see the docstring's conventions).
    e_base = np.eye(3)
    s1 = -1.0 if Z[1][2] < -ANGLE_TOL else 1.0
    z = s1 * Z[1]
    origin = _foot(np.zeros(3), P[1], z)
    f1, f2 = _closest_points(P[1], z, P[2], Z[2])
    n = np.cross(Z[2], z)
    n /= np.linalg.norm(n)
    # sign of x: towards axis 2 (a1 > 0), else towards C, else along the base axes
    for v, t in ((f2 - f1, tol), (C - origin, tol), (e_base[0], ANGLE_TOL), (e_base[1], ANGLE_TOL), (e_base[2], 0.0)):
        if abs(float(v @ n)) > t:
            x = n if float(v @ n) > 0 else -n
            break
    else:  # unreachable: a unit n has a non-zero component along some base axis
        x = n
    y = np.cross(z, x)
    Rb = np.column_stack([x, y, z])
    a1 = float((f2 - f1) @ x)
    c1 = float((f1 - origin) @ z)
    b = float((C - origin) @ y)
    signs = np.array([s1, np.sign(Z[2] @ y), np.sign(Z[3] @ y), 1.0, 1.0, 1.0])

    # Upper arm: from the foot of C on axis 2 to the foot of C on axis 3 (both in the arm plane y = b).
    F2, F3 = _foot(C, P[2], Z[2]), _foot(C, P[3], Z[3])
    d = Rb.T @ (F3 - F2)
    c2 = float(np.hypot(d[0], d[2]))
    if c2 <= tol:
        raise ValueError("axes of joints 2 and 3 coincide (no upper arm)")
    th2 = float(np.arctan2(d[0], d[2]))  # c2 (sin th2, 0, cos th2) = d

    # Forearm: C - F3 = Ry(th2 + th3) (a2, 0, c3), axis 4 along Ry(th2 + th3) e_z.
    e = Rb.T @ (C - F3)
    w = Rb.T @ Z[4]
    w = np.array([w[0], 0.0, w[2]]) / np.hypot(w[0], w[2])  # drop the (tolerated) component along axis 3
    if float(e @ w) < 0.0:
        w = -w
    signs[3] = np.sign(Rb.T @ Z[4] @ w)
    c3 = float(e @ w)
    a2 = float(e @ np.cross([0.0, 1.0, 0.0], w))  # Ry(alpha) e_x = e_y x Ry(alpha) e_z
    if np.hypot(a2, c3) <= tol:
        raise ValueError("the wrist centre lies on the axis of joint 3")
    alpha = float(np.arctan2(w[0], w[2]))  # th2 + th3
    th3 = alpha - th2

    # Wrist: axis 5 = R_0c Rz(th4) e_y, axis 6 = R_0c Rz(th4) Ry(th5) e_z with R_0c = Ry(alpha) at th1 = 0.
    R0c = _rot_y(alpha)
    v5 = R0c.T @ Rb.T @ Z[5]
    signs[4] = -1.0 if v5[1] < 0.0 else 1.0
    th4 = float(np.arctan2(-signs[4] * v5[0], signs[4] * v5[1]))
    v6 = _rot_z(th4).T @ R0c.T @ Rb.T @ Z[6]
    signs[5] = -1.0 if v6[2] < 0.0 else 1.0
    th5 = float(np.arctan2(signs[5] * v6[0], signs[5] * v6[2]))
    th0 = np.array([0.0, th2, th3, th4, th5, 0.0])  # OPW angles at u = 0
    offsets = _wrap(-signs * th0) + 0.0  # u = offsets + signs * th at u = 0 (+ 0.0: no -0.0)

    # Flange frame at u = 0 and the tool.
    R0e = Rb @ R0c @ _rot_z(th4) @ _rot_y(th5)
    c4 = float((T_tip[:3, 3] - C) @ R0e[:, 2])
    flange = C + c4 * R0e[:, 2]
    return OPWParameters(
        a1=a1,
        a2=a2,
        b=b,
        c1=c1,
        c2=c2,
        c3=c3,
        c4=c4,
        offsets=offsets,
        signs=signs,
        T_base_opw=_homogeneous(Rb, origin),
        T_flange_tip=_homogeneous(R0e.T @ T_tip[:3, :3], R0e.T @ (T_tip[:3, 3] - flange)),
    )


# -- inverse kinematics ---------------------------------------------------------------------------------


def solve_opw(params: OPWParameters, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 8 OPW inverse kinematics solutions of a batch of tip poses (no loop over the poses).

    Long on purpose: the closed form step for step as Brandstötter et al. write it; split, its equations would be
    scattered.

    Steps (the paper's inverse kinematics, in equivalent forms that stay accurate near singularities):

    1. Flange pose in the OPW base frame, ``T_e = T_base_opw^-1 T_tip T_flange_tip^-1``; wrist centre
       ``c = u_e - c4 R_0e e_z``.
    2. Shoulder: ``cx1 = +-sqrt(cx0^2 + cy0^2 - b^2)`` (the paper's n_x1 + a1) and
       ``th1 = atan2(cy0, cx0) - atan2(b, cx1)``, equal modulo 2 pi to the paper's th1_i and th1_ii.
    3. Elbow, triangle of sides c2, k and ``s1 = |(cx1 - a1, cz0 - c1)|``:
       ``cos(beta) = (s1^2 - c2^2 - k^2) / (2 c2 k)`` with ``beta = th3 + psi3`` (the paper's acos term of th3),
       ``sin(beta) = +-sqrt(((c2 + k)^2 - s1^2) (s1^2 - (c2 - k)^2)) / (2 c2 k)`` (factored: no cancellation),
       ``th2 = atan2(cx1 - a1, cz0 - c1) - atan2(k sin(beta), c2 + k cos(beta))`` (the paper's acos form
       of th2, written with atan2).
    4. Wrist, ``R_ce = Ry(th2 + th3)^T Rz(th1)^T R_0e = Rz(th4) Ry(th5) Rz(th6)`` (ZYZ Euler angles):
       ``th4 = atan2(+-r23, +-r13)``; then ``M = Rz(th4)^T R_ce = Ry(th5) Rz(th6)`` gives
       ``th5 = atan2(m13, m33)`` and ``th6 = atan2(m21, m22)``. Taking th6 from M, not from r31, r32 as in
       the paper, keeps th4 + th6 exact when sin(th5) ~ 0, where th4 alone is ill-defined.
    5. ``u = offsets + signs * th``, wrapped into (-pi, pi].

    Solution order: index ``4 * i_shoulder + 2 * i_elbow + i_wrist`` with
    i_shoulder = 0 for cx1 >= 0 (wrist centre in front of axis 1, on the side of axis 2's offset a1),
    1 for cx1 <= 0 (reaching over the back); i_elbow = 0 for sin(th3 + psi3) >= 0, 1 for <= 0 (for the front
    shoulder with the upper arm up, 0 is the elbow above the shoulder-wrist line); i_wrist = 0 for
    sin(th5) >= 0, 1 for sin(th5) <= 0 (th4 + pi, -th5, th6 + pi). All angles are the OPW ones (signs and
    offsets removed); at a singularity two solutions of a pair coincide (both valid).

    Args:
        params: from :func:`detect_opw` (or written by hand, with any c4).
        R: shape (N, 3, 3), tip rotations in the robot's base frame.
        p: shape (N, 3), tip positions in the robot's base frame [m].

    Returns:
        u: shape (N, 8, 6), URDF joint values [rad] in (-pi, pi]; NaN where the solution does not exist.
        valid: shape (N, 8) bool, False where the solution does not exist (wrist centre out of reach of the
            elbow, or closer than |b| to axis 1, or non-finite input). A target within a few eps (relative) of
            the reach boundary counts as on it.
    """
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    if R.ndim != 3 or R.shape[1:] != (3, 3) or p.shape != (R.shape[0], 3):
        raise ValueError(f"R must have shape (N, 3, 3) and p shape (N, 3); got {R.shape} and {p.shape}")
    a1, a2, b, c1, c2, c3, c4 = (params.a1, params.a2, params.b, params.c1, params.c2, params.c3, params.c4)
    Rb, tb = params.T_base_opw[:3, :3], params.T_base_opw[:3, 3]
    Rf, tf = params.T_flange_tip[:3, :3], params.T_flange_tip[:3, 3]

    # 1. flange pose in the OPW base frame and wrist centre, shape (N, 3)
    Re = Rb.T @ R @ Rf.T
    pe = (p - tb) @ Rb - Re @ tf
    c = pe - c4 * Re[:, :, 2]
    cx0, cy0, cz0 = c[:, 0], c[:, 1], c[:, 2]
    ok = np.isfinite(c).all(axis=1) & np.isfinite(Re).all(axis=(1, 2))

    with np.errstate(invalid="ignore"):
        # 2. shoulder, shape (N, 2): the radius^2 - b^2 rounding error is ~eps (radius^2 + b^2)
        r2 = cx0 * cx0 + cy0 * cy0
        m2 = r2 - b * b
        ok_s = ok & (m2 >= -8.0 * _EPS * (r2 + b * b))
        m = np.sqrt(np.maximum(m2, 0.0))
        cx1 = np.empty((len(m), 2))  # [m, -m] per pose (the assignments np.stack makes, without its overhead)
        cx1[:, 0], cx1[:, 1] = m, -m
        th1 = np.arctan2(cy0, cx0)[:, None] - np.arctan2(b, cx1)

        # 3. elbow, shape (N, 2, 2) [shoulder, elbow]
        k = np.hypot(a2, c3)
        psi3 = np.arctan2(a2, c3)
        x = cx1 - a1
        zz = (cz0 - c1)[:, None]
        s2 = x * x + zz * zz
        f_out = (c2 + k) ** 2 - s2  # >= 0: not beyond the stretched arm
        f_in = s2 - (c2 - k) ** 2  # >= 0: not inside the folded arm
        edge = 8.0 * _EPS * (c2 + k) ** 2
        ok_e = ok_s[:, None] & (f_out >= -edge) & (f_in >= -edge)
        cos_b = np.clip((s2 - c2 * c2 - k * k) / (2.0 * c2 * k), -1.0, 1.0)
        sin_b1 = np.sqrt(np.maximum(f_out, 0.0) * np.maximum(f_in, 0.0)) / (2.0 * c2 * k)
        sin_b = np.empty(sin_b1.shape + (2,))
        sin_b[..., 0], sin_b[..., 1] = sin_b1, -sin_b1
        cos_b = cos_b[:, :, None]  # broadcast over the elbow's two signs by the ufuncs
        beta = np.arctan2(sin_b, cos_b)
        th3 = beta - psi3
        th2 = np.arctan2(x, zz)[:, :, None] - np.arctan2(k * sin_b, c2 + k * cos_b)
        th1 = np.broadcast_to(th1[:, :, None], th2.shape)

        # 4. wrist: R_ce = Ry(th23)^T Rz(th1)^T R_0e, shape (N, 2, 2, 3, 3)
        c1_, s1_ = np.cos(th1), np.sin(th1)
        c23, s23 = np.cos(th2 + th3), np.sin(th2 + th3)
        E = Re[:, None, None]  # rows E[..., i, :] of R_0e
        A0 = c1_[..., None] * E[..., 0, :] + s1_[..., None] * E[..., 1, :]  # rows of Rz(th1)^T R_0e
        A1 = -s1_[..., None] * E[..., 0, :] + c1_[..., None] * E[..., 1, :]
        A2 = E[..., 2, :]
        Rce = np.stack([c23[..., None] * A0 - s23[..., None] * A2, A1, s23[..., None] * A0 + c23[..., None] * A2], -2)
        sigma = np.array([1.0, -1.0])  # wrist variants, shape (2,) -> (N, 2, 2, 2)
        th4 = np.arctan2(sigma * Rce[..., 1, 2, None], sigma * Rce[..., 0, 2, None])
        c4_, s4_ = np.cos(th4), np.sin(th4)
        row0 = c4_[..., None] * Rce[..., None, 0, :] + s4_[..., None] * Rce[..., None, 1, :]  # rows of M
        row1 = -s4_[..., None] * Rce[..., None, 0, :] + c4_[..., None] * Rce[..., None, 1, :]
        th5 = np.arctan2(row0[..., 2], Rce[..., None, 2, 2])
        th6 = np.arctan2(row1[..., 0], row1[..., 1])

    shape = th4.shape  # (N, 2, 2, 2)
    th = np.empty(shape + (6,))
    th[..., 0], th[..., 1], th[..., 2] = th1[..., None], th2[..., None], th3[..., None]
    th[..., 3], th[..., 4], th[..., 5] = th4, th5, th6
    u = _wrap(params.offsets + params.signs * th.reshape(-1, 8, 6))
    valid = np.broadcast_to(ok_e[:, :, None, None], shape).reshape(-1, 8).copy()
    u[~valid] = np.nan
    return u, valid
