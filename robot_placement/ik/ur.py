"""Closed-form inverse kinematics of the Universal Robots family (UR3/5/10/16, e-Series).

The family: six revolute joints, axes 2, 3 and 4 parallel, axis 1 perpendicular
to axis 2 and meeting it, axis 5 perpendicular to axis 4 and meeting it, axis 6
perpendicular to axis 5 and meeting it. In the standard Denavit-Hartenberg (DH)
convention of Universal Robots, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``
with

    ====  =========  ========  =====  ======
    i     alpha_i    a_i       d_i    theta_i
    ====  =========  ========  =====  ======
    1     +pi/2      0         d1     theta1
    2     0          a2        0      theta2
    3     0          a3        0      theta3
    4     +pi/2      0         d4     theta4
    5     -pi/2      0         d5     theta5
    6     0          0         d6     theta6
    ====  =========  ========  =====  ======

(UR5: d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465,
d6 = 0.0823 m). The solution follows K. P. Hawkins, "Analytic inverse
kinematics for the Universal Robots UR-5/UR-10 arms", Georgia Tech, 2013:
theta1 from the offset d4 of the wrist point along axis 2, theta5 and theta6
from the direction of axis 2 seen from the flange, theta2..theta4 from the
planar 3R chain of the parallel axes. It gives up to 8 solutions.

A URDF of the family may use any joint axes (x, y, z, reversed, unaligned), any
zero pose and any base and tip frames. :func:`detect_ur` recovers the DH
parameters from the joint axes and origins at u = 0 together with the map

    theta = offsets + signs * u                                     (1)

from URDF joint values ``u`` to DH angles ``theta``, and the two fixed
transforms, so that the tip pose in the robot's base frame is

    T_tip(u) = T_base_ur  T_1(theta_1) ... T_6(theta_6)  T_flange_tip.   (2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..kinematics import joint_axis, wrap_angles

# Structural conditions are exact for the family. A deviation eps (rad, or
# eps * arm size in m) moves the tip by about eps * size, so they are checked at
# the accuracy the IK solutions are verified at (1e-9 m / 1e-9 rad for a ~1 m arm).
STRUCTURE_TOL = 1e-9
# Slack on the arguments of acos/asin before a solution is declared missing: rounding
# puts |cos| a few 1e-16 above 1 on a workspace boundary; a solution clipped from
# 1 + 1e-10 misses the target by about 1e-10 * link length.
ARG_TOL = 1e-10
# |sin theta5| below which theta6 is taken as free (axis 6 parallel to axes 2-4). Fixing it
# there to another value than the true one turns the flange by about |sin theta5| * pi.
WRIST_TOL = 1e-12
_REVOLUTE_AXES = {"RX": 0, "RY": 1, "RZ": 2}


@dataclass(frozen=True)
class URParameters:
    """Kinematic parameters of a UR-family arm, in the DH convention of Universal Robots.

    Attributes:
        d1, a2, a3, d4, d5, d6: DH lengths [m] (table in the module docstring). The detected
            parameters follow UR's signs: d1, d4, d5, d6 >= 0 and a2, a3 < 0.
        offsets: DH angle at u = 0 per joint [rad], shape (6,): ``theta = offsets + signs * u``.
            ``offsets[0] = offsets[5] = 0`` for detected parameters (the base and flange frames
            absorb them).
        signs: +1.0 where the URDF joint axis points along the DH joint axis, -1.0 where it
            points against it, shape (6,).
        T_base_ur: pose of the canonical UR base frame (DH frame 0) in the robot's base frame,
            shape (4, 4) [m].
        T_flange_tip: pose of the robot's tip frame in the canonical flange frame (DH frame 6),
            shape (4, 4) [m].
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float
    offsets: np.ndarray
    signs: np.ndarray
    T_base_ur: np.ndarray
    T_flange_tip: np.ndarray


# -- detection -----------------------------------------------------------------


