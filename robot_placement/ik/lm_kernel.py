"""Compiled Levenberg-Marquardt runs of the damped IK (numba): many (target, seed) pairs per call.

The arithmetic is that of :func:`robot_placement.ik.damped.solve_ik` (which runs on Pinocchio, one
target per call): forward kinematics ``oMj = oMj-1 P_j exp(a_j u_j)`` of the robot's serial chain
(:class:`robot_placement.kinematics.Chain`), the tip-frame residual ``r = log6(M(u)^-1 T*)`` with
``dr/du = -Jlog6(T*^-1 M(u)) J_local(u)`` (Pinocchio's ``log3``, ``log6`` and ``Jlog6`` formulas, their
series near 0 and the axis from the diagonal near pi), or ``r = (p* - p(u))_xy`` for a planar task; then
steps ``du = -(J^T J + (lambda (1 + |r|^2) + 1e-14) I)^-1 J^T r``, projected onto the URDF limits for a
redundant arm, with the same accept / reject / stall rules. The damped system is solved by Cholesky
(it is symmetric positive definite), Pinocchio's path by LAPACK's LU: the two agree to rounding, not
bit for bit, and the tests compare them run by run.

Compiled on first use and cached on disk (numba's ``cache=True``); ``import robot_placement`` does not
import numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lm_rules import (
    COST_DONE,
    LAMBDA_DOWN,
    LAMBDA_MAX,
    LAMBDA_MIN,
    LAMBDA_UP,
    MU_FLOOR,
    POSITION_TOL,
    ROTATION_TOL,
    STALL_FLOOR,
    STALL_FRACTION,
)

_EPS = float(np.finfo(float).eps)
_PREC2 = _EPS ** (1.0 / 3.0)  # Pinocchio's TaylorSeriesExpansion<double>::precision<2>()
_PREC3 = _EPS ** (1.0 / 4.0)  # precision<3>()


@njit(cache=True, error_model="numpy")
def _log3(R, w):
    """``log3(R)`` into w (3,), as Pinocchio's ``log3``; returns theta [rad]."""
    # re-orthonormalized: columns 0, 1 normalized, 2 and 0 rebuilt by cross products
    n0 = math.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0] + R[2, 0] * R[2, 0])
    n1 = math.sqrt(R[0, 1] * R[0, 1] + R[1, 1] * R[1, 1] + R[2, 1] * R[2, 1])
    a0, a1, a2 = R[0, 0] / n0, R[1, 0] / n0, R[2, 0] / n0
    b0, b1, b2 = R[0, 1] / n1, R[1, 1] / n1, R[2, 1] / n1
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    a0, a1, a2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0
    # Rn = [a b c] (columns)
    tr = a0 + (b1 + c2)
    cos = (tr - 1.0) / 2.0
    if cos < -1.0 + _PREC2:
        return _log3_near_pi(a0, a1, a2, b0, b1, b2, c0, c1, c2, tr, w)
    if tr > 3.0 - _PREC2:
        theta = math.sqrt(2.0 * (1.0 - cos) + _EPS * _EPS)
    else:
        theta = math.acos(cos)
    s0, s1, s2 = 0.5 * (b2 - c1), 0.5 * (c0 - a2), 0.5 * (a1 - b0)  # unskew(Rn)
    if theta >= _PREC2:
        t = theta / math.sin(theta)
    else:
        q = s0 * s0 + s1 * s1 + s2 * s2
        t = 1.0 + q / 6.0 + q * q * 3.0 / 40.0
    w[0], w[1], w[2] = t * s0, t * s1, t * s2
    return theta


