"""Compiled kernels of the redundancy optimization (numba): SRS solutions, grid DP, polish, per base.

The arithmetic is that of :func:`robot_placement.ik.srs.solve_srs_at` (Shimizu's closed form, Paden-Kahan
subproblems) and of the stages described in :mod:`robot_placement.evaluation.redundancy`, written per scalar with
3-vectors and 3x3 matrices as tuples (no allocation per solution): one call handles every base, pose,
option and candidate. Time models of the trapezoid family (``paper``, ``trapezoid``, ``fanuc``: per joint
``t = 2 sqrt(d / a)`` for ``d <= d_v`` else ``d / v + v / a``, ``v = inf`` for ``paper``) are evaluated here;
a move's constant overhead does not change the optimal arm angles and is left out of F.

Compiled on first use and cached on disk (numba's ``cache=True``); ``import robot_placement`` does not
import numba.

Above 500 lines on purpose: numba caches a module's kernels together, and these call each other (one
compiled unit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = float(np.finfo(float).eps)
TWO_PI = 2.0 * math.pi
LIMIT_TOL = 1e-9  # [rad] as the IK's and the wraps' limit tolerance
NEWTON_STEPS = 5
NEWTON_DONE = 1e-13
OFFSETS = (0.0, -1.0, 1.0, -0.5, 0.5)  # the polish lattice (centre first: ties keep it)
STEPS = (4.0, 2.0, 1.0, 0.5, 0.25)  # the valley step's trial lengths, in units of the span
SHRINK = 4.0
FD_EPS = 1e-7  # [rad] forward difference of dq/dpsi

# -- 3-vectors and 3x3 matrices (row-major 9-tuples) --------------------------------------------------


@njit(cache=True, inline="always")
def _v(A, i):
    return (A[i, 0], A[i, 1], A[i, 2])


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always")
def _mv(A, x):
    return (
        A[0] * x[0] + A[1] * x[1] + A[2] * x[2],
        A[3] * x[0] + A[4] * x[1] + A[5] * x[2],
        A[6] * x[0] + A[7] * x[1] + A[8] * x[2],
    )


@njit(cache=True, inline="always")
def _mtv(A, x):
    return (
        A[0] * x[0] + A[3] * x[1] + A[6] * x[2],
        A[1] * x[0] + A[4] * x[1] + A[7] * x[2],
        A[2] * x[0] + A[5] * x[1] + A[8] * x[2],
    )


@njit(cache=True)
def _mm(A, B):
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6],
        A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6],
        A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6],
        A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )


@njit(cache=True)
def _mtm(A, B):
    """A^T B."""
    return (
        A[0] * B[0] + A[3] * B[3] + A[6] * B[6],
        A[0] * B[1] + A[3] * B[4] + A[6] * B[7],
        A[0] * B[2] + A[3] * B[5] + A[6] * B[8],
        A[1] * B[0] + A[4] * B[3] + A[7] * B[6],
        A[1] * B[1] + A[4] * B[4] + A[7] * B[7],
        A[1] * B[2] + A[4] * B[5] + A[7] * B[8],
        A[2] * B[0] + A[5] * B[3] + A[8] * B[6],
        A[2] * B[1] + A[5] * B[4] + A[8] * B[7],
        A[2] * B[2] + A[5] * B[5] + A[8] * B[8],
    )


@njit(cache=True)
def _mmt(A, B):
    """A B^T."""
    return (
        A[0] * B[0] + A[1] * B[1] + A[2] * B[2],
        A[0] * B[3] + A[1] * B[4] + A[2] * B[5],
        A[0] * B[6] + A[1] * B[7] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[1] + A[5] * B[2],
        A[3] * B[3] + A[4] * B[4] + A[5] * B[5],
        A[3] * B[6] + A[4] * B[7] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[1] + A[8] * B[2],
        A[6] * B[3] + A[7] * B[4] + A[8] * B[5],
        A[6] * B[6] + A[7] * B[7] + A[8] * B[8],
    )


@njit(cache=True)
def _rot(w, t):
    """Rodrigues: exp(w^ t) = c I + s w^ + (1 - c) w w^T, w a unit 3-tuple."""
    return _rotcs(w, math.cos(t), math.sin(t))


@njit(cache=True)
def _rotcs(w, c, s):
    """Rodrigues from c = cos(t), s = sin(t)."""
    k = 1.0 - c
    x, y, z = w[0], w[1], w[2]
    return (
        c + k * x * x,
        k * x * y - s * z,
        k * x * z + s * y,
        k * x * y + s * z,
        c + k * y * y,
        k * y * z - s * x,
        k * x * z - s * y,
        k * y * z + s * x,
        c + k * z * z,
    )


@njit(cache=True)
def _m(A):
    """A (3, 3) array as a 9-tuple."""
    return (A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2])


@njit(cache=True)
def wrap(x):
    """``pi - mod(pi - x, 2 pi)``: (-pi, pi], as :func:`robot_placement.kinematics.wrap_angles`."""
    y = math.pi - x
    if y < 0.0 or y >= TWO_PI:
        y = y - TWO_PI * math.floor(y / TWO_PI)
        if y >= TWO_PI:
            y -= TWO_PI
    return math.pi - y


# -- subproblems --------------------------------------------------------------------------------------


@njit(cache=True)
def _sp1(w, p, q):
    """Paden-Kahan 1: theta with exp(w^ theta) p = q, and its cosine and sine (from the atan2 arguments)."""
    pp = _sub(p, _scale(_dot(p, w), w))
    qq = _sub(q, _scale(_dot(q, w), w))
    y, x = _dot(w, _cross(pp, qq)), _dot(pp, qq)
    r = math.sqrt(x * x + y * y)
    if r > 0.0:
        return math.atan2(y, x), x / r, y / r
    return math.atan2(y, x), 1.0, 0.0


@njit(cache=True)
def _sp2(w1, w2, p, q, sign):
    """Paden-Kahan 2: exp(w1^ t1) exp(w2^ t2) p = q, the root of the given sign: ((t1, c1, s1), (t2, c2, s2), ok)."""
    k = _dot(w1, w2)
    n = _cross(w1, w2)
    n2 = _dot(n, n)
    wp, wq = _dot(p, w2), _dot(q, w1)
    alpha = (k * wp - wq) / (k * k - 1.0)
    beta = (k * wq - wp) / (k * k - 1.0)
    pp = _dot(p, p)
    g2 = (pp - alpha * alpha - beta * beta - 2.0 * alpha * beta * k) / n2
    ok = g2 >= -1e-12 * max(pp, 1e-300)
    g = sign * math.sqrt(max(g2, 0.0))
    c = _add(_add(_scale(alpha, w1), _scale(beta, w2)), _scale(g, n))
    return _sp1(w1, c, q), _sp1(w2, p, c), ok


# -- the Panda's closed form (ik/panda.py, He & Liu 2021; q7 as the parameter) ---------------------------
# geometry (panda_geometry_arrays): Z (7, 3) axes; P (11, 3) rows P_1..P_7 (axis points), S, W, p0, e3; R0 (3, 3);
# sc = (0, 0, 0, 0, 0, PANDA, K, rho, phi) (len(sc) > 5 tells the Panda from an SRS arm; sc[4] = 0: no Newton steps)
# per pose: pre = R R0^T (9, row-major), p (3), ..., pre[17] ok
PANDA = 1.0


@njit(cache=True)
def panda_setup(R0, R, p, pre):
    """The pose's R R0^T and p (the rest of He & Liu's steps depends on q7)."""
    ok = True
    for i in range(3):
        for j in range(3):
            ok = ok and math.isfinite(R[i, j])
        ok = ok and math.isfinite(p[i])
    RT = _mmt(_m(R), _m(R0))
    for i in range(9):
        pre[i] = RT[i]
    for i in range(3):
        pre[9 + i] = p[i]
    pre[17] = 1.0 if ok else 0.0


@njit(cache=True)
def panda_solve(Z, P, sc, pre, q7, fam, u):
    """Solution ``fam`` (slot ``4 i_shoulder + 2 i_elbow + i_wrist``) at joint 7's value q7 into u (7,):
    :func:`robot_placement.ik.panda.solve_panda_at`, per scalar. True where the geometry admits it."""
    if pre[17] == 0.0:
        return False
    ss = -1.0 if fam & 4 else 1.0
    se = -1.0 if fam & 2 else 1.0
    sw = -1.0 if fam & 1 else 1.0
    K, rho, phi = sc[6], sc[7], sc[8]
    z1, z2, z3, z4, z5, z6, z7 = _v(Z, 0), _v(Z, 1), _v(Z, 2), _v(Z, 3), _v(Z, 4), _v(Z, 5), _v(Z, 6)
    P4, P7 = _v(P, 3), _v(P, 6)
    S, W, p0, e3 = _v(P, 7), _v(P, 8), _v(P, 9), _v(P, 10)
    RR0 = (pre[0], pre[1], pre[2], pre[3], pre[4], pre[5], pre[6], pre[7], pre[8])
    p = (pre[9], pre[10], pre[11])
    # 1. link 6: G = R R0^T R7^T, and the wrist point it carries
    R7 = _rot(z7, q7)
    G = _mmt(RR0, R7)
    w7 = _sub(_add(_mtv(R7, _sub(W, P7)), P7), p0)
    d = _sub(_add(_mv(RR0, w7), p), S)
    D2 = _dot(d, d)
    # 2. elbow: D^2 = K + 2 rho cos(u4 - phi)
    cos4 = (D2 - K) / (2.0 * rho)
    tol = 8.0 * _EPS * (1.0 + abs(K) / rho)
    if not (abs(cos4) <= 1.0 + tol and math.isfinite(cos4)):
        return False
    u4 = phi + se * math.acos(min(max(cos4, -1.0), 1.0))
    R4 = _rot(z4, u4)
    # 3. wrist: R5 R6 c = R4^T (P4 - S) + (W - P4), c = G^T d
    c = _mtv(G, d)
    y = _add(_mtv(R4, _sub(P4, S)), _sub(W, P4))
    r5, r6, ok_w = _sp2(z5, z6, c, y, sw)
    # 4. shoulder: R1 R2 R3 = M = G (R4 R5 R6)^T
    M = _mmt(G, _mm(_mm(R4, _rotcs(z5, r5[1], r5[2])), _rotcs(z6, r6[1], r6[2])))
    r1, r2, ok_s = _sp2(z1, z2, z3, _mv(M, z3), ss)
    R12 = _mm(_rotcs(z1, r1[1], r1[2]), _rotcs(z2, r2[1], r2[2]))
    u3 = _sp1(z3, e3, _mtv(R12, _mv(M, e3)))[0]
    u[0], u[1], u[2], u[3] = wrap(r1[0]), wrap(r2[0]), wrap(u3), wrap(u4)
    u[4], u[5], u[6] = wrap(r5[0]), wrap(r6[0]), wrap(q7)
    ok = ok_w and ok_s
    for j in range(7):
        ok = ok and math.isfinite(u[j])
    return ok


# -- the closed form ---------------------------------------------------------------------------------
# geometry: Z (7, 3) axes; P (5, 3) rows S, E0, W0, w_tip, e_local; R0 (3, 3); sc = (a, b, phi0, offset, polish)
# per pose: pre (29,) = W(3) C(3) rho v(3) r(3) s(3) D ok c4 s4, R R0^T (9, row-major)
PRE_SIZE = 29


@njit(cache=True)
def setup(Z, P, R0, sc, R, p, pre):
    """The pose's elbow circle (Shimizu: centre, radius, axis v, reference r, s = v x r) and elbow cosines."""
    if len(sc) > 5:  # the Panda (panda_geometry_arrays)
        panda_setup(R0, R, p, pre)
        return
    a, b = sc[0], sc[1]
    S = _v(P, 0)
    w_tip = _v(P, 3)
    Rm = _m(R)
    W = _add((p[0], p[1], p[2]), _mv(Rm, w_tip))
    d = _sub(W, S)
    D = math.sqrt(_dot(d, d))
    v = _scale(1.0 / max(D, 1e-300), d)
    eps = 8.0 * _EPS * (a + b) ** 2 + (8.0 * sc[3] * (a + b) if sc[4] > 0 else 0.0)
    f_out = (a + b) ** 2 - D * D
    f_in = D * D - (a - b) ** 2
    ok = f_out >= -eps and f_in >= -eps and D > 0 and math.isfinite(D)
    for i in range(3):
        for j in range(3):
            ok = ok and math.isfinite(R[i, j])
    cos_al = (a * a + D * D - b * b) / (2.0 * a * max(D, 1e-300))
    cos_al = min(max(cos_al, -1.0), 1.0)
    rho = a * math.sqrt(max(1.0 - cos_al * cos_al, 0.0))
    C = _add(S, _scale(a * cos_al, v))
    z1 = _v(Z, 0)
    r = _sub(z1, _scale(_dot(v, z1), v))
    if math.sqrt(_dot(r, r)) < 1e-12:  # wrist point on axis 1: a fixed direction perpendicular to it
        k = 0
        if abs(z1[1]) < abs(z1[k]):
            k = 1
        if abs(z1[2]) < abs(z1[k]):
            k = 2
        e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
        alt = _sub(e, _scale(_dot(e, z1), z1))
        r = _sub(alt, _scale(_dot(v, alt), v))
    r = _scale(1.0 / math.sqrt(_dot(r, r)), r)
    s = _cross(v, r)
    for i in range(3):
        pre[i], pre[3 + i], pre[7 + i], pre[10 + i], pre[13 + i] = W[i], C[i], v[i], r[i], s[i]
    pre[6], pre[16] = rho, D
    pre[17] = 1.0 if ok else 0.0
    pre[18] = (D * D - a * a - b * b) / (2.0 * a * b)
    pre[19] = math.sqrt(max(f_out, 0.0) * max(f_in, 0.0)) / (2.0 * a * b)
    RT = _mmt(Rm, _m(R0))
    for i in range(9):
        pre[20 + i] = RT[i]


