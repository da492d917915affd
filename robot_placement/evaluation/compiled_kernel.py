"""The kernels of the compiled evaluation core (numba): bases through IK, checks, wraps and time, fused.

For every base (a ``prange`` over bases) and every pose: the target in the base frame (eq. 4-5), the
closed-form IK's solutions (OPW, eq. 3), the forward-kinematics check of each (1e-9 m / 1e-9 rad as the
numpy path), its branch label (the robot's sign tests), its manipulability (Yoshikawa, |det J|), the
in-limit 2-pi wraps of each lane (:mod:`.wraps`), and per option (one branch, or every branch for
``auto``) the wraps of least time and the time model (paper, eq. 1-2). Nothing of shape (bases x poses x
slots x joints) is materialized: one base's scratch is (poses x slots x joints).

Exactness (the numpy path of :mod:`.evaluator` is the reference): for a fixed slot per pose the task time
is bounded below by the per-lane least motions (see :mod:`.wraps`); when one shift sequence of every lane
reaches them in every move (a boolean dynamic programme per lane, over its few shifts) that is the
minimum, and the kernel returns it. Any base where that does not hold, or where a decision of the numpy
path could go either way by rounding (a solution within 1e-10 of a joint limit, of +-pi, of the reach
edge; a branch test near 0; a manipulability within 1 % of the singular threshold; an FK check not
passed by a wide margin; a slot whose test label differs from the solver's slot map), is *flagged*, and
the evaluator evaluates it again on the numpy path. So the answers are the numpy path's ones, to
rounding (1e-12 s, tested), and a flagged base gets exactly the numpy answer.

Concurrency: the kernel writes only into the output arrays passed by its caller (one row per base) and
reads shared inputs; numba's parallel loop runs on its own thread pool, and concurrent callers from
several Python threads each pass their own outputs (numba's workqueue/omp/tbb layers serialize or nest
launches safely). No module state is written. The parallel unit is a block of bases (one :func:`_block`
call each, a few per thread): it allocates its own scratch and copies the few inputs its per-solution calls
take, so the threads neither write nor reference-count a shared array (the threading is unchanged by this).

Compiled on first use and cached on disk (``cache=True``); :mod:`.compiled` calls them (and notes on stderr
when compiling takes more than a second). ``import robot_placement`` does not import numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..ik import POSITION_TOL, ROTATION_TOL
from .wraps import MAX_JOINT_LANES

EDGE = 1e-10  # [rad or -] a value this close to a decision boundary sends its base to the numpy path
# [-] a square root or acos/asin argument this close (relative) to its clip: the angle it gives is conditioned
# as 1 / sqrt(argument), and the libm/SIMD rounding of the two paths (1e-16) would differ by more than 1e-13 rad
REACH_EDGE = 1e-6
# [-] an atan2 whose two arguments are this small (relative): its angle is conditioned as 1 / |(y, x)| (the wrist
# axis 4 at sin(th5) ~ 0, axis 1 with the wrist centre on it); the two paths' angles would differ by 1e-16 / |(y, x)|
CONDITION = 1e-4
SINGULAR_MARGIN = 1.01  # manipulability below this times the singular threshold: the numpy path settles it
# [-] FK errors above this fraction of the numpy path's tolerances (1e-9 m / 1e-9 rad: beyond, it polishes or drops
# a solution) go to the numpy path. The two paths' errors differ by rounding (1e-16 m or rad: both take the angle
# from the skew part), far inside the 1e-13 band this leaves; the official UR descriptions (pi/2 written with 9
# decimals) miss by up to 9e-10 rad and stay on the core
CHECK_MARGIN = 1.0 - 1e-4
_EPS = float(np.finfo(float).eps)
TWO_PI = 2.0 * np.pi


@njit(cache=True, inline="always")
def _wrap(a):
    """``pi - mod(pi - a, 2 pi)``, then -pi -> pi: into (-pi, pi] (the numpy path's wrap of the IK's output).

    The floored modulo is ``fmod`` (exact) plus 2 pi where that is negative (CPython's and numba's float
    ``%``); for ``|pi - a| < 2 pi`` that is ``pi - a`` itself or ``pi - a + 2 pi``, the same bits without the
    library call (the closed forms wrap 48 values per target).
    """
    x = np.pi - a
    if 0.0 < x < TWO_PI:
        m = x
    elif -TWO_PI < x < 0.0:
        m = x + TWO_PI
    else:
        m = x % TWO_PI
    w = np.pi - m
    if w <= -np.pi:
        w += TWO_PI
    return w


@njit(cache=True)
def _frame(g, Re, pe_tip, dz, w):
    """The target in the closed form's own frame, shared by :func:`_opw` and :func:`_ur`.

    With Rb, tb, Rf, tf of ``g`` (see :func:`_opw`): ``E = Rb^T Re Rf^T`` and the wrist point
    ``Rb^T (p - tb) - E tf - dz E[:, 2]`` [m] (dz: c4 for OPW, d6 for UR). Writes w[0:9] ``Re Rf^T``,
    w[9:18] E (row-major), w[18:21] the wrist point. Indexes ``g`` and ``w`` in place (no views: a view
    of an array costs a reference count, per pose).
    """
    for i in range(3):
        for j in range(3):
            w[3 * i + j] = Re[i, 0] * g[31 + 3 * j] + Re[i, 1] * g[32 + 3 * j] + Re[i, 2] * g[33 + 3 * j]
    for i in range(3):
        for j in range(3):
            w[9 + 3 * i + j] = g[19 + i] * w[j] + g[22 + i] * w[3 + j] + g[25 + i] * w[6 + j]
    for i in range(3):
        d0, d1, d2 = pe_tip[0] - g[28], pe_tip[1] - g[29], pe_tip[2] - g[30]
        e = 9 + 3 * i
        pe = d0 * g[19 + i] + d1 * g[22 + i] + d2 * g[25 + i] - (w[e] * g[40] + w[e + 1] * g[41] + w[e + 2] * g[42])
        w[18 + i] = pe - dz * w[e + 2]


@njit(cache=True)
def _opw(g, Re, pe_tip, u, valid, edge, w):
    """The 8 OPW solutions of one flange target (see :func:`robot_placement.ik.opw.solve_opw`, the same steps).

    Args:
        g: a1, a2, b, c1, c2, c3, c4, then offsets (6), signs (6), Rb (9), tb (3), Rf (9), tf (3).
        Re: the tip rotation in the robot base frame (3, 3); pe_tip: the tip position (3,) [m].
        u: out (8, 6) URDF values [rad]; valid: out (8,); edge: out (1,), 1 when near the reach edge.
        w: scratch (at least 21 values), indexed in place: no view, no allocation per call.
    """
    a1, a2, b, c1, c2, c3, c4 = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    # Re_opw = Rb^T R Rf^T; pe = Rb^T (p - tb) - Re_opw tf; the wrist centre c = pe - c4 Re_opw[:, 2]
    _frame(g, Re, pe_tip, c4, w)
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = w[9], w[10], w[11], w[12], w[13], w[14], w[15], w[16], w[17]
    cx0, cy0, cz0 = w[18], w[19], w[20]
    r2 = cx0 * cx0 + cy0 * cy0
    m2 = r2 - b * b
    lim_s = -8.0 * _EPS * (r2 + b * b)
    if abs(m2 - lim_s) <= REACH_EDGE * (r2 + b * b + 1e-300):
        edge[0] = 1
    ok_s = m2 >= lim_s
    if math.sqrt(r2) <= CONDITION * (abs(a1) + abs(a2) + abs(b) + abs(c1) + abs(c2) + abs(c3) + abs(c4)):
        edge[0] = 1  # th1 = atan2(cy0, cx0) ill-conditioned: the wrist centre near axis 1
    m = math.sqrt(max(m2, 0.0))
    k = math.hypot(a2, c3)
    psi3 = math.atan2(a2, c3)
    base_th1 = math.atan2(cy0, cx0)
    lim_e = 8.0 * _EPS * (c2 + k) ** 2
    for ish in range(2):
        cx1 = m if ish == 0 else -m
        th1 = base_th1 - math.atan2(b, cx1)
        x = cx1 - a1
        zz = cz0 - c1
        s2 = x * x + zz * zz
        f_out = (c2 + k) ** 2 - s2
        f_in = s2 - (c2 - k) ** 2
        if abs(f_out + lim_e) <= REACH_EDGE * (c2 + k) ** 2 or abs(f_in + lim_e) <= REACH_EDGE * (c2 + k) ** 2:
            edge[0] = 1
        if s2 <= (CONDITION * (c2 + k)) ** 2:
            edge[0] = 1  # th2 = atan2(x, zz) ill-conditioned
        ok_e = ok_s and f_out >= -lim_e and f_in >= -lim_e
        cos_b = min(max((s2 - c2 * c2 - k * k) / (2.0 * c2 * k), -1.0), 1.0)
        sb0 = math.sqrt(max(f_out, 0.0) * max(f_in, 0.0)) / (2.0 * c2 * k)
        c1_, s1_ = math.cos(th1), math.sin(th1)
        # A = Rz(th1)^T E: rows A0, A1, A2 (A2 = E's last row)
        a00, a01, a02 = c1_ * e00 + s1_ * e10, c1_ * e01 + s1_ * e11, c1_ * e02 + s1_ * e12
        a10, a11, a12 = -s1_ * e00 + c1_ * e10, -s1_ * e01 + c1_ * e11, -s1_ * e02 + c1_ * e12
        for iel in range(2):
            sin_b = sb0 if iel == 0 else -sb0
            beta = math.atan2(sin_b, cos_b)
            th3 = beta - psi3
            th2 = math.atan2(x, zz) - math.atan2(k * sin_b, c2 + k * cos_b)
            c23, s23 = math.cos(th2 + th3), math.sin(th2 + th3)
            # Rce rows: r0 = c23 A0 - s23 A2, A1, r2 = s23 A0 + c23 A2 (only r2's last entry is read)
            r00, r01, r02 = c23 * a00 - s23 * e20, c23 * a01 - s23 * e21, c23 * a02 - s23 * e22
            r22 = s23 * a02 + c23 * e22
            if math.hypot(a12, r02) <= CONDITION:
                edge[0] = 1  # th4 ill-conditioned at sin(th5) ~ 0 (th4 + th6 is not)
            for iw in range(2):
                sigma = 1.0 if iw == 0 else -1.0
                th4 = math.atan2(sigma * a12, sigma * r02)
                c4_, s4_ = math.cos(th4), math.sin(th4)
                m02 = c4_ * r02 + s4_ * a12
                m10 = -s4_ * r00 + c4_ * a10
                m11 = -s4_ * r01 + c4_ * a11
                th5 = math.atan2(m02, r22)
                th6 = math.atan2(m10, m11)
                s = 4 * ish + 2 * iel + iw
                th = (th1, th2, th3, th4, th5, th6)
                for j in range(6):
                    u[s, j] = _wrap(g[7 + j] + g[13 + j] * th[j])
                valid[s] = ok_e


@njit(cache=True)
def _ur(g, Re, pe_tip, u, valid, edge, w):
    """The 8 UR-family solutions of one tip target (:func:`robot_placement.ik.ur.solve_ur`, the same steps).

    Args:
        g: d1, a2, a3, d4, d5, d6, 0, then offsets (6), signs (6), Rb (9), tb (3), Rf (9), tf (3).
        Re, pe_tip: the tip pose in the robot base frame (3, 3), (3,) [m].
        u: out (8, 6) URDF values [rad]; valid: out (8,); edge: out (1,), 1 near a clip or a free theta6.
        w: scratch (at least 21 values), indexed in place.
    """
    d1, a2, a3, d4, d5, d6 = g[0], g[1], g[2], g[3], g[4], g[5]
    # R06 = Rb^T R Rf^T; p06 = Rb^T (p - tb) - R06 tf; the wrist point p5 = p06 - d6 R06[:, 2]
    _frame(g, Re, pe_tip, d6, w)
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = w[9], w[10], w[11], w[12], w[13], w[14], w[15], w[16], w[17]
    p5x, p5y, p5z = w[18], w[19], w[20]
    r = math.hypot(p5x, p5y)
    size = abs(a2) + abs(a3) + abs(d1) + abs(d4) + abs(d5) + abs(d6)
    if r <= CONDITION * size:
        edge[0] = 1  # phi = atan2(p5) ill-conditioned (the wrist point near axis 1)
    phi = math.atan2(p5y, p5x)
    if r > 0:
        ratio = d4 / r
    else:
        ratio = 0.0 if d4 == 0.0 else np.inf
    if abs(abs(ratio) - 1.0) <= REACH_EDGE:
        edge[0] = 1
    ok_s = abs(ratio) <= 1.0 + 1e-10
    asn = math.asin(min(max(ratio, -1.0), 1.0))
    for ish in range(2):
        t1 = phi + asn if ish == 0 else phi + np.pi - asn
        c1, s1 = math.cos(t1), math.sin(t1)
        vx = e00 * s1 - e10 * c1
        vy = e01 * s1 - e11 * c1
        vz = e02 * s1 - e12 * c1
        s5_abs = math.hypot(vx, vy)
        if s5_abs <= CONDITION:
            edge[0] = 1  # theta6 ill-conditioned, free at sin(theta5) = 0: the numpy path settles it
        t5_abs = math.atan2(s5_abs, vz)
        for iw in range(2):
            sgn = 1.0 if iw == 0 else -1.0
            t5 = sgn * t5_abs
            t6 = math.atan2(-sgn * vy, sgn * vx)
            c5, s5, c6, s6 = math.cos(t5), math.sin(t5), math.cos(t6), math.sin(t6)
            # z4 = R06 (-s6, -c6, 0), x4 = R06 (c5 c6, -c5 s6, -s5)
            z4x = e00 * -s6 + e01 * -c6
            z4y = e10 * -s6 + e11 * -c6
            z4z = e20 * -s6 + e21 * -c6
            x4x = e00 * (c5 * c6) + e01 * (-c5 * s6) + e02 * -s5
            x4y = e10 * (c5 * c6) + e11 * (-c5 * s6) + e12 * -s5
            x4z = e20 * (c5 * c6) + e21 * (-c5 * s6) + e22 * -s5
            p4x, p4y, p4z = p5x - d5 * z4x, p5y - d5 * z4y, p5z - d5 * z4z
            px = c1 * p4x + s1 * p4y
            py = p4z - d1
            c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(abs(c3) - 1.0) <= REACH_EDGE:
                edge[0] = 1
            if math.hypot(px, py) <= CONDITION * size:
                edge[0] = 1
            ok_e = abs(c3) <= 1.0 + 1e-10
            t3_abs = math.acos(min(max(c3, -1.0), 1.0))
            t234 = math.atan2(x4z, c1 * x4x + s1 * x4y)
            for ie in range(2):
                t3 = t3_abs if ie == 0 else -t3_abs
                t2 = math.atan2(py, px) - math.atan2(a3 * math.sin(t3), a2 + a3 * math.cos(t3))
                t4 = t234 - t2 - t3
                s = 4 * ish + 2 * iw + ie
                th = (t1, t2, t3, t4, t5, t6)
                for j in range(6):
                    u[s, j] = _wrap((th[j] - g[7 + j]) * g[13 + j])
                valid[s] = ok_s and ok_e


@njit(cache=True)
def _planar2r(g, pe_tip, u, valid, edge):
    """Both planar 2R solutions of a tip position (:func:`robot_placement.ik.planar2r.solve_planar2r`).

    Args:
        g: origin x, y [m], l1, l2 [m], phi1, phi2 [rad], signs (2).
        pe_tip: the tip position in the base frame (3,) [m] (x, y used); u: out (2, 2); valid: out (2,).
    """
    l1, l2 = g[2], g[3]
    dx, dy = pe_tip[0] - g[0], pe_tip[1] - g[1]
    r2 = dx * dx + dy * dy
    c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if abs(abs(c) - 1.0) <= REACH_EDGE:
        edge[0] = 1
    if math.sqrt(r2) <= CONDITION * (l1 + l2):
        edge[0] = 1
    ok = abs(c) <= 1.0 + 1e-12
    beta = math.acos(min(max(c, -1.0), 1.0))
    gamma = math.atan2(l2 * math.sin(beta), l1 + l2 * math.cos(beta))
    phi = math.atan2(dy, dx)
    for s in range(2):
        t1 = (phi - gamma if s == 0 else phi + gamma) - g[4]
        t2 = (beta if s == 0 else -beta) - (g[5] - g[4])
        u[s, 0] = _wrap(t1 * g[6])
        u[s, 1] = _wrap(t2 * g[7])
        valid[s] = ok


@njit(cache=True)
def _solve(ik_kind, g, Re, pe_tip, u, valid, edge, w):
    """The closed form of ``ik_kind`` (0 OPW, 1 UR, 2 planar 2R) into u (S, nv), valid (S,)."""
    if ik_kind == 0:
        _opw(g, Re, pe_tip, u, valid, edge, w)
    elif ik_kind == 1:
        _ur(g, Re, pe_tip, u, valid, edge, w)
    else:
        _planar2r(g, pe_tip, u, valid, edge)


@njit(cache=True, inline="always")  # inlined where it is called (once per solution): no call, no argument copies
def _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, q, o, z, Rt, pt, w):
    """Forward kinematics of one configuration q (nv,): joint origins o (nv, 3), axes z (nv, 3), tip Rt, pt.

    The product of :meth:`robot_placement.kinematics.Chain._frames_3d`: ``p += R place_p``, ``R = R place_R``,
    ``z = R axis``, then ``R = R + sin(q) R K + (1 - cos(q)) R K^2`` (revolute) or ``p += z q``.
    """
    nv = q.shape[0]
    # scratch in w (33 values), indexed in place (no views: each costs a reference count per call):
    # R = w[0:9], p = w[9:12], the tip joint's R and p = w[12:21], w[21:24], R place_R = w[24:33] (row-major)
    for i in range(3):
        w[9 + i] = 0.0
        w[21 + i] = 0.0
        for k in range(3):
            w[3 * i + k] = 1.0 if i == k else 0.0
            w[12 + 3 * i + k] = w[3 * i + k]
    for j in range(nv):
        for i in range(3):
            w[9 + i] += w[3 * i] * chain_p[j, 0] + w[3 * i + 1] * chain_p[j, 1] + w[3 * i + 2] * chain_p[j, 2]
        for i in range(3):
            for k in range(3):
                w[24 + 3 * i + k] = (
                    w[3 * i] * chain_R[j, 0, k] + w[3 * i + 1] * chain_R[j, 1, k] + w[3 * i + 2] * chain_R[j, 2, k]
                )
        for i in range(3):
            z[j, i] = w[24 + 3 * i] * axes[j, 0] + w[25 + 3 * i] * axes[j, 1] + w[26 + 3 * i] * axes[j, 2]
        if revolute[j]:
            sj, cj = math.sin(q[j]), math.cos(q[j])
            for i in range(3):
                for k in range(3):
                    rk = w[24 + 3 * i] * K[j, 0, k] + w[25 + 3 * i] * K[j, 1, k] + w[26 + 3 * i] * K[j, 2, k]
                    rk2 = w[24 + 3 * i] * K2[j, 0, k] + w[25 + 3 * i] * K2[j, 1, k] + w[26 + 3 * i] * K2[j, 2, k]
                    w[3 * i + k] = w[24 + 3 * i + k] + sj * rk + (1.0 - cj) * rk2
        else:
            for i in range(9):
                w[i] = w[24 + i]
            for i in range(3):
                w[9 + i] += z[j, i] * q[j]
        for i in range(3):
            o[j, i] = w[9 + i]
        if j == tip_joint - 1:
            for i in range(3):
                w[21 + i] = w[9 + i]
            for i in range(9):
                w[12 + i] = w[i]
    for i in range(3):
        pt[i] = w[21 + i] + w[12 + 3 * i] * tip_p[0] + w[13 + 3 * i] * tip_p[1] + w[14 + 3 * i] * tip_p[2]
        for k in range(3):
            Rt[i, k] = w[12 + 3 * i] * tip_R[0, k] + w[13 + 3 * i] * tip_R[1, k] + w[14 + 3 * i] * tip_R[2, k]


@njit(cache=True)
def _det(A):
    """Determinant of a small square matrix by Gaussian elimination with partial pivoting (A is overwritten)."""
    n = A.shape[0]
    det = 1.0
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if A[piv, c] == 0.0:
            return 0.0
        if piv != c:
            for k in range(n):
                A[c, k], A[piv, k] = A[piv, k], A[c, k]
            det = -det
        det *= A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for k in range(c, n):
                A[r, k] -= f * A[c, k]
    return det


@njit(cache=True, inline="always")
def _on_target(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, q, R, p, planar, o, z, Rt, pt, w_fk):
    """The FK check of configuration q (nv,) against the target R, p [m]: FK (:func:`_fk`, writes o, z, Rt, pt).

    Returns True when the tip is within ``CHECK_MARGIN`` of the numpy path's tolerances (1e-9 m, 1e-9 rad; the
    angle of ``Rt^T R`` from its skew part and trace, accurate near 0, as ``pose_errors``); False: the numpy
    path polishes or drops the solution.
    """
    _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, q, o, z, Rt, pt, w_fk)
    if planar:
        dp = math.sqrt((pt[0] - p[0]) ** 2 + (pt[1] - p[1]) ** 2)
        angle = 0.0
    else:
        dp = math.sqrt((pt[0] - p[0]) ** 2 + (pt[1] - p[1]) ** 2 + (pt[2] - p[2]) ** 2)
        tr = 0.0
        for i in range(3):
            for j in range(3):
                tr += Rt[i, j] * R[i, j]
        e21 = Rt[0, 2] * R[0, 1] + Rt[1, 2] * R[1, 1] + Rt[2, 2] * R[2, 1]
        e12 = Rt[0, 1] * R[0, 2] + Rt[1, 1] * R[1, 2] + Rt[2, 1] * R[2, 2]
        e02 = Rt[0, 0] * R[0, 2] + Rt[1, 0] * R[1, 2] + Rt[2, 0] * R[2, 2]
        e20 = Rt[0, 2] * R[0, 0] + Rt[1, 2] * R[1, 0] + Rt[2, 2] * R[2, 0]
        e10 = Rt[0, 1] * R[0, 0] + Rt[1, 1] * R[1, 0] + Rt[2, 1] * R[2, 0]
        e01 = Rt[0, 0] * R[0, 1] + Rt[1, 0] * R[1, 1] + Rt[2, 0] * R[2, 1]
        sa = math.sqrt((e21 - e12) ** 2 + (e02 - e20) ** 2 + (e10 - e01) ** 2) / 2.0
        angle = math.atan2(sa, min(max((tr - 1.0) / 2.0, -1.0), 1.0))
    return dp <= CHECK_MARGIN * POSITION_TOL and angle <= CHECK_MARGIN * ROTATION_TOL


@njit(cache=True, parallel=True)
def evaluate_bases(
    X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
    out_times, out_move, out_lim, out_pick, out_flag, out_reach, out_q, n_blocks, ik_kind=0, planar=False,
):  # fmt: skip
    """Every option's task time at every base, and the picked option's moves (see the module docstring).

    Args:
        X: base vectors (M, 6) (x, y, z, w, p, r) [m, rad]; Rw, pw: world tip poses (N, 3, 3), (N, 3) [m].
        geo: the OPW parameters (:func:`_opw`); chain_*: the chain's constants (:func:`_fk`).
        tests: branch tests (T, 4) int: type (0 joint sign, 1 shoulder, 2 elbow), joint a, joint b, point
            (0-based). label_map: branch of each slot (S,); option_slots: slot of each option (B,).
        C: controller map (nv, nv); fixed_k, lane_*: the lanes (:class:`.wraps.Lanes`);
        lo_u, hi_u, lo_c, hi_c: URDF and controller limits with the tolerance [rad].
        accel: amax [rad/s^2] (nv,); overhead: per move [s]; starts, ends: the moves' poses; cycle: 0/1.
        w_singular: the singular manipulability threshold.
        out_times (M, B) [s] inf where unreachable; out_move (M, moves) [s]; out_lim (M, moves) limiting
        controller joint; out_pick (M,) option index or -1; out_flag (M,) 1 where the numpy path must redo.
        out_reach (M,): at an unflagged base with no option, 1 where every pose has an IK solution on the options'
            branches, joint limits aside (:func:`_ik_reach`: the status ``joint limit``), else 0.
        out_q: (M, B, N, nv) URDF [rad], each option's configurations at each base (only the rows of options
            with a finite ``out_times`` are meaningful, the others hold whatever the scratch held); or an
            array of no rows (shape (0, 0, 0, 0)): not kept.
        n_blocks: blocks of bases the parallel loop runs over (a few per thread; passed in: reading numba's
            thread count inside would keep the kernel out of the disk cache).
    """
    M = X.shape[0]
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    B = option_slots.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = starts.shape[0]
    # blocks of bases: one block's scratch is allocated once and reused base after base, in one call of _block
    nblk = min(M, max(n_blocks, 1))
    for blk in prange(nblk):
        u = np.empty((N, S, nv))
        valid = np.zeros((N, S), dtype=np.bool_)
        ok = np.zeros((N, S), dtype=np.bool_)
        V = np.empty((N, S, L, Kk))
        Vok = np.zeros((N, S, L, Kk), dtype=np.bool_)
        Q = np.empty((N, S, nv))
        us = np.empty((S, nv))
        vs = np.zeros(S, dtype=np.bool_)
        is_lane_joint = np.zeros(nv, dtype=np.bool_)
        is_lane_ctrl = np.zeros(nv, dtype=np.bool_)
        for ln in range(L):
            is_lane_joint[lane_joint[ln]] = True
            is_lane_ctrl[lane_ctrl[ln]] = True
        edge = np.zeros(1, dtype=np.int64)
        o = np.empty((nv, 3))
        z = np.empty((nv, 3))
        Rt = np.empty((3, 3))
        pt = np.empty(3)
        J = np.empty((6, nv))
        Rb_ = np.empty((3, 3))
        R = np.empty((3, 3))
        p = np.empty(3)
        w_fk = np.empty(33)
        w_ik = np.empty(36)
        need = np.zeros(S, dtype=np.bool_)  # the slots of the options asked for: the others are not checked
        for bo in range(B):
            need[option_slots[bo]] = True
        qb = np.empty((N, nv))
        qopt = np.empty((B, N, nv))
        shift = np.zeros((N, L), dtype=np.int64)
        reachk = np.zeros((N, Kk), dtype=np.bool_)
        back = np.zeros((N, Kk), dtype=np.int64)
        dmin = np.empty(nm)
        dl = np.empty((L, nm))
        failed = np.zeros(L, dtype=np.bool_)
        _block(
            blk * M // nblk, (blk + 1) * M // nblk,
            X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
            tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
            lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
            out_times, out_move, out_lim, out_pick, out_flag,
            u, valid, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik, need,
            qb, qopt, shift, reachk, back, dmin, is_lane_joint, is_lane_ctrl, ik_kind, planar, dl, failed,
            out_reach, out_q,
        )  # fmt: skip


@njit(cache=True)
def _failed_lanes_dp(s, nf, failed, V, Vok, Q, dl, lane_ctrl, is_lane_ctrl, accel, starts, ends, cycle, shift):
    """The shifts of the lanes that wind (at most ``MAX_JOINT_LANES``), as :func:`.dp.lanes_min_dp`: exactly.

    The other lanes keep their least motions (``dl``, optimal whatever the winding ones do); the winding
    lanes' shifts are one product state (C order, the first lane slowest, as ``np.unravel_index``), chosen
    by a dynamic programme on ``sum_m max(T_m, max_l t_l(|dq_lm|))``, T_m the slowest other joint of move m
    (eq. 1-2); ties go to the first state, as ``np.argmin``. Writes ``shift[n, lane]`` of the winding lanes.
    """
    N = V.shape[0]
    Kk = V.shape[3]
    nv = Q.shape[2]
    nm = starts.shape[0]
    L = failed.shape[0]
    fl = np.empty(nf, dtype=np.int64)
    c = 0
    for ln in range(L):
        if failed[ln]:
            fl[c] = ln
            c += 1
    P = Kk**nf
    stk = np.empty((P, nf), dtype=np.int64)  # the shift index of each lane in each state
    for st in range(P):
        r = st
        for li in range(nf - 1, -1, -1):
            stk[st, li] = r % Kk
            r //= Kk
    okst = np.zeros((N, P), dtype=np.bool_)
    for n in range(N):
        for st in range(P):
            good = True
            for li in range(nf):
                good = good and Vok[n, s, fl[li], stk[st, li]]
            okst[n, st] = good
    others = np.zeros(nm)  # the slowest joint outside the winding lanes, per move [s]
    for mv in range(nm):
        a, bb = starts[mv], ends[mv]
        t = 0.0
        for i in range(nv):
            skip = False
            for li in range(nf):
                skip = skip or lane_ctrl[fl[li]] == i
            if skip:
                continue
            d = abs(Q[bb, s, i] - Q[a, s, i])
            if is_lane_ctrl[i]:
                for ln in range(L):
                    if lane_ctrl[ln] == i:
                        d = dl[ln, mv]
            t = max(t, 2.0 * math.sqrt(d / accel[i]))
        others[mv] = t
    P0 = P if cycle else 1
    nchain = nm - 1 if cycle else nm
    best = np.empty((P0, P))
    nxt = np.empty((P0, P))
    back = np.zeros((max(nchain, 1), P0, P), dtype=np.int64)
    cost = np.empty((P, P))
    for a0 in range(P0):
        for st in range(P):
            best[a0, st] = 0.0 if okst[0, st] and (not cycle or a0 == st) else np.inf
    for mv in range(nm):
        a, bb = starts[mv], ends[mv]
        for sa in range(P):
            for sb in range(P):
                if not (okst[a, sa] and okst[bb, sb]):
                    cost[sa, sb] = np.inf
                    continue
                t = others[mv]
                for li in range(nf):
                    ln = fl[li]
                    dq = abs(V[bb, s, ln, stk[sb, li]] - V[a, s, ln, stk[sa, li]])
                    t = max(t, 2.0 * math.sqrt(dq / accel[lane_ctrl[ln]]))
                cost[sa, sb] = t
        if mv < nchain:
            for a0 in range(P0):
                for sb in range(P):
                    bv = best[a0, 0] + cost[0, sb]
                    ba = 0
                    for sa in range(1, P):
                        v = best[a0, sa] + cost[sa, sb]
                        if v < bv:
                            bv, ba = v, sa
                    nxt[a0, sb] = bv
                    back[mv, a0, sb] = ba
            for a0 in range(P0):
                for sb in range(P):
                    best[a0, sb] = nxt[a0, sb]
        else:  # the closing move of a cycle, N - 1 -> 0: back to the start state
            for a0 in range(P0):
                for sa in range(P):
                    best[a0, sa] += cost[sa, a0]
    bv = best[0, 0]
    b0, bl = 0, 0
    for a0 in range(P0):
        for st in range(P):
            if best[a0, st] < bv:
                bv, b0, bl = best[a0, st], a0, st
    cur = bl
    for n in range(N - 1, -1, -1):
        for li in range(nf):
            shift[n, fl[li]] = stk[cur, li]
        if n > 0:
            cur = back[n - 1, b0, cur]


@njit(cache=True, inline="always")
def _ik_reach(
    valid, ok, u, checked, Rn, pn, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, planar,
    qs, R, p, o, z, Rt, pt, w_fk,
):  # fmt: skip
    """Whether every pose has an IK solution on the options' branches, joint limits aside: 1, 0, or -1 undecided.

    The numpy path's ``ik_reach`` (:meth:`.Evaluator._options`), at an unflagged base of :func:`_block` (its
    scratch: valid, ok, u, each pose's target Rn, pn [m]). A pose without a closed-form solution decides 0.
    With ``checked`` (several options: the numpy path solves with the FK check) a solution counts when its FK
    check passes by the kernel's margin: a usable one (ok) has passed it already (its base is not flagged),
    the others are checked here, until one passes; a pose whose every solution misses is undecided (-1: the
    numpy path polishes or drops them). Without (one option: its unchecked fast mode) every solution counts.
    """
    N = valid.shape[0]
    S = valid.shape[1]
    nv = u.shape[2]
    for n in range(N):
        solved = False
        for s in range(S):
            solved = solved or valid[n, s]
        if not solved:
            return 0
    if not checked:
        return 1
    for n in range(N):
        solved = False
        for s in range(S):
            solved = solved or ok[n, s]
        if solved:
            continue
        for i in range(3):
            p[i] = pn[n, i]
            for j in range(3):
                R[i, j] = Rn[n, i, j]
        for s in range(S):
            if not valid[n, s]:
                continue
            for j in range(nv):
                qs[j] = u[n, s, j]
            if _on_target(
                chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, qs, R, p, planar, o, z, Rt, pt, w_fk
            ):  # fmt: skip
                solved = True
                break
        if not solved:
            return -1
    return 1


@njit(cache=True)
def _block(
    lo, hi, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
    out_times, out_move, out_lim, out_pick, out_flag,
    u, valid, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik, need,
    qb, qopt, shift, reachk, back, dmin, is_lane_joint, is_lane_ctrl, ik_kind, planar, dl, failed,
    out_reach=None, out_q=None,
):  # fmt: skip
    """Bases lo to hi - 1 of :func:`evaluate_bases`, one after the other, in the caller's scratch arrays (see there).

    ``out_reach`` and ``out_q`` as there; None (or left out): not computed.

    The per-solution steps (wraps, FK check, label, manipulability) are written out here and again in
    :func:`.compiled_mixed_kernel._candidates`: shared as ``inline="always"`` functions (tried, 2026-12-20), their
    array arguments' reference counts were not pruned in functions this large, and the core ran 1.4-1.75x slower
    per base (bench_core_cpu: S-800 auto, planar, UR5 cycle), the mixed kernel about 1.2x. The status test
    (:func:`_ik_reach`) runs after the options, at a base with none only: folded into the FK loop instead, it cost
    +10 % (S-800) to +40 % (planar) per base.

    One call per block of bases, not per base: a call passes each array by value and counts the references
    of every array argument (an atomic add on its header, at entry and exit), which for these sixty arrays
    cost more than a planar base's own arithmetic. The inputs that the per-solution calls (:func:`_solve`,
    :func:`_fk`) take are copied into this thread's own arrays first: two threads counting references on
    one shared array contend for its cache line.
    """
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    B = option_slots.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = starts.shape[0]
    nt = tests.shape[0]
    geo = geo.copy()
    chain_R, chain_p, axes, K, K2 = chain_R.copy(), chain_p.copy(), axes.copy(), K.copy(), K2.copy()
    revolute, tip_R, tip_p = revolute.copy(), tip_R.copy(), tip_p.copy()
    qs = np.empty(nv)  # the configuration _fk checks (a copy: a view of u would cost a reference count)
    Rn, pn = np.empty((N, 3, 3)), np.empty((N, 3))  # each pose's target in the base frame [m]
    usable_slot = np.zeros(S, dtype=np.bool_)  # the options whose poses are all within the limits
    for mb in range(lo, hi):
        flag = False
        # eq. 4-5: base rotation R = Rz(r) Ry(p) Rx(w)
        cw, sw = math.cos(X[mb, 3]), math.sin(X[mb, 3])
        cp, sp = math.cos(X[mb, 4]), math.sin(X[mb, 4])
        cr, sr = math.cos(X[mb, 5]), math.sin(X[mb, 5])
        Rb_[0, 0], Rb_[0, 1], Rb_[0, 2] = cr * cp, cr * sp * sw - sr * cw, cr * sp * cw + sr * sw
        Rb_[1, 0], Rb_[1, 1], Rb_[1, 2] = sr * cp, sr * sp * sw + cr * cw, sr * sp * cw - cr * sw
        Rb_[2, 0], Rb_[2, 1], Rb_[2, 2] = -sp, cp * sw, cp * cw
        for n in range(N):
            for i in range(3):
                for j in range(3):
                    R[i, j] = Rb_[0, i] * Rw[n, 0, j] + Rb_[1, i] * Rw[n, 1, j] + Rb_[2, i] * Rw[n, 2, j]
            d0, d1, d2 = pw[n, 0] - X[mb, 0], pw[n, 1] - X[mb, 1], pw[n, 2] - X[mb, 2]
            for i in range(3):
                p[i] = (Rb_[0, i] * d0 + Rb_[1, i] * d1) + Rb_[2, i] * d2
                pn[n, i] = p[i]
                for j in range(3):
                    Rn[n, i, j] = R[i, j]
            edge[0] = 0
            _solve(ik_kind, geo, R, p, us, vs, edge, w_ik)
            if edge[0]:
                flag = True
            for s in range(S):
                valid[n, s] = vs[s] and need[s]
                for j in range(nv):
                    u[n, s, j] = us[s, j] if vs[s] else 0.0
                ok[n, s] = False
                if not valid[n, s]:
                    continue
                # wraps first (cheap): non-lane joints shifted by their fixed turn, limits, lanes' shifts
                good = True
                for j in range(nv):
                    w = u[n, s, j]
                    if abs(abs(w) - np.pi) <= EDGE:
                        flag = True
                    u[n, s, j] = w + TWO_PI * fixed_k[j]
                for i in range(nv):
                    acc = 0.0
                    for j in range(nv):
                        acc += C[i, j] * u[n, s, j]
                    Q[n, s, i] = acc
                for j in range(nv):
                    if not is_lane_joint[j]:
                        w = u[n, s, j]
                        if abs(w - lo_u[j]) <= EDGE or abs(w - hi_u[j]) <= EDGE:
                            flag = True
                        if w < lo_u[j] or w > hi_u[j]:
                            good = False
                for i in range(nv):
                    if not is_lane_ctrl[i]:
                        w = Q[n, s, i]
                        if abs(w - lo_c[i]) <= EDGE or abs(w - hi_c[i]) <= EDGE:
                            flag = True
                        if w < lo_c[i] or w > hi_c[i]:
                            good = False
                for ln in range(L):
                    j, i = lane_joint[ln], lane_ctrl[ln]
                    anyk = False
                    for kk in range(Kk):
                        sh = TWO_PI * lane_k[ln, kk]
                        x = u[n, s, j] + sh
                        v = Q[n, s, i] + lane_sign[ln] * sh
                        V[n, s, ln, kk] = v
                        if (
                            abs(x - lo_u[j]) <= EDGE
                            or abs(x - hi_u[j]) <= EDGE
                            or abs(v - lo_c[i]) <= EDGE
                            or abs(v - hi_c[i]) <= EDGE
                        ):
                            flag = True
                        okk = lane_k_ok[ln, kk] and lo_u[j] <= x <= hi_u[j] and lo_c[i] <= v <= hi_c[i]
                        Vok[n, s, ln, kk] = okk
                        anyk = anyk or okk
                    if not anyk:
                        good = False
                ok[n, s] = good
        # the options the numpy path can use: every pose's solution in its slot within the limits
        for s in range(S):
            usable_slot[s] = need[s]
            for n in range(N):
                usable_slot[s] = usable_slot[s] and ok[n, s]
        for n in range(N):
            for i in range(3):
                p[i] = pn[n, i]
                for j in range(3):
                    R[i, j] = Rn[n, i, j]
            for s in range(S):
                if not ok[n, s]:
                    # outside the limits by more than EDGE (else flagged above): whatever the FK check, label and
                    # manipulability of this solution, the numpy path cannot use it either (its closed form's
                    # solution is this one to rounding, away from the flagged edges), so they are not computed
                    continue
                # FK check, branch label, manipulability of this usable solution
                for j in range(nv):
                    qs[j] = u[n, s, j]
                _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, qs, o, z, Rt, pt, w_fk)
                if planar:
                    dp = math.sqrt((pt[0] - p[0]) ** 2 + (pt[1] - p[1]) ** 2)
                    angle = 0.0
                else:
                    dp = math.sqrt((pt[0] - p[0]) ** 2 + (pt[1] - p[1]) ** 2 + (pt[2] - p[2]) ** 2)
                    # the angle of Rt^T R from its skew part and trace (accurate near 0, as pose_errors)
                    tr = 0.0
                    for i in range(3):
                        for j in range(3):
                            tr += Rt[i, j] * R[i, j]
                    e21 = Rt[0, 2] * R[0, 1] + Rt[1, 2] * R[1, 1] + Rt[2, 2] * R[2, 1]
                    e12 = Rt[0, 1] * R[0, 2] + Rt[1, 1] * R[1, 2] + Rt[2, 1] * R[2, 2]
                    e02 = Rt[0, 0] * R[0, 2] + Rt[1, 0] * R[1, 2] + Rt[2, 0] * R[2, 2]
                    e20 = Rt[0, 2] * R[0, 0] + Rt[1, 2] * R[1, 0] + Rt[2, 2] * R[2, 0]
                    e10 = Rt[0, 1] * R[0, 0] + Rt[1, 1] * R[1, 0] + Rt[2, 1] * R[2, 0]
                    e01 = Rt[0, 0] * R[0, 1] + Rt[1, 0] * R[1, 1] + Rt[2, 0] * R[2, 1]
                    sa = math.sqrt((e21 - e12) ** 2 + (e02 - e20) ** 2 + (e10 - e01) ** 2) / 2.0
                    angle = math.atan2(sa, min(max((tr - 1.0) / 2.0, -1.0), 1.0))
                if dp > CHECK_MARGIN * POSITION_TOL or angle > CHECK_MARGIN * ROTATION_TOL:
                    flag = True  # the numpy path polishes or drops it
                # the label (its wraps do not change sin or the frames: read from the solver's values)
                lab = 0
                for t in range(nt):
                    a, bj, c = tests[t, 1], tests[t, 2], tests[t, 3]
                    if tests[t, 0] == 0:
                        v = math.sin(u[n, s, a])
                        scale = 1.0
                    else:
                        if tests[t, 0] == 1:
                            v1x, v1y, v1z = o[c, 0] - o[a, 0], o[c, 1] - o[a, 1], o[c, 2] - o[a, 2]
                            v2x, v2y, v2z = z[a, 0], z[a, 1], z[a, 2]
                            v3x, v3y, v3z = z[bj, 0], z[bj, 1], z[bj, 2]
                        else:
                            v1x, v1y, v1z = o[bj, 0] - o[a, 0], o[bj, 1] - o[a, 1], o[bj, 2] - o[a, 2]
                            v2x, v2y, v2z = o[c, 0] - o[bj, 0], o[c, 1] - o[bj, 1], o[c, 2] - o[bj, 2]
                            v3x, v3y, v3z = z[a, 0], z[a, 1], z[a, 2]
                        v = (
                            (v1y * v2z - v1z * v2y) * v3x
                            + (v1z * v2x - v1x * v2z) * v3y
                            + (v1x * v2y - v1y * v2x) * v3z
                        )
                        scale = reach * reach
                    if abs(v) <= 1e-9 * scale:
                        flag = True
                    lab = 2 * lab + (1 if v < 0 else 0)
                if lab != label_map[s]:
                    flag = True
                if not usable_slot[s]:
                    # the numpy path settles a singular pose of an option it can use only (an option with a pose
                    # out of the limits is unreachable whatever the others' manipulability)
                    continue
                for j in range(nv):
                    if revolute[j]:
                        cx = z[j, 1] * (pt[2] - o[j, 2]) - z[j, 2] * (pt[1] - o[j, 1])
                        cy = z[j, 2] * (pt[0] - o[j, 0]) - z[j, 0] * (pt[2] - o[j, 2])
                        cz = z[j, 0] * (pt[1] - o[j, 1]) - z[j, 1] * (pt[0] - o[j, 0])
                        J[0, j], J[1, j], J[2, j] = cx, cy, cz
                        J[3, j], J[4, j], J[5, j] = z[j, 0], z[j, 1], z[j, 2]
                    else:
                        J[0, j], J[1, j], J[2, j] = z[j, 0], z[j, 1], z[j, 2]
                        J[3, j], J[4, j], J[5, j] = 0.0, 0.0, 0.0
                    if j >= tip_joint:
                        for i in range(6):
                            J[i, j] = 0.0
                if planar:
                    wm = abs(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0])
                else:
                    wm = abs(_det(J))
                if wm < SINGULAR_MARGIN * w_singular:
                    flag = True  # the numpy path settles singular poses
        # per option: one slot per pose; per lane the least motions, reached by one shift sequence?
        best = np.inf
        for bo in range(B):
            s = option_slots[bo]
            usable = True
            for n in range(N):
                if not ok[n, s]:
                    usable = False
            if not usable:
                out_times[mb, bo] = np.inf
                continue
            for ln in range(L):
                for mv in range(nm):
                    a, bb = starts[mv], ends[mv]
                    d = np.inf
                    for ka in range(Kk):
                        if not Vok[a, s, ln, ka]:
                            continue
                        for kb in range(Kk):
                            if Vok[bb, s, ln, kb]:
                                d = min(d, abs(V[bb, s, ln, kb] - V[a, s, ln, ka]))
                    dmin[mv] = d * (1.0 + 1e-12) + 1e-300
                    dl[ln, mv] = d
                # a shift sequence within the least motions of every move (moves: a chain 0-1-...-N-1 [-0])
                found = False
                for k0 in range(Kk):
                    if found:
                        break
                    if not Vok[0, s, ln, k0]:
                        continue
                    for kk in range(Kk):
                        reachk[0, kk] = kk == k0
                    for n in range(1, N):
                        for kb in range(Kk):
                            reachk[n, kb] = False
                            if not Vok[n, s, ln, kb]:
                                continue
                            for ka in range(Kk):
                                if reachk[n - 1, ka] and abs(V[n, s, ln, kb] - V[n - 1, s, ln, ka]) <= dmin[n - 1]:
                                    reachk[n, kb] = True
                                    back[n, kb] = ka
                                    break
                    for kl in range(Kk):
                        if not reachk[N - 1, kl]:
                            continue
                        if cycle and not abs(V[0, s, ln, k0] - V[N - 1, s, ln, kl]) <= dmin[nm - 1]:
                            continue
                        kk = kl
                        for n in range(N - 1, 0, -1):
                            shift[n, ln] = kk
                            kk = back[n, kk]
                        shift[0, ln] = k0
                        found = True
                        break
                failed[ln] = not found  # a lane that winds: chosen below by the true-cost programme
            nf = 0
            for ln in range(L):
                if failed[ln]:
                    nf += 1
            if nf > MAX_JOINT_LANES:
                flag = True  # the numpy path's dynamic programme over every combination
            elif nf > 0:
                _failed_lanes_dp(
                    s, nf, failed, V, Vok, Q, dl, lane_ctrl, is_lane_ctrl, accel, starts, ends, cycle, shift
                )
            total = 0.0
            for n in range(N):
                for j in range(nv):
                    qb[n, j] = u[n, s, j]
                for ln in range(L):
                    qb[n, lane_joint[ln]] += TWO_PI * lane_k[ln, shift[n, ln]]
                for j in range(nv):
                    qopt[bo, n, j] = qb[n, j]
            for mv in range(nm):
                a, bb = starts[mv], ends[mv]
                tm = 0.0
                for i in range(nv):
                    dq = 0.0
                    for j in range(nv):
                        dq += C[i, j] * qb[bb, j] - C[i, j] * qb[a, j]
                    tm = max(tm, 2.0 * math.sqrt(abs(dq) / accel[i]))
                total += tm
            total += nm * overhead
            out_times[mb, bo] = total
            best = min(best, total)
        pick = -1
        if best < np.inf:
            for bo in range(B):
                if out_times[mb, bo] <= best * (1 + 1e-9):
                    pick = bo
                    break
        out_pick[mb] = pick
        for mv in range(nm):
            out_move[mb, mv] = np.inf
            out_lim[mb, mv] = -1
        if pick >= 0:
            for mv in range(nm):
                a, bb = starts[mv], ends[mv]
                tm = -1.0
                li = -1
                for i in range(nv):
                    qa = 0.0
                    qbb = 0.0
                    for j in range(nv):
                        qa += C[i, j] * qopt[pick, a, j]
                        qbb += C[i, j] * qopt[pick, bb, j]
                    t = 2.0 * math.sqrt(abs(qbb - qa) / accel[i])
                    if t > tm:
                        tm = t
                        li = i
                out_move[mb, mv] = tm + overhead
                out_lim[mb, mv] = li
        if out_q is not None and out_q.shape[0] > 0:  # each option's configurations (the cell's collision checks)
            for bo in range(B):
                for n in range(N):
                    for j in range(nv):
                        out_q[mb, bo, n, j] = qopt[bo, n, j]
        if out_reach is not None:
            out_reach[mb] = 0
            if pick < 0 and not flag:
                # no option: the status is ``joint limit`` where every pose has an IK solution (limits aside); a
                # pose without any (most unreachable cells of a map) decides it here, without the call's cost
                r = 1
                for n in range(N):
                    any_valid = False
                    for s in range(S):
                        any_valid = any_valid or valid[n, s]
                    if not any_valid:
                        r = 0
                if r == 1 and B > 1:
                    r = _ik_reach(
                        valid, ok, u, True, Rn, pn, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p,
                        planar, qs, R, p, o, z, Rt, pt, w_fk,
                    )  # fmt: skip
                if r < 0:
                    flag = True
                else:
                    out_reach[mb] = r
        out_flag[mb] = 1 if flag else 0