@njit(cache=True, error_model="numpy")
def _log3_near_pi(a0, a1, a2, b0, b1, b2, c0, c1, c2, tr, w):
    """Within 3.5e-3 rad of pi: the axis from the largest of ``2 R_ii - tr R + 1`` (Pinocchio's rule)."""
    M = np.empty((3, 3))
    M[0, 0], M[1, 0], M[2, 0] = a0, a1, a2
    M[0, 1], M[1, 1], M[2, 1] = b0, b1, b2
    M[0, 2], M[1, 2], M[2, 2] = c0, c1, c2
    v0, v1, v2 = 2.0 * a0 - tr + 1.0, 2.0 * b1 - tr + 1.0, 2.0 * c2 - tr + 1.0
    if v0 >= v1:
        i0 = 0 if v0 >= v2 else 2
    else:
        i0 = 1 if v1 >= v2 else 2
    val = (v0, v1, v2)[i0]
    i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
    s = math.sqrt(val + _EPS + _EPS * _EPS)
    if M[i2, i1] < M[i1, i2]:
        s = -s
    inv = 1.0 / (2.0 * s)
    ax = np.empty(3)
    ax[i0] = s / 2.0
    ax[i1] = inv * (M[i1, i0] + M[i0, i1])
    ax[i2] = inv * (M[i2, i0] + M[i0, i2])
    ww = inv * (M[i2, i1] - M[i1, i2])
    norm = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
    theta = 2.0 * math.atan2(norm, ww)
    for k in range(3):
        w[k] = theta * ax[k] / norm
    return theta