@njit(cache=True)
def solve(Z, P, sc, pre, psi, fam, u):
    """Solution ``fam`` (0-7: shoulder, elbow, wrist bits, 1 for the - root) at arm angle psi into u (7,).

    Returns:
        True where the geometry admits it (on the nearest SRS geometry of a near-SRS arm).
    """
    if len(sc) > 5:  # the Panda: psi is joint 7's value
        return panda_solve(Z, P, sc, pre, psi, fam, u)
    if pre[17] == 0.0:
        return False
    ss = -1.0 if fam & 4 else 1.0
    se = -1.0 if fam & 2 else 1.0
    sw = -1.0 if fam & 1 else 1.0
    a = sc[0]
    S, E0, W0 = _v(P, 0), _v(P, 1), _v(P, 2)
    W = (pre[0], pre[1], pre[2])
    cp, sp = math.cos(psi), math.sin(psi)
    E = (
        pre[3] + pre[6] * (cp * pre[10] + sp * pre[13]),
        pre[4] + pre[6] * (cp * pre[11] + sp * pre[14]),
        pre[5] + pre[6] * (cp * pre[12] + sp * pre[15]),
    )
    # u4 = atan2(se s4, c4) - phi0, its cosine and sine by the difference formulas
    y4, x4 = se * pre[19], pre[18]
    r4 = math.sqrt(x4 * x4 + y4 * y4)
    c4, s4 = (x4 / r4, y4 / r4) if r4 > 0.0 else (1.0, 0.0)
    u4 = math.atan2(y4, x4) - sc[2]
    cph, sph = math.cos(sc[2]), math.sin(sc[2])
    c4, s4 = c4 * cph + s4 * sph, s4 * cph - c4 * sph
    z1, z2, z3, z4, z5, z6, z7 = _v(Z, 0), _v(Z, 1), _v(Z, 2), _v(Z, 3), _v(Z, 4), _v(Z, 5), _v(Z, 6)
    e_u = _scale(1.0 / a, _sub(E0, S))
    q = _scale(1.0 / a, _sub(E, S))
    r1, r2, ok1 = _sp2(z1, z2, e_u, q, ss)
    u1, u2 = r1[0], r2[0]
    R12 = _mm(_rotcs(z1, r1[1], r1[2]), _rotcs(z2, r2[1], r2[2]))
    R4 = _rotcs(z4, c4, s4)
    x = _mv(R4, _sub(W0, E0))
    y = _mtv(R12, _sub(W, E))
    r3 = _sp1(z3, x, y)
    u3 = r3[0]
    R14 = _mm(_mm(R12, _rotcs(z3, r3[1], r3[2])), R4)
    RT = (pre[20], pre[21], pre[22], pre[23], pre[24], pre[25], pre[26], pre[27], pre[28])
    Rw = _mtm(R14, RT)  # R1..4^T R R0^T
    return _wrist(z5, z6, z7, Rw, u1, u2, u3, u4, sw, ok1, u)


