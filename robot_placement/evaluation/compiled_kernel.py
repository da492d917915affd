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
launches safely). No module state is written.

Compiled on first use and cached on disk (``cache=True``); :mod:`.compiled` calls them (and notes on stderr
when compiling takes more than a second). ``import robot_placement`` does not import numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..ik import POSITION_TOL, ROTATION_TOL

EDGE = 1e-10  # [rad or -] a value this close to a decision boundary sends its base to the numpy path
SINGULAR_MARGIN = 1.01  # manipulability below this times the singular threshold: the numpy path settles it
CHECK_MARGIN = 1e-3  # FK errors must be below this fraction of the numpy path's tolerances
_EPS = float(np.finfo(float).eps)
TWO_PI = 2.0 * np.pi


@njit(cache=True, inline="always")
def _wrap(a):
    """``pi - mod(pi - a, 2 pi)``, then -pi -> pi: into (-pi, pi] (the numpy path's wrap of the IK's output)."""
    w = np.pi - ((np.pi - a) % TWO_PI)
    if w <= -np.pi:
        w += TWO_PI
    return w


@njit(cache=True)
def _opw(g, Re, pe_tip, u, valid, edge, w):
    """The 8 OPW solutions of one flange target (see :func:`robot_placement.ik.opw.solve_opw`, the same steps).

    Args:
        g: a1, a2, b, c1, c2, c3, c4, then offsets (6), signs (6), Rb (9), tb (3), Rf (9), tf (3).
        Re: the tip rotation in the robot base frame (3, 3); pe_tip: the tip position (3,) [m].
        u: out (8, 6) URDF values [rad]; valid: out (8,); edge: out (1,), 1 when near the reach edge.
        w: scratch (at least 36 values): views, no allocation per call.
    """
    a1, a2, b, c1, c2, c3, c4 = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    off = g[7:13]
    sg = g[13:19]
    Rb = g[19:28].reshape(3, 3)
    tb = g[28:31]
    Rf = g[31:40].reshape(3, 3)
    tf = g[40:43]
    # Re_opw = Rb^T R Rf^T; pe = Rb^T (p - tb) - Re_opw tf
    T = w[0:9].reshape(3, 3)
    for i in range(3):
        for j in range(3):
            T[i, j] = Re[i, 0] * Rf[j, 0] + Re[i, 1] * Rf[j, 1] + Re[i, 2] * Rf[j, 2]
    E = w[9:18].reshape(3, 3)
    for i in range(3):
        for j in range(3):
            E[i, j] = Rb[0, i] * T[0, j] + Rb[1, i] * T[1, j] + Rb[2, i] * T[2, j]
    c = w[18:21]
    for i in range(3):
        d0, d1, d2 = pe_tip[0] - tb[0], pe_tip[1] - tb[1], pe_tip[2] - tb[2]
        pe = d0 * Rb[0, i] + d1 * Rb[1, i] + d2 * Rb[2, i] - (E[i, 0] * tf[0] + E[i, 1] * tf[1] + E[i, 2] * tf[2])
        c[i] = pe - c4 * E[i, 2]
    cx0, cy0, cz0 = c[0], c[1], c[2]
    r2 = cx0 * cx0 + cy0 * cy0
    m2 = r2 - b * b
    lim_s = -8.0 * _EPS * (r2 + b * b)
    if abs(m2 - lim_s) <= EDGE * (r2 + b * b + 1e-300):
        edge[0] = 1
    ok_s = m2 >= lim_s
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
        if abs(f_out + lim_e) <= EDGE * (c2 + k) ** 2 or abs(f_in + lim_e) <= EDGE * (c2 + k) ** 2:
            edge[0] = 1
        ok_e = ok_s and f_out >= -lim_e and f_in >= -lim_e
        cos_b = min(max((s2 - c2 * c2 - k * k) / (2.0 * c2 * k), -1.0), 1.0)
        sb0 = math.sqrt(max(f_out, 0.0) * max(f_in, 0.0)) / (2.0 * c2 * k)
        c1_, s1_ = math.cos(th1), math.sin(th1)
        for iel in range(2):
            sin_b = sb0 if iel == 0 else -sb0
            beta = math.atan2(sin_b, cos_b)
            th3 = beta - psi3
            th2 = math.atan2(x, zz) - math.atan2(k * sin_b, c2 + k * cos_b)
            c23, s23 = math.cos(th2 + th3), math.sin(th2 + th3)
            A0 = w[21:24]
            A1 = w[24:27]
            A2 = w[27:30]
            for j in range(3):
                A0[j] = c1_ * E[0, j] + s1_ * E[1, j]
                A1[j] = -s1_ * E[0, j] + c1_ * E[1, j]
                A2[j] = E[2, j]
            # Rce rows: c23 A0 - s23 A2, A1, s23 A0 + c23 A2
            r0 = w[30:33]
            r2_ = w[33:36]
            for j in range(3):
                r0[j] = c23 * A0[j] - s23 * A2[j]
                r2_[j] = s23 * A0[j] + c23 * A2[j]
            for iw in range(2):
                sigma = 1.0 if iw == 0 else -1.0
                th4 = math.atan2(sigma * A1[2], sigma * r0[2])
                c4_, s4_ = math.cos(th4), math.sin(th4)
                m02 = c4_ * r0[2] + s4_ * A1[2]
                m10 = -s4_ * r0[0] + c4_ * A1[0]
                m11 = -s4_ * r0[1] + c4_ * A1[1]
                th5 = math.atan2(m02, r2_[2])
                th6 = math.atan2(m10, m11)
                s = 4 * ish + 2 * iel + iw
                th = (th1, th2, th3, th4, th5, th6)
                for j in range(6):
                    u[s, j] = _wrap(off[j] + sg[j] * th[j])
                valid[s] = ok_e