@njit(cache=True, error_model="numpy")
def _frames(PR, Pp, axes, aligned, revolute, ntip, FR, Fp, u, Og, Z, Rt, pt):
    """Joint origins Og, axes Z (ntip, 3) and the tip pose Rt (3, 3), pt (3,) of configuration u.

    Long on purpose: compiled, written out joint by joint in Pinocchio's and Eigen's order (the same bits).

    The running rotation and origin are kept in scalars (registers), not arrays.

    Args:
        aligned: per joint, k when its axis is +-e_k (then a turn mixes two columns), else -1.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    p0 = p1 = p2 = 0.0
    for j in range(ntip):
        # the placement (its translation with the parent's rotation), then the joint's motion
        t0, t1, t2 = Pp[j, 0], Pp[j, 1], Pp[j, 2]
        p0 += r00 * t0 + r01 * t1 + r02 * t2
        p1 += r10 * t0 + r11 * t1 + r12 * t2
        p2 += r20 * t0 + r21 * t1 + r22 * t2
        P = PR[j]
        n00 = r00 * P[0, 0] + r01 * P[1, 0] + r02 * P[2, 0]
        n01 = r00 * P[0, 1] + r01 * P[1, 1] + r02 * P[2, 1]
        n02 = r00 * P[0, 2] + r01 * P[1, 2] + r02 * P[2, 2]
        n10 = r10 * P[0, 0] + r11 * P[1, 0] + r12 * P[2, 0]
        n11 = r10 * P[0, 1] + r11 * P[1, 1] + r12 * P[2, 1]
        n12 = r10 * P[0, 2] + r11 * P[1, 2] + r12 * P[2, 2]
        n20 = r20 * P[0, 0] + r21 * P[1, 0] + r22 * P[2, 0]
        n21 = r20 * P[0, 1] + r21 * P[1, 1] + r22 * P[2, 1]
        n22 = r20 * P[0, 2] + r21 * P[1, 2] + r22 * P[2, 2]
        x, y, z = axes[j, 0], axes[j, 1], axes[j, 2]
        z0 = n00 * x + n01 * y + n02 * z
        z1 = n10 * x + n11 * y + n12 * z
        z2 = n20 * x + n21 * y + n22 * z
        Z[j, 0], Z[j, 1], Z[j, 2] = z0, z1, z2
        k = aligned[j]
        if not revolute[j]:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
            p0 += z0 * u[j]
            p1 += z1 * u[j]
            p2 += z2 * u[j]
        elif k >= 0:
            # about +-e_k by u: columns k+1, k+2 (mod 3) turn by the signed angle, column k stays
            t = u[j] * (x + y + z)
            c, s = math.cos(t), math.sin(t)
            if k == 2:
                r00, r01, r02 = c * n00 + s * n01, c * n01 - s * n00, n02
                r10, r11, r12 = c * n10 + s * n11, c * n11 - s * n10, n12
                r20, r21, r22 = c * n20 + s * n21, c * n21 - s * n20, n22
            elif k == 0:
                r00, r01, r02 = n00, c * n01 + s * n02, c * n02 - s * n01
                r10, r11, r12 = n10, c * n11 + s * n12, c * n12 - s * n11
                r20, r21, r22 = n20, c * n21 + s * n22, c * n22 - s * n21
            else:
                r00, r01, r02 = c * n00 - s * n02, n01, c * n02 + s * n00
                r10, r11, r12 = c * n10 - s * n12, n11, c * n12 + s * n10
                r20, r21, r22 = c * n20 - s * n22, n21, c * n22 + s * n20
        else:
            # R Rot(a, u) = R + sin(u) R [a]x + (1 - cos(u)) R [a]x^2, row by row
            s, c1 = math.sin(u[j]), 1.0 - math.cos(u[j])
            k0, k1, k2 = n01 * z - n02 * y, n02 * x - n00 * z, n00 * y - n01 * x
            r00 = n00 + s * k0 + c1 * (k1 * z - k2 * y)
            r01 = n01 + s * k1 + c1 * (k2 * x - k0 * z)
            r02 = n02 + s * k2 + c1 * (k0 * y - k1 * x)
            k0, k1, k2 = n11 * z - n12 * y, n12 * x - n10 * z, n10 * y - n11 * x
            r10 = n10 + s * k0 + c1 * (k1 * z - k2 * y)
            r11 = n11 + s * k1 + c1 * (k2 * x - k0 * z)
            r12 = n12 + s * k2 + c1 * (k0 * y - k1 * x)
            k0, k1, k2 = n21 * z - n22 * y, n22 * x - n20 * z, n20 * y - n21 * x
            r20 = n20 + s * k0 + c1 * (k1 * z - k2 * y)
            r21 = n21 + s * k1 + c1 * (k2 * x - k0 * z)
            r22 = n22 + s * k2 + c1 * (k0 * y - k1 * x)
        Og[j, 0], Og[j, 1], Og[j, 2] = p0, p1, p2
    f0, f1, f2 = Fp[0], Fp[1], Fp[2]
    pt[0] = p0 + r00 * f0 + r01 * f1 + r02 * f2
    pt[1] = p1 + r10 * f0 + r11 * f1 + r12 * f2
    pt[2] = p2 + r20 * f0 + r21 * f1 + r22 * f2
    for k in range(3):
        a, b, c = FR[0, k], FR[1, k], FR[2, k]
        Rt[0, k] = r00 * a + r01 * b + r02 * c
        Rt[1, k] = r10 * a + r11 * b + r12 * c
        Rt[2, k] = r20 * a + r21 * b + r22 * c


@njit(cache=True, error_model="numpy")
def _residual(planar, Rt, pt, TR, Tp, r, Re, pe, w):
    """r = log6(M^-1 T*) (6,) or (p* - p)_xy (2,); returns theta of ``M^-1 T*`` (0 planar) and fills Re, pe, w."""
    if planar:
        r[0], r[1] = Tp[0] - pt[0], Tp[1] - pt[1]
        return 0.0
    d0, d1, d2 = Tp[0] - pt[0], Tp[1] - pt[1], Tp[2] - pt[2]
    for i in range(3):
        pe[i] = Rt[0, i] * d0 + Rt[1, i] * d1 + Rt[2, i] * d2
        for k in range(3):
            Re[i, k] = Rt[0, i] * TR[0, k] + Rt[1, i] * TR[1, k] + Rt[2, i] * TR[2, k]
    theta = _log3(Re, w)
    s0, s1, s2 = 0.5 * (Re[2, 1] - Re[1, 2]), 0.5 * (Re[0, 2] - Re[2, 0]), 0.5 * (Re[1, 0] - Re[0, 1])
    t2 = s0 * s0 + s1 * s1 + s2 * s2
    if Re[0, 0] + Re[1, 1] + Re[2, 2] >= 3.0 - _PREC2:
        alpha = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
        beta = 1.0 / 12.0 + t2 / 720.0
    else:
        st, ct = math.sin(theta), math.cos(theta)
        alpha = theta * st / (2.0 * (1.0 - ct))
        beta = 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct))
    wp = w[0] * pe[0] + w[1] * pe[1] + w[2] * pe[2]
    cx = (w[1] * pe[2] - w[2] * pe[1], w[2] * pe[0] - w[0] * pe[2], w[0] * pe[1] - w[1] * pe[0])
    for i in range(3):
        r[i] = (alpha * pe[i] - 0.5 * cx[i]) + beta * wp * w[i]
        r[3 + i] = w[i]
    return theta


@njit(cache=True, error_model="numpy")
def _jacobian(planar, revolute, ntip, Og, Z, Rt, pt, Re, pe, w, theta, J):
    """dr/du of :func:`_residual` into J (m, nv): ``-J_xy`` (planar) or ``-Jlog6(err^-1) J_local``.

    Long on purpose: compiled, written out joint by joint in Pinocchio's and Eigen's order (the same bits).
    """
    J[:, :] = 0.0
    if planar:  # -J_xy of the base-aligned Jacobian: z x (p_tip - o_j), or z
        for j in range(ntip):
            if revolute[j]:
                J[0, j] = -(Z[j, 1] * (pt[2] - Og[j, 2]) - Z[j, 2] * (pt[1] - Og[j, 1]))
                J[1, j] = -(Z[j, 2] * (pt[0] - Og[j, 0]) - Z[j, 0] * (pt[2] - Og[j, 2]))
            else:
                J[0, j], J[1, j] = -Z[j, 0], -Z[j, 1]
        return
    # Jlog6 at err^-1 = (Re^T, -Re^T pe), whose log3 is -w (same angle): [[A, B], [0, A]], B = C A
    v0, v1, v2 = -w[0], -w[1], -w[2]
    q0 = -(Re[0, 0] * pe[0] + Re[1, 0] * pe[1] + Re[2, 0] * pe[2])
    q1 = -(Re[0, 1] * pe[0] + Re[1, 1] * pe[1] + Re[2, 1] * pe[2])
    q2 = -(Re[0, 2] * pe[0] + Re[1, 2] * pe[1] + Re[2, 2] * pe[2])
    st, ct = math.sin(theta), math.cos(theta)
    t2 = theta * theta
    if theta < _PREC3:
        alpha = 1.0 / 12.0 + t2 / 720.0
        diag = 0.5 * (2.0 - t2 / 6.0)
        beta = 1.0 / 12.0 + t2 / 720.0
        beta_dot = 1.0 / 360.0
    else:
        st_1mct = st / (1.0 - ct)
        alpha = 1.0 / t2 - st_1mct / (2.0 * theta)
        diag = 0.5 * (theta * st_1mct)
        tinv = 1.0 / theta
        t2inv = tinv * tinv
        inv_2_2ct = 1.0 / (2.0 * (1.0 - ct))
        beta = t2inv - st * tinv * inv_2_2ct
        beta_dot = -2.0 * t2inv * t2inv + (1.0 + st * tinv) * t2inv * inv_2_2ct
    # A = Jlog3 = alpha v v^T + diag I + [v]x / 2
    a00, a11, a22 = alpha * v0 * v0 + diag, alpha * v1 * v1 + diag, alpha * v2 * v2 + diag
    a01, a10 = alpha * v0 * v1 - 0.5 * v2, alpha * v1 * v0 + 0.5 * v2
    a02, a20 = alpha * v0 * v2 + 0.5 * v1, alpha * v2 * v0 - 0.5 * v1
    a12, a21 = alpha * v1 * v2 - 0.5 * v0, alpha * v2 * v1 + 0.5 * v0
    # C = c3 v^T + beta v q^T + (v . q) beta I + [q]x / 2
    wq = v0 * q0 + v1 * q1 + v2 * q2
    e = t2 * beta_dot + 2.0 * beta
    c30, c31, c32 = beta_dot * wq * v0 - e * q0, beta_dot * wq * v1 - e * q1, beta_dot * wq * v2 - e * q2
    c00 = c30 * v0 + beta * v0 * q0 + wq * beta
    c11 = c31 * v1 + beta * v1 * q1 + wq * beta
    c22 = c32 * v2 + beta * v2 * q2 + wq * beta
    c01, c10 = c30 * v1 + beta * v0 * q1 - 0.5 * q2, c31 * v0 + beta * v1 * q0 + 0.5 * q2
    c02, c20 = c30 * v2 + beta * v0 * q2 + 0.5 * q1, c32 * v0 + beta * v2 * q0 - 0.5 * q1
    c12, c21 = c31 * v2 + beta * v1 * q2 - 0.5 * q0, c32 * v1 + beta * v2 * q1 + 0.5 * q0
    b00 = c00 * a00 + c01 * a10 + c02 * a20
    b01 = c00 * a01 + c01 * a11 + c02 * a21
    b02 = c00 * a02 + c01 * a12 + c02 * a22
    b10 = c10 * a00 + c11 * a10 + c12 * a20
    b11 = c10 * a01 + c11 * a11 + c12 * a21
    b12 = c10 * a02 + c11 * a12 + c12 * a22
    b20 = c20 * a00 + c21 * a10 + c22 * a20
    b21 = c20 * a01 + c21 * a11 + c22 * a21
    b22 = c20 * a02 + c21 * a12 + c22 * a22
    for j in range(ntip):
        z0, z1, z2 = Z[j, 0], Z[j, 1], Z[j, 2]
        if revolute[j]:  # world columns z x (p_tip - o_j), z
            d0, d1, d2 = pt[0] - Og[j, 0], pt[1] - Og[j, 1], pt[2] - Og[j, 2]
            l0, l1, l2 = z1 * d2 - z2 * d1, z2 * d0 - z0 * d2, z0 * d1 - z1 * d0
            g0, g1, g2 = z0, z1, z2
        else:
            l0, l1, l2 = z0, z1, z2
            g0 = g1 = g2 = 0.0
        # in the tip frame (LOCAL): Rt^T l, Rt^T g
        x0 = Rt[0, 0] * l0 + Rt[1, 0] * l1 + Rt[2, 0] * l2
        x1 = Rt[0, 1] * l0 + Rt[1, 1] * l1 + Rt[2, 1] * l2
        x2 = Rt[0, 2] * l0 + Rt[1, 2] * l1 + Rt[2, 2] * l2
        y0 = Rt[0, 0] * g0 + Rt[1, 0] * g1 + Rt[2, 0] * g2
        y1 = Rt[0, 1] * g0 + Rt[1, 1] * g1 + Rt[2, 1] * g2
        y2 = Rt[0, 2] * g0 + Rt[1, 2] * g1 + Rt[2, 2] * g2
        J[0, j] = -(a00 * x0 + a01 * x1 + a02 * x2 + b00 * y0 + b01 * y1 + b02 * y2)
        J[1, j] = -(a10 * x0 + a11 * x1 + a12 * x2 + b10 * y0 + b11 * y1 + b12 * y2)
        J[2, j] = -(a20 * x0 + a21 * x1 + a22 * x2 + b20 * y0 + b21 * y1 + b22 * y2)
        J[3, j] = -(a00 * y0 + a01 * y1 + a02 * y2)
        J[4, j] = -(a10 * y0 + a11 * y1 + a12 * y2)
        J[5, j] = -(a20 * y0 + a21 * y1 + a22 * y2)


@njit(cache=True, error_model="numpy")
def _normal(J, r, g, H):
    """g = J^T r, H = J^T J."""
    m, nv = J.shape
    if m == 6:  # written out: the loop over six rows costs more than the products
        r0, r1, r2, r3, r4, r5 = r[0], r[1], r[2], r[3], r[4], r[5]
        for a in range(nv):
            x0, x1, x2, x3, x4, x5 = J[0, a], J[1, a], J[2, a], J[3, a], J[4, a], J[5, a]
            g[a] = x0 * r0 + x1 * r1 + x2 * r2 + x3 * r3 + x4 * r4 + x5 * r5
            for b in range(a, nv):
                h = x0 * J[0, b] + x1 * J[1, b] + x2 * J[2, b] + x3 * J[3, b] + x4 * J[4, b] + x5 * J[5, b]
                H[a, b] = h
                H[b, a] = h
        return
    for a in range(nv):
        s = 0.0
        for i in range(m):
            s += J[i, a] * r[i]
        g[a] = s
        for b in range(a, nv):
            s = 0.0
            for i in range(m):
                s += J[i, a] * J[i, b]
            H[a, b] = s
            H[b, a] = s


@njit(cache=True, error_model="numpy")
def _damped_step(H, g, mu, L, D, step):
    """step = -(H + mu I)^-1 g by an L D L^T factorization (no square roots); False unless positive definite.

    ``L`` holds the unit lower factor below its diagonal and, above it, ``E = L D`` transposed (the
    products each column reuses).
    """
    nv = len(g)
    for j in range(nv):
        d = H[j, j] + mu
        for k in range(j):
            d -= L[j, k] * L[k, j]
        if not d > 0.0:
            return False
        inv = 1.0 / d
        D[j] = inv
        for i in range(j + 1, nv):
            t = H[i, j]
            for k in range(j):
                t -= L[i, k] * L[k, j]
            L[j, i] = t  # E[i, j] = L[i, j] d
            L[i, j] = t * inv
    for i in range(nv):  # L y = -g
        t = -g[i]
        for k in range(i):
            t -= L[i, k] * step[k]
        step[i] = t
    for i in range(nv - 1, -1, -1):  # D L^T x = y (D holds 1 / d)
        t = step[i] * D[i]
        for k in range(i + 1, nv):
            t -= L[k, i] * step[k]
        step[i] = t
    return True


@njit(cache=True, error_model="numpy")
def lm_runs(
    PR, Pp, axes, aligned, revolute, ntip, FR, Fp, lo, hi, bounded, planar, TR, Tp, U0, max_iterations, damping
):
    """LM runs from seeds U0 (n, nv) [rad] to targets (TR (n, 3, 3), Tp (n, 3) [m]) in the base frame.

    Long on purpose: a compiled (numba) loop; its stages are fused so that no array is allocated per iteration.

    Args:
        PR, Pp: joint placements (rotations (nv, 3, 3), translations (nv, 3) [m]); axes (nv, 3); aligned
            (nv,): k where an axis is +-e_k, else -1; revolute (nv,) bool; ntip: joints that move the tip;
            FR, Fp: the tip frame in its joint's frame.
        lo, hi: URDF limits [rad or m] (nv,), applied to the iterates when ``bounded`` (redundant arms).
        planar: position-only residual in the base xy plane.

    Returns:
        U (n, nv) last accepted iterates [rad], converged (n,) (1e-9 m and 1e-9 rad), position errors [m],
        rotation errors [rad], iterations (n,).
    """
    n, nv = U0.shape
    m = 2 if planar else 6
    U = np.empty((n, nv))
    conv = np.zeros(n, dtype=np.bool_)
    dp_out = np.empty(n)
    dR_out = np.empty(n)
    iters = np.zeros(n, dtype=np.int64)
    # kinematics of the latest point evaluated; of the accepted point only u, tip position and angle are kept
    Og, Z, Rt, Re = np.empty((nv, 3)), np.empty((nv, 3)), np.empty((3, 3)), np.empty((3, 3))
    pt, pe, w, pta = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    r, ua, ub = np.empty(m), np.empty(nv), np.empty(nv)
    J = np.empty((m, nv))
    g = np.empty(nv)
    H = np.empty((nv, nv))
    L = np.empty((nv, nv))
    D = np.empty(nv)
    step = np.empty(nv)
    for k in range(n):
        TRk, Tpk = TR[k], Tp[k]
        for j in range(nv):
            x = U0[k, j]
            ua[j] = min(max(x, lo[j]), hi[j]) if bounded else x
        _frames(PR, Pp, axes, aligned, revolute, ntip, FR, Fp, ua, Og, Z, Rt, pt)
        theta = _residual(planar, Rt, pt, TRk, Tpk, r, Re, pe, w)
        _jacobian(planar, revolute, ntip, Og, Z, Rt, pt, Re, pe, w, theta, J)
        _normal(J, r, g, H)
        pta[:] = pt
        # the rotation error |log3(M^-1 T*)|: the norm of w, accurate for small angles (theta is not)
        dR = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        cost = 0.0
        for i in range(m):
            cost += r[i] * r[i]
        lam = damping
        it = 0
        while it < max_iterations and cost >= COST_DONE:
            it += 1
            cost_b = np.inf
            theta_b = theta
            if _damped_step(H, g, lam * (1.0 + cost) + MU_FLOOR, L, D, step):
                for j in range(nv):
                    x = ua[j] + step[j]
                    ub[j] = min(max(x, lo[j]), hi[j]) if bounded else x
                _frames(PR, Pp, axes, aligned, revolute, ntip, FR, Fp, ub, Og, Z, Rt, pt)
                theta_b = _residual(planar, Rt, pt, TRk, Tpk, r, Re, pe, w)
                cost_b = 0.0
                for i in range(m):
                    cost_b += r[i] * r[i]
            if cost_b < cost:
                # quadratic convergence near a solution never decreases the cost this little
                stalled = cost - cost_b < STALL_FRACTION * cost and cost_b > STALL_FLOOR
                cost, theta = cost_b, theta_b
                ua[:] = ub
                pta[:] = pt
                dR = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
                _jacobian(planar, revolute, ntip, Og, Z, Rt, pt, Re, pe, w, theta, J)
                _normal(J, r, g, H)
                lam = max(lam / LAMBDA_DOWN, LAMBDA_MIN)
                if stalled:  # a non-zero local minimum of |r|: the pose is out of reach from here
                    break
            else:
                lam *= LAMBDA_UP
                if lam > LAMBDA_MAX:
                    break
        e0, e1, e2 = Tpk[0] - pta[0], Tpk[1] - pta[1], Tpk[2] - pta[2]
        if planar:
            dp, dR = math.sqrt(e0 * e0 + e1 * e1), 0.0
        else:
            dp = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        U[k] = ua
        conv[k] = dp <= POSITION_TOL and dR <= ROTATION_TOL
        dp_out[k], dR_out[k], iters[k] = dp, dR, it
    return U, conv, dp_out, dR_out, iters


@njit(cache=True, error_model="numpy")
def residuals(PR, Pp, axes, aligned, revolute, ntip, FR, Fp, planar, TR, Tp, U):
    """r (n, m) and dr/du (n, m, nv) of configurations U (n, nv) at targets (TR, Tp): the LM's own residual."""
    n, nv = U.shape
    m = 2 if planar else 6
    r = np.empty((n, m))
    J = np.empty((n, m, nv))
    Og, Z = np.empty((nv, 3)), np.empty((nv, 3))
    Rt, pt, Re, pe, w = np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(3), np.empty(3)
    for k in range(n):
        _frames(PR, Pp, axes, aligned, revolute, ntip, FR, Fp, U[k], Og, Z, Rt, pt)
        theta = _residual(planar, Rt, pt, TR[k], Tp[k], r[k], Re, pe, w)
        _jacobian(planar, revolute, ntip, Og, Z, Rt, pt, Re, pe, w, theta, J[k])
    return r, J