@njit(cache=True)
def _wrist(z5, z6, z7, Rw, u1, u2, u3, u4, sw, ok1, u):
    r5, r6, ok2 = _sp2(z5, z6, z7, _mv(Rw, z7), sw)
    u5, u6 = r5[0], r6[0]
    R56 = _mm(_rotcs(z5, r5[1], r5[2]), _rotcs(z6, r6[1], r6[2]))
    xr = _cross(z7, z6)
    xr = _scale(1.0 / math.sqrt(_dot(xr, xr)), xr)
    target = _mtv(R56, _mv(Rw, xr))
    u7 = _sp1(z7, xr, target)[0]
    u[0], u[1], u[2], u[3], u[4], u[5], u[6] = wrap(u1), wrap(u2), wrap(u3), wrap(u4), wrap(u5), wrap(u6), wrap(u7)
    ok = ok1 and ok2
    for j in range(7):
        ok = ok and math.isfinite(u[j])
    return ok


# -- near-SRS arms: Newton steps on the real chain ------------------------------------------------------
# chain: PR (7, 3, 3), Pp (7, 3) joint placements, AX (7, 3) joint axes, FR (3, 3), Fp (3,) the tip frame


@njit(cache=True)
def _fk(PR, Pp, AX, FR, Fp, e_local, u, Og, Zw):
    """Joint origins Og, axes Zw (7, 3); returns the tip (R 9-tuple, p) and the elbow point (fixed in joint 3)."""
    R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    p = (0.0, 0.0, 0.0)
    E = p
    for j in range(7):
        p = _add(p, _mv(R, _v(Pp, j)))
        R = _mm(R, _m(PR[j]))
        ax = _v(AX, j)
        z = _mv(R, ax)
        for i in range(3):
            Og[j, i], Zw[j, i] = p[i], z[i]
        R = _mm(R, _rot(ax, u[j]))
        if j == 2:
            E = _add(p, _mv(R, (e_local[0], e_local[1], e_local[2])))
    return _mm(R, _m(FR)), _add(p, _mv(R, (Fp[0], Fp[1], Fp[2]))), E


@njit(cache=True)
def _lin_solve(J, rhs, du):
    """J du = rhs (7 x 7) by Gaussian elimination with partial pivoting; False when a pivot is below 1e-14."""
    n = 7
    A = J.copy()
    b = rhs.copy()
    det = 1.0
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if piv != c:
            for k in range(n):
                A[c, k], A[piv, k] = A[piv, k], A[c, k]
            b[c], b[piv] = b[piv], b[c]
        det *= A[c, c]
        if A[c, c] == 0.0:
            return False
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            if f != 0.0:
                for k in range(c, n):
                    A[r, k] -= f * A[c, k]
                b[r] -= f * b[c]
    if not abs(det) > 1e-14:
        return False
    for c in range(n - 1, -1, -1):
        s = b[c]
        for k in range(c + 1, n):
            s -= A[c, k] * du[k]
        du[c] = s / A[c, c]
    return True


@njit(cache=True)
def newton(PR, Pp, AX, FR, Fp, P, R, p, pre, psi, u, work):
    """Newton steps on the real chain from u: pose(u) = (R, p) and psi(u) = psi (7 equations; Shimizu's angle
    with the elbow point fixed in joint 3's frame). work: (4, 7, 7) scratch. Returns False if u is not finite."""
    Og = work[0, :, :3]
    Zw = work[1, :, :3]
    J = work[2]
    rhs = work[3, 0]
    du = work[3, 1]
    S = _v(P, 0)
    r = (pre[10], pre[11], pre[12])
    s = (pre[13], pre[14], pre[15])
    Rm = _m(R)
    for _ in range(NEWTON_STEPS):
        Rt, pt, E = _fk(PR, Pp, AX, FR, Fp, P[4], u, Og, Zw)
        A = _mmt(Rm, Rt)
        e = _sub(E, S)
        x, y = _dot(e, r), _dot(e, s)
        rhs[0], rhs[1], rhs[2] = p[0] - pt[0], p[1] - pt[1], p[2] - pt[2]
        rhs[3], rhs[4], rhs[5] = 0.5 * (A[7] - A[5]), 0.5 * (A[2] - A[6]), 0.5 * (A[3] - A[1])
        rhs[6] = wrap(psi - math.atan2(y, x))
        big = 0.0
        for i in range(7):
            big = max(big, abs(rhs[i]))
        if not big > NEWTON_DONE:
            break
        den = max(x * x + y * y, 1e-300)
        gE = ((x * s[0] - y * r[0]) / den, (x * s[1] - y * r[1]) / den, (x * s[2] - y * r[2]) / den)
        for j in range(7):
            z = (Zw[j, 0], Zw[j, 1], Zw[j, 2])
            o = (Og[j, 0], Og[j, 1], Og[j, 2])
            lin = _cross(z, _sub(pt, o))
            for i in range(3):
                J[i, j] = lin[i]
                J[3 + i, j] = z[i]
            J[6, j] = _dot(_cross(z, _sub(E, o)), gE) if j < 3 else 0.0
        if not _lin_solve(J, rhs, du):
            break
        for j in range(7):
            u[j] += du[j]
    ok = True
    for j in range(7):
        u[j] = wrap(u[j])
        ok = ok and math.isfinite(u[j])
    return ok