def _closest_on(pb: np.ndarray, wb: np.ndarray, pa: np.ndarray, wa: np.ndarray) -> np.ndarray:
    """The point of line b (point pb, unit direction wb) closest to the non-parallel line a.

    Minimizing ``|pb + t wb - pa - s wa|^2`` gives ``t = (c (d . wa) - d . wb) / (1 - c^2)``
    with ``d = pb - pa`` and ``c = wa . wb``.
    """
    d = pb - pa
    c = wa @ wb
    return pb + (c * (d @ wa) - d @ wb) / (1.0 - c * c) * wb


def _line_distance(pa, wa, pb, wb) -> float:
    """Distance [m] between two non-parallel lines."""
    n = np.cross(wa, wb)
    return abs((pb - pa) @ n) / np.linalg.norm(n)


def _perp(v: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Component of v perpendicular to the unit vector z."""
    return v - (v @ z) * z


def _frame(x: np.ndarray, z: np.ndarray, o: np.ndarray) -> np.ndarray:
    """Homogeneous transform (4, 4) with unit axes x, z (perpendicular) and origin o."""
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, o
    return T


def _angle_about(x_from: np.ndarray, x_to: np.ndarray, z: np.ndarray) -> float:
    """Angle [rad] that turns x_from into x_to about the unit axis z (both perpendicular to z)."""
    return float(np.arctan2(np.cross(x_from, x_to) @ z, x_from @ x_to))


def _sign_toward(d: float, tie: float, tol: float) -> float:
    """+1/-1 making ``sign * d >= 0``; when |d| <= tol, the sign of ``tie`` (+1 if zero)."""
    if abs(d) > tol:
        return 1.0 if d > 0 else -1.0
    return -1.0 if tie < 0 else 1.0


def detect_ur(model: pin.Model, tip_id: int) -> URParameters:
    """Recognize a UR-family arm and recover its DH parameters, eq. (1)-(2).

    Long on purpose: one test per geometric condition of the UR family (Hawkins 2013), each with its own reason for
    the note.

    From the joint axes ``w_i`` (unit, base frame) and points ``o_i`` on them at u = 0:

    * DH frame 0 has ``z0 = +-w1`` (sign such that d1 >= 0) and its origin at the foot
      of the robot's base origin on axis 1; frame 1's origin is where axes 1 and 2 meet.
    * ``z1 = z2 = z3 = +-w2`` (sign such that d4 >= 0), ``z4 = +-w5`` (d5 >= 0),
      ``z5 = +-w6`` (d6 >= 0); ``signs_i = w_i . z_{i-1}``.
    * ``x1 = z0 x z1`` and ``x4 = z3 x z4`` (alpha = +pi/2), ``x5 = z5 x z4`` (alpha = -pi/2);
      x2, x3 point from axis 3 to axis 2 and from axis 4 to axis 3 (a2, a3 < 0, UR's signs).
    * ``a2``, ``a3``: distances between axes 2-3 and 3-4; ``d4``: offset along z1 of the point
      where axes 4 and 5 meet; ``d5``: of the point where axes 5 and 6 meet, along z4;
      ``d6``: of the foot of the tip origin on axis 6, along z5 (the flange origin).
    * ``x0 = x1`` and ``x6 = x5`` at u = 0, so that ``offsets[0] = offsets[5] = 0``;
      ``offsets_i`` is the angle from x_{i-1} to x_i about z_{i-1} at u = 0.

    Args:
        model: Pinocchio model with 6 revolute joints in one chain (joint ids 1..6).
        tip_id: id of the tip frame, attached after joint 6.

    Returns:
        The parameters of eq. (1)-(2). The caller should verify them by forward kinematics.

    Raises:
        ValueError: the arm is not of the family; the message names the condition that fails.
    """
    if model.nq != 6 or model.nv != 6 or model.njoints != 7:
        raise ValueError(
            f"not a UR arm: {model.njoints - 1} joints (nq={model.nq}, nv={model.nv}); a UR arm has 6 revolute joints"
        )
    axes_local = []
    for j in range(1, 7):
        if model.parents[j] != j - 1:
            raise ValueError(f"not a UR arm: joint {j} ({model.names[j]}) does not follow joint {j - 1} in one chain")
        kind = model.joints[j].shortname().removeprefix("JointModel")
        axis = joint_axis(model.joints[j], normalized=True) if kind in (*_REVOLUTE_AXES, "RevoluteUnaligned") else None
        if axis is None:
            raise ValueError(
                f"not a UR arm: joint {j} ({model.names[j]}) is a {model.joints[j].shortname()}, not a revolute joint"
            )
        axes_local.append(axis)
    if not 0 <= tip_id < model.nframes or model.frames[tip_id].parentJoint != 6:
        raise ValueError("not a UR arm: the tip frame is not attached after joint 6")

    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(6))
    tip = pin.updateFramePlacement(model, data, tip_id)
    w = [data.oMi[j].rotation @ axes_local[j - 1] for j in range(1, 7)]
    o = [data.oMi[j].translation.copy() for j in range(1, 7)]
    p_tip, R_tip = tip.translation.copy(), tip.rotation.copy()
    pts = o + [p_tip]
    size = sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True))
    size = max(size, np.linalg.norm(o[0]))
    if size <= 0.0:
        raise ValueError("not a UR arm: all joint origins and the tip coincide")
    ang_tol, len_tol = STRUCTURE_TOL, STRUCTURE_TOL * size

    def check(ok: bool, what: str, value: float, unit: str) -> None:
        if not ok:
            tol = ang_tol if unit == "rad" else len_tol
            raise ValueError(f"not a UR arm: {what} {value:.3g} {unit} (tolerance {tol:.1g} {unit})")

    for j in (3, 4):
        angle = float(np.arcsin(min(1.0, np.linalg.norm(np.cross(w[1], w[j - 1])))))
        check(angle <= ang_tol, f"axes 2, 3 and 4 are not parallel: the angle between axes 2 and {j} is", angle, "rad")
    for a, b in ((1, 2), (4, 5), (5, 6)):
        dev = abs(float(np.arcsin(np.clip(w[a - 1] @ w[b - 1], -1.0, 1.0))))
        check(dev <= ang_tol, f"axis {b} is not perpendicular to axis {a}: their angle is off 90 deg by", dev, "rad")
        dist = _line_distance(o[a - 1], w[a - 1], o[b - 1], w[b - 1])
        check(dist <= len_tol, f"axes {a} and {b} do not meet: the distance between them is", dist, "m")

    # DH axes z_{i-1} of joint i; the lengths decide the signs of the axes (UR's d >= 0).
    p1 = _closest_on(o[0], w[0], o[1], w[1])  # shoulder: axes 1 and 2 meet
    o0 = o[0] + ((np.zeros(3) - o[0]) @ w[0]) * w[0]  # foot of the base origin on axis 1
    z0 = _sign_toward((p1 - o0) @ w[0], 1.0, len_tol) * w[0]
    v2 = _perp(o[2] - o[1], w[1])  # from axis 2 to axis 3, across
    v3 = _perp(o[3] - o[2], w[1])  # from axis 3 to axis 4
    a2, a3 = -float(np.linalg.norm(v2)), -float(np.linalg.norm(v3))
    check(-a2 > len_tol, "axes 2 and 3 coincide: the distance between them (|a2|) is", -a2, "m")
    check(-a3 > len_tol, "axes 3 and 4 coincide: the distance between them (|a3|) is", -a3, "m")
    p4 = _closest_on(o[4], w[4], o[3], w[3])  # wrist 1: axes 4 and 5 meet
    p5 = _closest_on(o[5], w[5], o[4], w[4])  # wrist 2: axes 5 and 6 meet
    p6 = o[5] + ((p_tip - o[5]) @ w[5]) * w[5]  # flange: foot of the tip origin on axis 6
    z1 = _sign_toward((p4 - p1) @ w[1], 1.0, len_tol) * w[1]
    z4 = _sign_toward((p5 - p4) @ w[4], 1.0, len_tol) * w[4]
    z5 = _sign_toward((p6 - p5) @ w[5], w[5] @ R_tip[:, 2], len_tol) * w[5]
    z = [z0, z1, z1, z1, z4, z5]
    signs = np.array([1.0 if w[i] @ z[i] > 0 else -1.0 for i in range(6)])

    x1 = np.cross(z0, z1)
    x2, x3 = v2 / a2, v3 / a3  # a2, a3 < 0: x2, x3 point back towards the shoulder
    x4 = np.cross(z1, z4)
    x5 = np.cross(z5, z4)
    x = [x1, x1, x2, x3, x4, x5, x5]  # x_0 ... x_6 at u = 0
    offsets = np.array([_angle_about(x[i], x[i + 1], z[i]) for i in range(6)])
    offsets[[0, 5]] = 0.0  # exact zeros rather than atan2(0, 1) rounding

    T_base_ur = _frame(x1, z0, o0)
    T_flange = _frame(x5, z5, p6)
    T_tip = np.eye(4)
    T_tip[:3, :3], T_tip[:3, 3] = R_tip, p_tip
    T_flange_tip = np.linalg.solve(T_flange, T_tip)
    T_flange_tip[3] = (0.0, 0.0, 0.0, 1.0)
    return URParameters(
        d1=float((p1 - o0) @ z0),
        a2=a2,
        a3=a3,
        d4=float((p4 - p1) @ z1),
        d5=float((p5 - p4) @ z4),
        d6=float((p6 - p5) @ z5),
        offsets=offsets,
        signs=signs,
        T_base_ur=T_base_ur,
        T_flange_tip=T_flange_tip,
    )


# -- solution --------------------------------------------------------------------


def _free_theta6(p5, R06, c1, s1, d1: float, d5: float, mid: float) -> np.ndarray:
    """theta6 [rad] at a wrist singularity, shape (N, 2), one per shoulder solution.

    With sin theta5 = 0, z4 may point anywhere in the arm plane and p4 = p5 - d5 z4 runs
    around a circle of radius d5 about p5. theta6 is chosen so that p4 lies as nearly as
    possible at distance ``mid = max(|a2|, |a3|)`` from the shoulder o1, the middle of
    the annulus the planar 2R reaches: with q the arm-plane part of p5 - o1 (length rho),
    ``|q - d5 z4|^2 = rho^2 + d5^2 - 2 rho d5 cos(psi)``, psi the angle from q to z4,
    and ``z4 = R06 (-s6, -c6, 0)`` gives ``theta6 = atan2(-x6 . z4, -y6 . z4)``.
    """
    z1 = np.stack([s1, -c1, np.zeros_like(c1)], axis=-1)  # (N, 2, 3)
    q = p5[:, None] - np.array([0.0, 0.0, d1])
    q = q - np.sum(q * z1, axis=-1, keepdims=True) * z1
    rho = np.linalg.norm(q, axis=-1)
    length = np.clip(mid, np.abs(rho - d5), rho + d5)
    cos_psi = np.clip(
        np.divide(rho**2 + d5**2 - length**2, 2.0 * rho * d5, out=np.ones_like(rho), where=rho > 0), -1, 1
    )
    q_hat = np.divide(q, rho[..., None], out=np.zeros_like(q), where=rho[..., None] > 0)
    z4 = cos_psi[..., None] * q_hat + np.sqrt(1.0 - cos_psi**2)[..., None] * np.cross(z1, q_hat)
    return np.arctan2(-np.einsum("nk,nak->na", R06[..., 0], z4), -np.einsum("nk,nak->na", R06[..., 1], z4))


def solve_ur(params: URParameters, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All closed-form IK solutions of a UR-family arm for a batch of tip poses (Hawkins 2013).

    Long on purpose: the closed form step for step as Hawkins (2013) writes it; split, its equations would be
    scattered.

    With the flange pose ``T06 = T_base_ur^-1 T_tip T_flange_tip^-1`` in DH frame 0 (axes
    x6, y6, z6, origin p6) and ``z1 = (s1, -c1, 0)`` the direction of axis 2:

    * shoulder: the wrist point ``p5 = p6 - d6 z6`` lies d4 off the plane of axis 1 and x1,
      ``p5 . z1 = d4``, so with ``p5_xy = r (cos phi, sin phi)``:
      ``theta1 = phi + asin(d4 / r)`` (s = 0) or ``phi + pi - asin(d4 / r)`` (s = 1);
    * wrist: z1 seen from the flange is ``R06^T z1 = (s5 c6, -s5 s6, c5)``, so
      ``theta5 = +-atan2(hypot(x6 . z1, y6 . z1), z6 . z1)`` (w = 0: sin theta5 >= 0; Hawkins'
      ``acos`` loses 1e-8 rad near |c5| = 1) and ``theta6 = atan2(-(y6 . z1) / s5, (x6 . z1) / s5)``.
      At s5 = 0 axis 6 is parallel to axes 2-4 and theta6 is free (a continuum of solutions):
      there theta6 is chosen to keep p4 inside the reach of the elbow (:func:`_free_theta6`);
    * elbow: the point ``p4 = p5 - d5 z4`` with ``z4 = R06 (-s6, -c6, 0)`` has coordinates
      ``(a2 c2 + a3 c23, a2 s2 + a3 s23, d4)`` in frame 1, so
      ``c3 = (|p4_xy|^2 - a2^2 - a3^2) / (2 a2 a3)``, ``theta3 = +-acos(c3)``
      (e = 0: sin theta3 >= 0), ``theta2 = atan2(p4_y, p4_x) - atan2(a3 s3, a2 + a3 c3)``;
      with ``x4 = R06 (c5 c6, -c5 s6, -s5)``, ``theta4 = atan2(x4 . y1, x4 . x1) - theta2 - theta3``.

    Solution k = 4 s + 2 w + e (s: shoulder, w: wrist, e: elbow, each 0 or 1 as above).
    In the DH frames, s = 0 puts the wrist point p5 on the +x1 side of the plane of
    axes 1 and 2 (``(p5 - o1) . x1 >= 0``), w = 0 has ``sin theta5 >= 0`` and e = 0 has
    ``sin theta3 >= 0``. Where a pair coincides (``r = |d4|``, ``|c5| = 1``, ``|c3| = 1``)
    both members are returned, equal.

    Args:
        params: from :func:`detect_ur`.
        R: tip rotations in the robot's base frame, shape (N, 3, 3).
        p: tip positions in the robot's base frame [m], shape (N, 3).

    Returns:
        u: URDF joint values [rad], shape (N, 8, 6), eq. (1) inverted, each wrapped into (-pi, pi];
        valid: shape (N, 8), False where the solution does not exist (its u is then meaningless).
    """
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    n = p.shape[0]
    d1, a2, a3, d4, d5, d6 = params.d1, params.a2, params.a3, params.d4, params.d5, params.d6

    # Flange in DH frame 0: T06 = T_base_ur^-1 [R p] T_flange_tip^-1.
    Tb, Tf = params.T_base_ur, params.T_flange_tip
    Rb_T = Tb[:3, :3].T
    Rf, pf = Tf[:3, :3], Tf[:3, 3]
    R06 = Rb_T @ R @ Rf.T  # (N, 3, 3)
    p06 = (p - Tb[:3, 3]) @ Rb_T.T - R06 @ pf  # (N, 3)
    x6, y6, z6 = R06[..., 0], R06[..., 1], R06[..., 2]

    # Shoulder, 2 solutions: r sin(theta1 - phi) = d4.
    p5 = p06 - d6 * z6
    r = np.hypot(p5[:, 0], p5[:, 1])
    phi = np.arctan2(p5[:, 1], p5[:, 0])
    # r = 0 with d4 = 0: wrist point on axis 1, any theta1 (phi = 0 is kept)
    ratio = np.divide(d4, r, out=np.full(n, 0.0 if d4 == 0.0 else np.inf), where=r > 0)
    ok_s = np.abs(ratio) <= 1.0 + ARG_TOL
    asin = np.arcsin(np.minimum(np.maximum(ratio, -1.0), 1.0))  # np.clip's values, without its overhead
    t1 = np.empty((n, 2))  # (N, 2); here and below np.empty and assignments place what np.stack would
    t1[:, 0], t1[:, 1] = phi + asin, phi + np.pi - asin
    c1, s1 = np.cos(t1), np.sin(t1)

    # Wrist, 2 solutions per shoulder: R06^T z1 = (s5 c6, -s5 s6, c5). |s5| comes from the first
    # two components, not from acos(c5): that is off by sqrt(eps) ~ 1e-8 rad near |c5| = 1, and
    # theta6, undetermined there, would turn the flange by as much.
    def dot_z1(v):  # v . z1 for v (N, 3) -> (N, 2)
        return v[:, None, 0] * s1 - v[:, None, 1] * c1

    vx, vy = dot_z1(x6), dot_z1(y6)
    s5_abs = np.hypot(vx, vy)
    t5_abs = np.arctan2(s5_abs, dot_z1(z6))
    t5 = np.empty(t5_abs.shape + (2,))  # (N, 2, 2)
    t5[..., 0], t5[..., 1] = t5_abs, -t5_abs
    sgn = np.array([1.0, -1.0])  # sign of s5 in wrist solutions 0 and 1
    t6 = np.arctan2(-sgn * vy[..., None], sgn * vx[..., None])  # division by s5 replaced by its sign
    free = (s5_abs <= WRIST_TOL)[..., None]  # broadcast over t6's last axis by np.where
    if free.any() and d5 != 0.0:
        t6 = np.where(free, _free_theta6(p5, R06, c1, s1, d1, d5, max(abs(a2), abs(a3)))[..., None], t6)
    c5, s5, c6, s6 = np.cos(t5), np.sin(t5), np.cos(t6), np.sin(t6)

    # Elbow, 2 solutions per (shoulder, wrist): planar 2R to p4 in frame 1.
    def world(cx, cy, cz):  # R06 @ (cx, cy, cz), coefficients (N, 2, 2) -> (N, 2, 2, 3)
        c = np.empty(cx.shape + (3,))
        c[..., 0], c[..., 1], c[..., 2] = cx, cy, cz
        return np.einsum("nij,nabj->nabi", R06, c)

    z4 = world(-s6, -c6, np.zeros_like(c5))
    x4 = world(c5 * c6, -c5 * s6, -s5)
    p4 = p5[:, None, None] - d5 * z4  # (N, 2, 2, 3)
    c1b, s1b = c1[..., None], s1[..., None]
    px = c1b * p4[..., 0] + s1b * p4[..., 1]  # x1 = (c1, s1, 0), y1 = (0, 0, 1) in frame 0
    py = p4[..., 2] - d1
    c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
    ok_e = np.abs(c3) <= 1.0 + ARG_TOL
    t3_abs = np.arccos(np.minimum(np.maximum(c3, -1.0), 1.0))
    t3 = np.empty(t3_abs.shape + (2,))  # (N, 2, 2, 2)
    t3[..., 0], t3[..., 1] = t3_abs, -t3_abs
    t2 = np.arctan2(py, px)[..., None] - np.arctan2(a3 * np.sin(t3), a2 + a3 * np.cos(t3))
    t234 = np.arctan2(x4[..., 2], c1b * x4[..., 0] + s1b * x4[..., 1])
    t4 = t234[..., None] - t2 - t3

    shape = (n, 2, 2, 2)
    theta = np.empty(shape + (6,))
    theta[..., 0], theta[..., 1], theta[..., 2] = t1[:, :, None, None], t2, t3
    theta[..., 3], theta[..., 4], theta[..., 5] = t4, t5[..., None], t6[..., None]
    u = wrap_angles((theta - params.offsets) * params.signs)  # eq. (1): signs are +-1
    valid = ok_s[:, None, None, None] & np.broadcast_to(ok_e[..., None], shape)
    return u.reshape(n, 8, 6), valid.reshape(n, 8)