@njit(cache=True, error_model="numpy")
def log6_and_jlog6(R, p):
    """``log6`` (n, 6) and ``Jlog6`` (n, 6, 6) of poses (R (n, 3, 3), p (n, 3)), with the LM's formulas."""
    n = len(p)
    out = np.empty((n, 6))
    Jout = np.empty((n, 6, 6))
    eye, zero = np.eye(3), np.zeros(3)
    Re, pe, w = np.empty((3, 3)), np.empty(3), np.empty(3)
    for k in range(n):
        # log6(M) is the residual of a tip at the identity with M as its target
        theta = _residual(False, eye, zero, R[k], p[k], out[k], Re, pe, w)
        # the Jacobian's Jlog6 is taken at the inverse of its error (Re, pe), with -w for its log3
        Ri = R[k].T.copy()
        _jlog6_into(Ri, -(Ri @ p[k]), -w, theta, Jout[k])
    return out, Jout


@njit(cache=True, error_model="numpy")
def _jlog6_into(Re, pe, w, theta, out):
    """``Jlog6`` (6, 6) of (Re, pe)^-1 into out (the blocks :func:`_jacobian` applies)."""
    Z = np.zeros((6, 3))
    Og = np.zeros((6, 3))
    revolute = np.zeros(6, dtype=np.bool_)
    J = np.empty((6, 6))
    # J_local = -I: three prismatic then three revolute joints about the tip frame's axes at the tip
    for i in range(3):
        Z[i, i] = 1.0
        Z[3 + i, i] = 1.0
        revolute[3 + i] = True
    _jacobian(False, revolute, 6, Og, Z, np.eye(3), np.zeros(3), Re, pe, w, theta, J)
    for i in range(6):
        for k in range(6):
            out[i, k] = -J[i, k]