# -- limits, branches, times -----------------------------------------------------------------------------
# robot: Cm (7, 7) controller map, lo_u, hi_u (7,) URDF limits, lo_c, hi_c (7,) controller limits,
# sj (B, 4) the branch tests, most significant first: (kind, a, b, point), 0-based joints; kind 0: the sign of
# sin(u_a) (joint_sign), 1: (o_point - o_a) . (z_a x z_b) (shoulder), 2: ((o_b - o_a) x (o_point - o_b)) . z_a
# (elbow), o and z the joint origins and axes (robot.branches.branch_value)


@njit(cache=True)
def _branch_label(u, sj, chain):
    """The branch index of u (7,) (``RobotModel.branch_index``): the tests' signs, 1 for negative."""
    frames = False
    for t in range(sj.shape[0]):
        frames = frames or sj[t, 0] != 0
    Og = np.empty((7, 3))
    Zw = np.empty((7, 3))
    if frames:
        PR, Pp, AX, FR, Fp = chain
        _fk(PR, Pp, AX, FR, Fp, (0.0, 0.0, 0.0), u, Og, Zw)
    label = 0
    for t in range(sj.shape[0]):
        kind, a, b, c = sj[t, 0], sj[t, 1], sj[t, 2], sj[t, 3]
        if kind == 0:
            value = math.sin(u[a])
        elif kind == 1:
            value = _dot(_sub(_v(Og, c), _v(Og, a)), _cross(_v(Zw, a), _v(Zw, b)))
        else:
            value = _dot(_cross(_sub(_v(Og, b), _v(Og, a)), _sub(_v(Og, c), _v(Og, b))), _v(Zw, a))
        label = 2 * label + (1 if value < 0.0 else 0)
    return label


@njit(cache=True)
def usable(u, Cm, lo_u, hi_u, lo_c, hi_c, sj, Q, chain):
    """Controller angles Q of u and its branch label, or -1 outside the limits (a 2 pi shift into them is taken)."""
    for j in range(7):
        x = u[j]
        if x < lo_u[j] - LIMIT_TOL and x + TWO_PI <= hi_u[j] + LIMIT_TOL:
            x += TWO_PI
        elif x > hi_u[j] + LIMIT_TOL and x - TWO_PI >= lo_u[j] - LIMIT_TOL:
            x -= TWO_PI
        if not (x >= lo_u[j] - LIMIT_TOL and x <= hi_u[j] + LIMIT_TOL):
            return -1
        u[j] = x
    for i in range(7):
        acc = 0.0
        for j in range(7):
            acc += Cm[i, j] * u[j]
        if not (acc >= lo_c[i] - LIMIT_TOL and acc <= hi_c[i] + LIMIT_TOL):
            return -1
        Q[i] = acc
    return _branch_label(u, sj, chain)


@njit(cache=True, inline="always")
def joint_time(d, a, v, dv):
    """t(d) of the trapezoid family, d = |dq| [rad] -> [s] (v = dv = inf: eq. 1)."""
    if d <= dv:
        return 2.0 * math.sqrt(d / a)
    return d / v + v / a


@njit(cache=True, inline="always")
def joint_slope(dq, a, v, dv):
    """d t / d dq: sign(dq) / sqrt(a |dq|) below dv, sign(dq) / v above; 0 at dq = 0."""
    d = abs(dq)
    if d == 0.0:
        return 0.0
    sg = 1.0 if dq > 0 else -1.0
    if d <= dv:
        return sg / math.sqrt(a * d)
    return sg / v


@njit(cache=True)
def move_time(Qa, Qb, ta, tv, tdv):
    """max_i t_i(|Qb_i - Qa_i|) [s] (without the model's constant overhead).

    The joints below their d_v (eq. 1) are compared by ``d / a`` (t is monotonic in it): one square root a move.
    """
    r, t = 0.0, 0.0
    for i in range(7):
        d = abs(Qb[i] - Qa[i])
        if d <= tdv[i]:
            r = max(r, d / ta[i])
        else:
            t = max(t, d / tv[i] + tv[i] / ta[i])
    return max(2.0 * math.sqrt(r), t)


# -- dynamic programmes -------------------------------------------------------------------------------------


@njit(cache=True)
def _lattice_best(Qt, okt, cycle, ta, tv, tdv, L, states, Cl):
    """Best sequence over L states per pose (Qt (N, L, 7), okt (N, L)): its time (inf if none), states into (N,).

    Cl (N, L, L): scratch for the moves' time matrices. Ties keep the lower state (the centre first).
    """
    N = Qt.shape[0]
    nm = N if cycle else N - 1
    for m in range(nm):
        a, b = m, (m + 1) % N
        for x in range(L):
            for y in range(L):
                Cl[m, x, y] = move_time(Qt[a, x], Qt[b, y], ta, tv, tdv) if okt[a, x] and okt[b, y] else np.inf
    best = np.inf
    F = np.empty(L)
    Fn = np.empty(L)
    back = np.zeros((N, L), dtype=np.int64)
    n_starts = L if cycle else 1
    for s0 in range(n_starts):
        if cycle and not okt[0, s0]:
            continue
        for y in range(L):
            if cycle:
                F[y] = 0.0 if y == s0 else np.inf
            else:
                F[y] = 0.0 if okt[0, y] else np.inf
        for k in range(1, N):
            for y in range(L):
                bv, bx = np.inf, 0
                for x in range(L):
                    c = F[x] + Cl[k - 1, x, y]
                    if c < bv:
                        bv, bx = c, x
                Fn[y] = bv
                back[k, y] = bx
            for y in range(L):
                F[y] = Fn[y]
        last, tot = -1, np.inf
        for x in range(L):
            c = F[x] + (Cl[N - 1, x, s0] if cycle else 0.0)
            if c < tot:
                tot, last = c, x
        if last >= 0 and tot < best:
            best = tot
            states[N - 1] = last
            for k in range(N - 1, 0, -1):
                states[k - 1] = back[k, states[k]]
            if cycle:
                states[0] = s0
    return best


@njit(cache=True)
def _sequence_time(Q, cycle, ta, tv, tdv):
    """F of one configuration per pose, Q (N, 7)."""
    N = Q.shape[0]
    t = 0.0
    for k in range(N - 1):
        t += move_time(Q[k], Q[k + 1], ta, tv, tdv)
    if cycle:
        t += move_time(Q[N - 1], Q[0], ta, tv, tdv)
    return t


# -- one pose at one arm angle ----------------------------------------------------------------------------
# geo = (Z, P, R0, sc), chain = (PR, Pp, AX, FR, Fp), lim = (Cm, lo_u, hi_u, lo_c, hi_c, sj), tim = (ta, tv, tdv)


@njit(cache=True)
def _at(geo, chain, lim, R, p, pre, psi, fam, label, exact, u, Q, work):
    """Solution ``fam`` at psi (on the real chain when ``exact`` and the arm is near-SRS): usable on ``label``
    (-1: any)? Fills u (7,) and its controller angles Q (7,)."""
    Z, P, _, sc = geo
    if not solve(Z, P, sc, pre, psi, fam, u):
        return False
    if exact and sc[4] > 0:
        PR, Pp, AX, FR, Fp = chain
        if not newton(PR, Pp, AX, FR, Fp, P, R, p, pre, psi, u, work):
            return False
    Cm, lo_u, hi_u, lo_c, hi_c, sj = lim
    lab = usable(u, Cm, lo_u, hi_u, lo_c, hi_c, sj, Q, chain)
    return lab >= 0 and (label < 0 or lab == label)