@njit(cache=True)
def _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, q, o, z, Rt, pt, w):
    """Forward kinematics of one configuration q (nv,): joint origins o (nv, 3), axes z (nv, 3), tip Rt, pt.

    The product of :meth:`robot_placement.kinematics.Chain._frames_3d`: ``p += R place_p``, ``R = R place_R``,
    ``z = R axis``, then ``R = R + sin(q) R K + (1 - cos(q)) R K^2`` (revolute) or ``p += z q``.
    """
    nv = q.shape[0]
    # scratch views of w (33 values): no allocation per call
    R = w[0:9].reshape(3, 3)
    p = w[9:12]
    Rtj = w[12:21].reshape(3, 3)
    ptj = w[21:24]
    R2 = w[24:33].reshape(3, 3)
    for i in range(3):
        p[i] = 0.0
        ptj[i] = 0.0
        for k in range(3):
            R[i, k] = 1.0 if i == k else 0.0
            Rtj[i, k] = R[i, k]
    for j in range(nv):
        for i in range(3):
            p[i] += R[i, 0] * chain_p[j, 0] + R[i, 1] * chain_p[j, 1] + R[i, 2] * chain_p[j, 2]
        for i in range(3):
            for k in range(3):
                R2[i, k] = R[i, 0] * chain_R[j, 0, k] + R[i, 1] * chain_R[j, 1, k] + R[i, 2] * chain_R[j, 2, k]
        for i in range(3):
            z[j, i] = R2[i, 0] * axes[j, 0] + R2[i, 1] * axes[j, 1] + R2[i, 2] * axes[j, 2]
        if revolute[j]:
            sj, cj = math.sin(q[j]), math.cos(q[j])
            for i in range(3):
                for k in range(3):
                    rk = R2[i, 0] * K[j, 0, k] + R2[i, 1] * K[j, 1, k] + R2[i, 2] * K[j, 2, k]
                    rk2 = R2[i, 0] * K2[j, 0, k] + R2[i, 1] * K2[j, 1, k] + R2[i, 2] * K2[j, 2, k]
                    R[i, k] = R2[i, k] + sj * rk + (1.0 - cj) * rk2
        else:
            for i in range(3):
                for k in range(3):
                    R[i, k] = R2[i, k]
            for i in range(3):
                p[i] += z[j, i] * q[j]
        for i in range(3):
            o[j, i] = p[i]
        if j == tip_joint - 1:
            for i in range(3):
                ptj[i] = p[i]
                for k in range(3):
                    Rtj[i, k] = R[i, k]
    for i in range(3):
        pt[i] = ptj[i] + Rtj[i, 0] * tip_p[0] + Rtj[i, 1] * tip_p[1] + Rtj[i, 2] * tip_p[2]
        for k in range(3):
            Rt[i, k] = Rtj[i, 0] * tip_R[0, k] + Rtj[i, 1] * tip_R[1, k] + Rtj[i, 2] * tip_R[2, k]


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