@njit(cache=True)
def _all_at(geo, chain, lim, tim, TR, Tp, PRE, psi, fam, label, exact, cycle, U, Qs, work):
    """F of the poses' solutions fam (N,) at psi (N,) (inf where one is not usable); U, Qs (N, 7) filled."""
    N = len(psi)
    for k in range(N):
        if not _at(geo, chain, lim, TR[k], Tp[k], PRE[k], psi[k], fam[k], label, exact, U[k], Qs[k], work):
            return np.inf
    ta, tv, tdv = tim
    return _sequence_time(Qs, cycle, ta, tv, tdv)


# -- the polish ------------------------------------------------------------------------------------------------


@njit(cache=True)
def _valley(geo, chain, lim, tim, TR, Tp, PRE, psi, fam, label, exact, cycle, h, F0, gain, fw_steps, U, Qs, work):
    """A step along the valley of F's kinks (``evaluation.redundancy._valley_step``); psi updated in place.

    The joints within a step h of their move's slowest give F's h-subdifferential ``sum_m conv{grad t_i,m}``
    (``dt_i/dpsi_k = t_i'(dq_i) dq_i/dpsi_k``, ``dq/dpsi`` by a forward difference); its least-norm element
    g (Frank-Wolfe on each move's simplex) gives the steepest descent ``d = -g``, tried at ``h {4, 2, 1, 1/2,
    1/4}`` (max norm). Returns the new F (F0 where no step lowers it).
    """
    ta, tv, tdv = tim
    N = len(psi)
    nm = N if cycle else N - 1
    Q0 = np.empty((N, 7))
    Qd = np.empty((N, 7))
    for k in range(N):
        if not _at(geo, chain, lim, TR[k], Tp[k], PRE[k], psi[k], fam[k], label, exact, U[k], Q0[k], work):
            return F0
        if not _at(geo, chain, lim, TR[k], Tp[k], PRE[k], psi[k] + FD_EPS, fam[k], label, exact, U[k], Qd[k], work):
            return F0
        for i in range(7):
            d = Qd[k, i] - Q0[k, i]
            # a 2 pi shift into the limits between the two: not a derivative
            if abs(d) > math.pi:
                return F0
            Qd[k, i] = d / FD_EPS
    G = np.zeros((nm, 7, N))
    mask = np.zeros((nm, 7), dtype=np.bool_)
    for m in range(nm):
        a, b = m, (m + 1) % N
        t = np.empty(7)
        top = 0
        for i in range(7):
            dq = Q0[b, i] - Q0[a, i]
            t[i] = joint_time(abs(dq), ta[i], tv[i], tdv[i])
            sl = joint_slope(dq, ta[i], tv[i], tdv[i])
            G[m, i, b] += sl * Qd[b, i]
            G[m, i, a] -= sl * Qd[a, i]
            if t[i] > t[top]:
                top = i
        gtop = 0.0
        for n in range(N):
            gtop += abs(G[m, top, n])
        for i in range(7):
            gi = 0.0
            for n in range(N):
                gi += abs(G[m, i, n])
            mask[m, i] = (t[top] - t[i] <= h * (gi + gtop)) or i == top
    lam = np.zeros((nm, 7))
    g = np.zeros(N)
    for m in range(nm):
        for i in range(7):
            if mask[m, i]:
                lam[m, i] = 1.0
                for n in range(N):
                    g[n] += G[m, i, n]
                break
    v = np.empty(N)
    vert = np.empty(nm, dtype=np.int64)
    for _ in range(fw_steps):
        for n in range(N):
            v[n] = 0.0
        for m in range(nm):
            best, bi = np.inf, 0
            for i in range(7):
                if mask[m, i]:
                    sc_ = 0.0
                    for n in range(N):
                        sc_ += G[m, i, n] * g[n]
                    if sc_ < best:
                        best, bi = sc_, i
            vert[m] = bi
            for n in range(N):
                v[n] += G[m, bi, n]
        num, den = 0.0, 0.0
        for n in range(N):
            D = v[n] - g[n]
            num -= g[n] * D
            den += D * D
        gam = min(max(num / (den if den > 0 else 1.0), 0.0), 1.0)
        for m in range(nm):
            for i in range(7):
                lam[m, i] *= 1.0 - gam
            lam[m, vert[m]] += gam
        for n in range(N):
            g[n] += gam * (v[n] - g[n])
    size = 0.0
    for n in range(N):
        size = max(size, abs(g[n]))
    if not (size > 0 and math.isfinite(size)):
        return F0
    trial = np.empty(N)
    best_F, best_s = np.inf, -1
    for si in range(len(STEPS)):
        for n in range(N):
            trial[n] = psi[n] - g[n] / size * h * STEPS[si]
        F = _all_at(geo, chain, lim, tim, TR, Tp, PRE, trial, fam, label, exact, cycle, U, Qs, work)
        if F < best_F:
            best_F, best_s = F, si
    if best_s >= 0 and best_F < F0 * (1.0 - gain):
        for n in range(N):
            psi[n] = psi[n] - g[n] / size * h * STEPS[best_s]
        return best_F
    return F0


@njit(cache=True)
def polish(
    geo, chain, lim, tim, TR, Tp, PRE, psi, fam, label, cycle, h0, h_stop, gain, exact_span, max_levels, fw_steps
):
    """The arm angles psi (N,) of one candidate refined in place on its families (module
    ``evaluation.redundancy``, stage 2): the product lattice ``psi_k + h OFFSETS`` (its best point by a
    dynamic programme), else a valley step, else the span h shrinks 4x, from h0 until it is below ``h_stop``;
    a level counts as a descent only where it lowers F by more than the fraction ``gain``.
    Near-SRS arms: the real chain below a span of ``exact_span``.

    Returns:
        the last F (inf if the lattice found nothing), the span reached (a later call goes on from there) and the
        number of levels.
    """
    N = len(psi)
    L = len(OFFSETS)
    ta, tv, tdv = tim
    polished = geo[3][4] > 0
    Qt = np.empty((N, L, 7))
    okt = np.zeros((N, L), dtype=np.bool_)
    u = np.empty(7)
    U = np.empty((N, 7))
    Qs = np.empty((N, 7))
    work = np.zeros((4, 7, 7))
    states = np.zeros(N, dtype=np.int64)
    Cl = np.empty((N, L, L))
    known = False  # the centre's solutions are in the last lattice, at states
    h = h0
    prev = np.inf
    exact_prev = False
    levels = 0
    for _ in range(max_levels):
        levels += 1
        exact = polished and h <= exact_span
        for k in range(N):
            # the centre is the last level's chosen point, solved already (on the same model)
            reuse = known and exact == exact_prev
            if reuse and states[k] != 0:
                okt[k, 0] = okt[k, states[k]]
                for i in range(7):
                    Qt[k, 0, i] = Qt[k, states[k], i]
            for li in range(1 if reuse else 0, L):
                x = psi[k] + h * OFFSETS[li]
                okt[k, li] = _at(geo, chain, lim, TR[k], Tp[k], PRE[k], x, fam[k], label, exact, u, Qt[k, li], work)
        total = _lattice_best(Qt, okt, cycle, ta, tv, tdv, L, states, Cl)
        if not total < np.inf:  # no usable lattice point (not even the centre): psi stays
            break
        for k in range(N):
            psi[k] = psi[k] + h * OFFSETS[states[k]]
        improved = total < prev * (1.0 - gain) or exact != exact_prev
        known = True
        if not improved:
            F = _valley(
                geo, chain, lim, tim, TR, Tp, PRE, psi, fam, label, exact, cycle, h, total, gain, fw_steps, U, Qs, work
            )
            improved = F < total
            known = not improved
            total = F
        if not improved:
            h /= SHRINK
        prev, exact_prev = total, exact
        if h < h_stop:
            break
    return prev, h, levels


@njit(cache=True)
def grid_solutions(geo, TR, Tp, n_psi, U, OK):
    """The 8 solutions at ``psi_i = -pi + 2 pi (i + 1/2) / n_psi`` of targets (n, 3, 3), (n, 3): U (n, 8 n_psi, 7)
    (slot ``8 i + f``; 0 where none), OK (n, 8 n_psi); on the nearest SRS geometry of a near-SRS arm."""
    Z, P, R0, sc = geo
    pre = np.zeros(PRE_SIZE)
    for t in range(len(Tp)):
        setup(Z, P, R0, sc, TR[t], Tp[t], pre)
        for i in range(n_psi):
            x = -math.pi + TWO_PI * (i + 0.5) / n_psi
            for f in range(8):
                s = 8 * i + f
                OK[t, s] = solve(Z, P, sc, pre, x, f, U[t, s])
                if not OK[t, s]:
                    for j in range(7):
                        U[t, s, j] = 0.0


@njit(cache=True)
def grid_labels(U, OK, sj, chain, LAB):
    """The branch index (:func:`_branch_label`) of the slots U (n, S, 7) where OK (n, S), else -1, into LAB (n, S)."""
    u = np.empty(7)
    for t in range(U.shape[0]):
        for s in range(U.shape[1]):
            LAB[t, s] = -1
            if OK[t, s]:
                for j in range(7):
                    u[j] = U[t, s, j]
                LAB[t, s] = _branch_label(u, sj, chain)


@njit(cache=True)
def _violation(u, Cm, lo_u, hi_u, lo_c, hi_c):
    """How far u (7,) is outside the limits [rad]: the largest signed distance to a limit (negative inside), each
    joint turned by 2 pi where that brings it nearer its range (as :func:`usable`)."""
    x = np.empty(7)
    worst = -np.inf
    for j in range(7):
        v = u[j]
        best, xb = max(lo_u[j] - v, v - hi_u[j]), v
        for turn in (-TWO_PI, TWO_PI):
            d = max(lo_u[j] - v - turn, v + turn - hi_u[j])
            if d < best:
                best, xb = d, v + turn
        x[j] = xb
        worst = max(worst, best)
    for i in range(7):
        acc = 0.0
        for j in range(7):
            acc += Cm[i, j] * x[j]
        worst = max(worst, max(lo_c[i] - acc, acc - hi_c[i]))
    return worst