@njit(cache=True, parallel=True)
def evaluate_bases(
    X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
    out_times, out_move, out_lim, out_pick, out_flag, n_blocks,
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
    # blocks of bases: one block's scratch is allocated once and reused base after base
    nblk = min(M, max(n_blocks, 1))
    for blk in prange(nblk):
        u = np.empty((N, S, nv))
        valid = np.zeros((N, S), dtype=np.bool_)
        ok = np.zeros((N, S), dtype=np.bool_)
        V = np.empty((N, S, L, Kk))
        Vok = np.zeros((N, S, L, Kk), dtype=np.bool_)
        Q = np.empty((N, S, nv))
        us = np.empty((8, 6))
        vs = np.zeros(8, dtype=np.bool_)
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
        for mb in range(blk * M // nblk, (blk + 1) * M // nblk):
            _one_base(
                mb, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
                tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
                lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
                out_times, out_move, out_lim, out_pick, out_flag,
                u, valid, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik, need,
                qb, qopt, shift, reachk, back, dmin,
            )  # fmt: skip


@njit(cache=True)
def _one_base(
    mb, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
    out_times, out_move, out_lim, out_pick, out_flag,
    u, valid, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik, need,
    qb, qopt, shift, reachk, back, dmin,
):  # fmt: skip
    """Base mb of :func:`evaluate_bases`, in the caller's scratch arrays (see there)."""
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    B = option_slots.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = starts.shape[0]
    nt = tests.shape[0]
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
        edge[0] = 0
        _opw(geo, R, p, us, vs, edge, w_ik)
        if edge[0]:
            flag = True
        for s in range(S):
            valid[n, s] = vs[s] and need[s]
            for j in range(nv):
                u[n, s, j] = us[s, j] if vs[s] else 0.0
            ok[n, s] = False
            if not valid[n, s]:
                continue
            # FK check, branch label, manipulability of this solution
            _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, u[n, s], o, z, Rt, pt, w_fk)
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
                    v = (v1y * v2z - v1z * v2y) * v3x + (v1z * v2x - v1x * v2z) * v3y + (v1x * v2y - v1y * v2x) * v3z
                    scale = reach * reach
                if abs(v) <= 1e-9 * scale:
                    flag = True
                lab = 2 * lab + (1 if v < 0 else 0)
            if lab != label_map[s]:
                flag = True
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
            if abs(_det(J)) < SINGULAR_MARGIN * w_singular:
                flag = True  # the numpy path settles singular poses
            # wraps: non-lane joints shifted by their fixed turn, limits, lanes' shifts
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
                is_lane = False
                for ln in range(L):
                    if lane_joint[ln] == j:
                        is_lane = True
                if not is_lane:
                    w = u[n, s, j]
                    if abs(w - lo_u[j]) <= EDGE or abs(w - hi_u[j]) <= EDGE:
                        flag = True
                    if w < lo_u[j] or w > hi_u[j]:
                        good = False
            for i in range(nv):
                is_lane = False
                for ln in range(L):
                    if lane_ctrl[ln] == i:
                        is_lane = True
                if not is_lane:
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
            if not found:
                flag = True  # a lane winds: the numpy path's true-cost programme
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
    out_flag[mb] = 1 if flag else 0