@njit(cache=True)
def window_probes(geo, lim, TR, Tp, n_psi, Ug, OKg, reach, iters, Ue, OKe, Pe, Fe):
    """In-limit windows of the arm angle between two grid samples, one probe each (the narrow windows of q7).

    A family's solution can be inside the joint limits on an interval of psi narrower than the grid's step, with
    both samples around it outside (a joint passing its limit and back, or one joint entering as another leaves):
    the grid does not see it. Searched: every pose, family and step whose two samples both have a solution and
    both are outside the limits by at most ``reach`` times the step (the distance a joint can come back over one
    step, radians of joint per radian of psi), and every step inside which the solution ends (the edge of its
    reach: the step is shrunk to where it exists by bisection, and searched whatever its sample's distance).
    The violation (:func:`_violation`, a maximum of smooth functions of psi) is minimized over the step by a
    golden-section search of ``iters`` levels; where it drops below zero the point becomes one more slot.

    Args:
        Ug, OKg: the grid (n, 8 n_psi, 7), (n, 8 n_psi) (:func:`grid_solutions`).
        Ue (n, S, 7), OKe (n, S), Pe (n, S), Fe (n, S): filled, the grid's slots first (S - 8 n_psi probes at most).

    Returns:
        the number of slots used, per target (n,).
    """
    Z, P, R0, sc = geo
    Cm, lo_u, hi_u, lo_c, hi_c, _ = lim
    n, G = Ug.shape[0], Ug.shape[1]
    S = Ue.shape[1]
    used = np.zeros(n, dtype=np.int64)
    pre = np.zeros(PRE_SIZE)
    u = np.empty(7)
    ua = np.empty(7)
    h = TWO_PI / n_psi
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    for t in range(n):
        for s in range(G):
            OKe[t, s] = OKg[t, s]
            Pe[t, s] = -math.pi + TWO_PI * (s // 8 + 0.5) / n_psi
            Fe[t, s] = s % 8
            for j in range(7):
                Ue[t, s, j] = Ug[t, s, j]
        c = G
        setup(Z, P, R0, sc, TR[t], Tp[t], pre)
        for i in range(n_psi):
            i2 = (i + 1) % n_psi
            for f in range(8):
                sa, sb = 8 * i + f, 8 * i2 + f
                oka, okb = OKg[t, sa], OKg[t, sb]
                if not (oka or okb) or c >= S:
                    continue
                a = -math.pi + TWO_PI * (i + 0.5) / n_psi
                b = a + h
                va = _violation(Ug[t, sa], Cm, lo_u, hi_u, lo_c, hi_c) if oka else np.inf
                vb = _violation(Ug[t, sb], Cm, lo_u, hi_u, lo_c, hi_c) if okb else np.inf
                if va <= 0.0 or vb <= 0.0:  # a sample in the limits: the grid has this window
                    continue
                if oka and okb:
                    if va + vb > 2.0 * reach * h:
                        continue
                else:
                    # the solution ends inside the step (the edge of its reach, where its joints move fastest in
                    # psi): the step shrunk to the part where it exists, by bisection
                    inside, outside = (a, b) if oka else (b, a)
                    for _ in range(iters):
                        mid = 0.5 * (inside + outside)
                        if solve(Z, P, sc, pre, mid, f, u):
                            inside = mid
                        else:
                            outside = mid
                    a, b = (a, inside) if oka else (inside, b)
                x1, x2 = b - gr * (b - a), a + gr * (b - a)
                f1 = _violation(u, Cm, lo_u, hi_u, lo_c, hi_c) if solve(Z, P, sc, pre, x1, f, u) else np.inf
                f2 = _violation(u, Cm, lo_u, hi_u, lo_c, hi_c) if solve(Z, P, sc, pre, x2, f, u) else np.inf
                found, best_x = False, 0.0
                for _ in range(iters):
                    if f1 < 0.0 or f2 < 0.0:
                        found, best_x = True, x1 if f1 <= f2 else x2
                        break
                    if f1 <= f2:
                        b, x2, f2 = x2, x1, f1
                        x1 = b - gr * (b - a)
                        f1 = _violation(u, Cm, lo_u, hi_u, lo_c, hi_c) if solve(Z, P, sc, pre, x1, f, u) else np.inf
                    else:
                        a, x1, f1 = x1, x2, f2
                        x2 = a + gr * (b - a)
                        f2 = _violation(u, Cm, lo_u, hi_u, lo_c, hi_c) if solve(Z, P, sc, pre, x2, f, u) else np.inf
                if not found and (f1 < 0.0 or f2 < 0.0):
                    found, best_x = True, x1 if f1 <= f2 else x2
                if found and solve(Z, P, sc, pre, best_x, f, ua):
                    OKe[t, c] = True
                    Pe[t, c] = wrap(best_x)
                    Fe[t, c] = f
                    for j in range(7):
                        Ue[t, c, j] = ua[j]
                    c += 1
        for s in range(c, S):
            OKe[t, s] = False
            Pe[t, s] = 0.0
            Fe[t, s] = 0
            for j in range(7):
                Ue[t, s, j] = 0.0
        used[t] = c
    return used


# -- the grid -------------------------------------------------------------------------------------------------


@njit(cache=True)
def _grid_option(
    Qg, LABg, opt, cycle, tim, margin, bb, n_psi, st, cnt, Cmat, V, costs, paths, back, cand_slots, Pk, Fk
):  # fmt: skip
    """Stage 1 for one option (a branch label, or -1 for mixed): exact DP over the grid's slots, then up to
    ``len(cand_slots)`` candidate sequences (the best, then the best ones 2 grid steps or more from those taken).

    A cycle's best sequence is found by branch and bound over pose 1's start slot: a backward pass gives each start
    a lower bound (the cheapest open path from it, closed to any slot of pose 1); starts are solved exactly (a
    forward pass each) in the order of their bound until it exceeds the best cycle found by ``bb`` (0: the best
    sequence exactly, and the candidates among the starts solved on the way).

    Returns:
        the number of candidates, their slots in cand_slots (C, N) and grid costs in the returned array's order.
    """
    ta, tv, tdv = tim
    N, S = LABg.shape
    for k in range(N):
        c = 0
        for s in range(S):
            if LABg[k, s] >= 0 and (opt < 0 or LABg[k, s] == opt):
                st[k, c] = s
                c += 1
        cnt[k] = c
        if c == 0:
            return 0, np.empty(0)
    nm = N if cycle else N - 1
    for m in range(nm):
        a, b = m, (m + 1) % N
        for x in range(cnt[a]):
            for y in range(cnt[b]):
                Cmat[m, x, y] = move_time(Qg[a, st[a, x]], Qg[b, st[b, y]], ta, tv, tdv)
    # backward pass: V[k, x] the cheapest rest of the chain from state x of pose k
    for x in range(cnt[N - 1]):
        if cycle:
            best = np.inf
            for y in range(cnt[0]):
                best = min(best, Cmat[N - 1, x, y])
            V[N - 1, x] = best
        else:
            V[N - 1, x] = 0.0
    for k in range(N - 2, -1, -1):
        for x in range(cnt[k]):
            best = np.inf
            for y in range(cnt[k + 1]):
                best = min(best, Cmat[k, x, y] + V[k + 1, y])
            V[k, x] = best
    K0 = cnt[0]
    order = np.argsort(V[0, :K0], kind="mergesort")
    for x in range(K0):
        costs[x] = np.inf
    best_cycle = np.inf
    F = np.empty(S)
    Fn = np.empty(S)
    for oi in range(K0):
        s0 = order[oi]
        if not (V[0, s0] < np.inf and V[0, s0] <= best_cycle * (1.0 + bb)):
            break
        # forward pass from s0
        if N == 1:
            costs[s0] = 0.0
            paths[s0, 0] = s0
            best_cycle = 0.0
            continue
        for y in range(cnt[1]):
            F[y] = Cmat[0, s0, y]
        for k in range(1, N - 1):
            for y in range(cnt[k + 1]):
                bv, bx = np.inf, 0
                for x in range(cnt[k]):
                    c = F[x] + Cmat[k, x, y]
                    if c < bv:
                        bv, bx = c, x
                Fn[y] = bv
                back[k + 1, y] = bx
            for y in range(cnt[k + 1]):
                F[y] = Fn[y]
        bv, last = np.inf, -1
        for x in range(cnt[N - 1]):
            c = F[x] + (Cmat[N - 1, x, s0] if cycle else 0.0)
            if c < bv:
                bv, last = c, x
        if last < 0:
            continue
        costs[s0] = bv
        paths[s0, N - 1] = last
        for k in range(N - 1, 1, -1):
            paths[s0, k - 1] = back[k, paths[s0, k]]
        paths[s0, 0] = s0
        best_cycle = min(best_cycle, bv)
    # candidates: distinct basins within the margin of the best
    C = cand_slots.shape[0]
    free = np.zeros(K0, dtype=np.bool_)
    for x in range(K0):
        free[x] = costs[x] < np.inf
    out_cost = np.empty(C)
    n = 0
    for _ in range(C):
        j, bv = -1, np.inf
        for x in range(K0):
            if free[x] and costs[x] <= best_cycle * (1.0 + margin) and costs[x] < bv:
                j, bv = x, costs[x]
        if j < 0:
            break
        for k in range(N):
            cand_slots[n, k] = st[k, paths[j, k]]
        out_cost[n] = bv
        n += 1
        for x in range(K0):
            if not free[x]:
                continue
            far = False
            for k in range(N):
                sa, sb = st[k, paths[x, k]], cand_slots[n - 1, k]
                # 2 grid steps or more apart (the grid's steps are multiples of 2 pi / n_psi; a probe's are not)
                step = abs(wrap(Pk[k, sa] - Pk[k, sb])) * n_psi / TWO_PI
                if Fk[k, sa] != Fk[k, sb] or step >= 1.5:
                    far = True
                    break
            free[x] = far
    return n, out_cost[:n]


@njit(cache=True)
def optimize_bases(
    geo, chain, lim, tim, TR, Tp, Ug, OKg, Pg, Fg, opts, n_psi, cycle, n_cand, tune, max_levels, fw_steps,
    out_psi, out_fam, out_u, out_F, out_grid, out_gcost, out_level,
):  # fmt: skip
    """Every base's options: each option's grid candidates (stage 1), their polish (stage 2, in two rounds),
    then the exact solutions at the polished arm angles (:mod:`robot_placement.evaluation.redundancy`).

    Rounds: the candidates of every option in ascending grid cost c are polished down to a span of ``h_coarse``
    (level 1) while ``c (1 - grid_gain) <= T_a``, ``T_a`` the least coarse time so far (an upper bound of the
    optimum; the first candidate is always polished); then every candidate polished so with a coarse time
    ``T_c (1 - fine_gain) <= T_a`` is polished on to ``psi_tol`` (level 2). ``grid_gain`` and ``fine_gain``
    bound the relative drop of a candidate's time from the grid to the end, and from the coarse round to the
    end: where they hold, a candidate left out cannot end below the best one polished. The others keep their
    grid (level 0) or coarse arm angles: their times are upper bounds.

    Args:
        TR, Tp: targets in the base frames (M, N, 3, 3), (M, N, 3).
        Ug, OKg: the grid, :func:`grid_solutions` of the targets, (M, N, S, 7) and (M, N, S), S >= 8 n_psi (the
            slots after the grid's are :func:`window_probes`); Pg (M, N, S), Fg (M, N, S): each slot's arm angle
            and family.
        opts: the options (O,): a branch label, or -1 for mixed.
        n_cand: candidates per option, at most.
        tune: (grid margin, mixed branch-and-bound margin, grid_gain, fine_gain, h_coarse, psi_tol,
            exact_span, gain).
        out_psi (M, O, C, N), out_fam (M, O, C, N), out_u (M, O, C, N, 7), out_F (M, O, C) (inf: none),
        out_grid (M, O), out_gcost (M, O, C) (each candidate's grid cost), out_level (M, O; 0 grid, 1 coarse,
        2 fine for the option's most refined candidate): filled.
    """
    margin, mixed_margin, grid_gain, fine_gain = tune[0], tune[1], tune[2], tune[3]
    h_coarse, psi_tol, exact_span, gain = tune[4], tune[5], tune[6], tune[7]
    Z, P, R0, sc = geo
    M, N = Tp.shape[0], Tp.shape[1]
    S = Ug.shape[2]
    n_opt = len(opts)
    PRE = np.zeros((N, PRE_SIZE))
    Cm, lo_u, hi_u, lo_c, hi_c, sj = lim
    Qg = np.zeros((N, S, 7))
    LABg = np.full((N, S), -1, dtype=np.int64)
    u = np.empty(7)
    work = np.zeros((4, 7, 7))
    st = np.zeros((N, S), dtype=np.int64)
    cnt = np.zeros(N, dtype=np.int64)
    Cmat = np.zeros((N, S, S))
    V = np.zeros((N, S))
    costs = np.zeros(S)
    paths = np.zeros((S, N), dtype=np.int64)
    back = np.zeros((N, S), dtype=np.int64)
    cand = np.zeros((n_cand, N), dtype=np.int64)
    slots = np.zeros((n_opt, n_cand, N), dtype=np.int64)
    ncand = np.zeros(n_opt, dtype=np.int64)
    gcost = np.full((n_opt, n_cand), np.inf)
    sp_psi = np.empty((n_opt, n_cand, N))
    sp_fam = np.zeros((n_opt, n_cand, N), dtype=np.int64)
    span = np.zeros((n_opt, n_cand))
    FA = np.full((n_opt, n_cand), np.inf)
    flat = np.empty(n_opt * n_cand)
    coarse = np.zeros((n_opt, n_cand), dtype=np.bool_)
    flat_o = np.zeros(n_opt * n_cand, dtype=np.int64)
    flat_j = np.zeros(n_opt * n_cand, dtype=np.int64)
    U = np.empty((N, 7))
    Qs = np.empty((N, 7))
    h0 = math.pi / n_psi
    for mb in range(M):
        for k in range(N):
            setup(Z, P, R0, sc, TR[mb, k], Tp[mb, k], PRE[k])
            for s in range(S):
                LABg[k, s] = -1
                if OKg[mb, k, s]:
                    for i in range(7):
                        u[i] = Ug[mb, k, s, i]
                    LABg[k, s] = usable(u, Cm, lo_u, hi_u, lo_c, hi_c, sj, Qg[k, s], chain)
        for o in range(n_opt):
            bb = mixed_margin if opts[o] < 0 else margin
            n, c = _grid_option(
                Qg, LABg, opts[o], cycle, tim, margin, bb, n_psi, st, cnt, Cmat, V, costs, paths, back, cand,
                Pg[mb], Fg[mb],
            )  # fmt: skip
            ncand[o] = n
            for j in range(n):
                gcost[o, j] = c[j]
                for k in range(N):
                    slots[o, j, k] = cand[j, k]
            out_grid[mb, o] = c[0] if n else np.inf
        # which candidates are refined how far (module docstring of evaluation.redundancy): a candidate is
        # polished while its lower bound (grid cost (1 - grid_gain), coarse time (1 - fine_gain)) is at most the
        # best coarse time found, an upper bound of the optimum; the candidates in ascending grid cost
        nc = 0
        for o in range(n_opt):
            out_level[mb, o] = 0
            for j in range(n_cand):
                out_F[mb, o, j] = np.inf
            for j in range(ncand[o]):
                for k in range(N):
                    sp_psi[o, j, k] = Pg[mb, k, slots[o, j, k]]
                    sp_fam[o, j, k] = Fg[mb, k, slots[o, j, k]]
                span[o, j] = h0
                FA[o, j] = gcost[o, j]
                out_gcost[mb, o, j] = gcost[o, j]
                coarse[o, j] = False
                flat[nc] = gcost[o, j]
                flat_o[nc], flat_j[nc] = o, j
                nc += 1
        order = np.argsort(flat[:nc], kind="mergesort")
        best_a = np.inf
        for r in range(nc):
            o, j = flat_o[order[r]], flat_j[order[r]]
            if not gcost[o, j] * (1.0 - grid_gain) <= best_a:
                break
            out_level[mb, o] = max(out_level[mb, o], 1)
            coarse[o, j] = True
            FA[o, j], span[o, j], _ = polish(
                geo,
                chain,
                lim,
                tim,
                TR[mb],
                Tp[mb],
                PRE,
                sp_psi[o, j],
                sp_fam[o, j],
                opts[o],
                cycle,
                h0,
                h_coarse,
                gain,
                exact_span,
                max_levels,
                fw_steps,
            )
            best_a = min(best_a, FA[o, j])
        for o in range(n_opt):
            if out_level[mb, o] == 0:
                continue
            for j in range(ncand[o]):
                if coarse[o, j] and FA[o, j] * (1.0 - fine_gain) <= best_a:
                    out_level[mb, o] = 2
                    polish(
                        geo,
                        chain,
                        lim,
                        tim,
                        TR[mb],
                        Tp[mb],
                        PRE,
                        sp_psi[o, j],
                        sp_fam[o, j],
                        opts[o],
                        cycle,
                        span[o, j],
                        psi_tol,
                        gain,
                        exact_span,
                        max_levels,
                        fw_steps,
                    )
        for o in range(n_opt):
            for j in range(ncand[o]):
                F = _all_at(
                    geo,
                    chain,
                    lim,
                    tim,
                    TR[mb],
                    Tp[mb],
                    PRE,
                    sp_psi[o, j],
                    sp_fam[o, j],
                    opts[o],
                    True,
                    cycle,
                    U,
                    Qs,
                    work,
                )
                out_F[mb, o, j] = F
                for k in range(N):
                    out_psi[mb, o, j, k] = sp_psi[o, j, k]
                    out_fam[mb, o, j, k] = sp_fam[o, j, k]
                    for i in range(7):
                        out_u[mb, o, j, k, i] = U[k, i]


@njit(cache=True)
def continue_polish(
    geo, chain, lim, tim, TR, Tp, psi, fam, cycle, h0, psi_tol, gain, exact_span, max_levels, fw_steps, U
):  # fmt: skip
    """One base's arm angles psi (N,) on fixed families fam (N,), polished in place from a span h0 down to psi_tol
    (:func:`polish`, any branch); U (N, 7) the solutions at the end, on the real chain.

    Returns:
        F at the end [s] (inf where a pose has no usable solution there).
    """
    Z, P, R0, sc = geo
    N = len(psi)
    PRE = np.zeros((N, PRE_SIZE))
    for k in range(N):
        setup(Z, P, R0, sc, TR[k], Tp[k], PRE[k])
    polish(geo, chain, lim, tim, TR, Tp, PRE, psi, fam, -1, cycle, h0, psi_tol, gain, exact_span, max_levels, fw_steps)
    Qs = np.empty((N, 7))
    work = np.zeros((4, 7, 7))
    return _all_at(geo, chain, lim, tim, TR, Tp, PRE, psi, fam, -1, True, cycle, U, Qs, work)
