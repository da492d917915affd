"""The kernel (numba) of one base through the compiled core: its options, moves and gradient (eq. 9-14).

:func:`evaluate_one` runs :func:`.compiled_kernel._block` on one base (the closed-form IK of every pose, the FK
check, the branch labels, the in-limit wraps, each option's least-time wraps and time, eq. 1-4) and goes on
with the picked option's configurations, which that kernel keeps in its scratch: the controller angles, every
move's joint motions and times (eq. 1-2), and with ``gradient`` the joint sensitivities of eq. 12-14 from the
base-aligned tip Jacobian and the gradient of eq. 9 along each move's limiting joint. :mod:`.single_compiled`
calls it and builds the :class:`.Evaluation`.

Handed back to the numpy path (status -1) wherever that path's answer could differ by more than rounding: every
base :func:`.compiled_kernel._block` flags (a decision within rounding of its boundary, a singular pose, a
winding lane beyond its programme), the picked option's lanes where rounding could give a motion of another sign,
or where a lane winds (:func:`_wraps_unsure`), an unreachable base (the numpy path writes the error), a pick
within rounding of the 1e-9 tie rule of :meth:`.Evaluator._pick`, and with ``auto`` a base where the lower bound
of the ``mixed`` time (:meth:`.single.SingleBase._mixed_bound`, the same expression) does not clear the note's
threshold is marked (``out_mixed``; the caller computes the mixed time there, as the numpy path does). Not handed
back: two shift sequences of a lane with the same motions in every move (the lane turned by 2 pi at every pose)
between which rounding decides, on either path; the configurations may then differ from the numpy path's by that
whole turn, with the same motions, times and gradient (see :func:`_wraps_unsure`).

Compiled on first use and cached on disk (``cache=True``). numba's disk cache does not see edits of the
functions imported from :mod:`.compiled_kernel`: after editing that file, touch this one too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled_kernel import _block, _fk

TWO_PI = 2.0 * np.pi
PICK_EDGE = 1e-12  # [-] relative: a branch time this close to the pick's 1e-9 threshold is handed back


@njit(cache=True)
def _solve_into(A, Bm, X):
    """X = A^-1 Bm for a small square A (m, m) and Bm (m, c), Gaussian elimination with partial pivoting.

    A and Bm are overwritten. Returns False where a pivot is 0 (a singular A; the caller hands it back).
    """
    m, c = Bm.shape
    for k in range(m):
        piv = k
        for r in range(k + 1, m):
            if abs(A[r, k]) > abs(A[piv, k]):
                piv = r
        if A[piv, k] == 0.0:
            return False
        if piv != k:
            for j in range(m):
                A[k, j], A[piv, j] = A[piv, j], A[k, j]
            for j in range(c):
                Bm[k, j], Bm[piv, j] = Bm[piv, j], Bm[k, j]
        for r in range(k + 1, m):
            f = A[r, k] / A[k, k]
            for j in range(k, m):
                A[r, j] -= f * A[k, j]
            for j in range(c):
                Bm[r, j] -= f * Bm[k, j]
    for k in range(m - 1, -1, -1):
        for j in range(c):
            acc = Bm[k, j]
            for i in range(k + 1, m):
                acc -= A[k, i] * X[i, j]
            X[k, j] = acc / A[k, k]
    return True


@njit(cache=True)
def _wraps_unsure(s, V, Vok, lane_k, starts, ends, q_lane):
    """Whether the lanes' motions of slot s could come out otherwise by rounding, or a lane winds (hand back: True).

    The shifts come from a programme whose moves keep every lane within ``cap = least (1 + 1e-12) + 1e-300``
    of its least motion (:func:`.dp.lane_dp`, and :func:`.compiled_kernel._block` alike). The two paths'
    angles differ by rounding, so a pair of shifts whose motion is within rounding of the cap may be allowed on
    one path only. Where that pair's net turn differs from the least motion's (a motion near pi, the two
    motions ``pi - e`` and ``-(pi + e)``: another sign, another slope of eq. 9), the base is handed back: a pair
    within ``1e-12 (1 + |V|)`` of the cap. A pair of the same net turn has the same motion (but for the
    rounding of ``V + 2 pi k``): the sequences it allows differ from the other path's by a whole turn of the
    lane at every pose, with the same motions, times and gradient, and the numpy path's own choice between
    them is made by that rounding (a lane that does not move in a move, e.g. a taught program's joint kept
    between two poses); those are not handed back. A lane that winds (its chosen motion ``q_lane`` (N, L)
    [rad] above the least in some move) was chosen by the kernel's own programme over the winding lanes: the
    numpy path runs another one, whose ties may go elsewhere.
    """
    N, _, L, Kk = V.shape
    for ln in range(L):
        for mv in range(starts.shape[0]):
            a, e = starts[mv], ends[mv]
            least = np.inf
            net = 0
            top = 1.0
            for ka in range(Kk):
                if not Vok[a, s, ln, ka]:
                    continue
                top = max(top, abs(V[a, s, ln, ka]))
                for kb in range(Kk):
                    if Vok[e, s, ln, kb]:
                        top = max(top, abs(V[e, s, ln, kb]))
                        d = abs(V[e, s, ln, kb] - V[a, s, ln, ka])
                        if d < least:
                            least, net = d, lane_k[ln, kb] - lane_k[ln, ka]
            cap = least * (1.0 + 1e-12) + 1e-300
            for ka in range(Kk):
                if not Vok[a, s, ln, ka]:
                    continue
                for kb in range(Kk):
                    if Vok[e, s, ln, kb] and lane_k[ln, kb] - lane_k[ln, ka] != net:
                        if abs(abs(V[e, s, ln, kb] - V[a, s, ln, ka]) - cap) <= 1e-12 * (1.0 + top):
                            return True
            if abs(q_lane[e, ln] - q_lane[a, ln]) > least * (1.0 + 1e-9) + 1e-12 * top:
                return True  # a winding lane
    return False


@njit(cache=True)
def _mixed_bound(Q, ok, lane_ctrl, accel, overhead, starts, ends, cycle, lane_slack):
    """A lower bound of the ``mixed`` task time [s], as :meth:`.single.SingleBase._mixed_bound` (see there).

    Args:
        Q: controller angles of every pose's solutions (N, S, nv) [rad] (wrapped, fixed turns added);
            ok: the solutions within the limits (N, S).
    """
    N, S, nv = Q.shape
    nm = starts.shape[0]
    L = lane_ctrl.shape[0]
    is_lane = np.zeros(nv, dtype=np.bool_)
    for ln in range(L):
        is_lane[lane_ctrl[ln]] = True
    f = np.full((S, S), np.inf)
    for s in range(S):
        if ok[0, s]:
            f[s, s] = 0.0
    g = np.empty((S, S))
    cost = np.empty((S, S))
    for mv in range(nm):
        a, b = starts[mv], ends[mv]
        for sa in range(S):
            for sb in range(S):
                if not (ok[a, sa] and ok[b, sb]):
                    cost[sa, sb] = np.inf
                    continue
                t = 0.0
                for i in range(nv):
                    d = abs(Q[b, sb, i] - Q[a, sa, i])
                    if is_lane[i]:
                        near = abs(d - TWO_PI * np.round(d / TWO_PI))
                        d = max(near - lane_slack * (d + TWO_PI), 0.0)
                    t = max(t, 2.0 * math.sqrt(d / accel[i]))
                cost[sa, sb] = t
        if cycle and mv == nm - 1:  # close on the start slot
            for r in range(S):
                for s in range(S):
                    f[r, s] += cost[s, r]
            continue
        for r in range(S):
            for sb in range(S):
                v = np.inf
                for sa in range(S):
                    v = min(v, f[r, sa] + cost[sa, sb])
                g[r, sb] = v
        for r in range(S):
            for sb in range(S):
                f[r, sb] = g[r, sb]
    best = np.inf
    for r in range(S):
        for s in range(S):
            best = min(best, f[r, s])
    return best + nm * overhead


@njit(cache=True)
def evaluate_one(
    x, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular, ik_kind, planar,
    rows, auto, note_gain, bound_margin, lane_slack, gradient,
    out_times, out_q, out_qc, out_dq, out_T, out_lim, out_S, out_grad, out_R, out_p, out_mixed,
):  # fmt: skip
    """One base: the picked option's index into ``option_slots`` (out_* written), or -1 (the numpy path's).

    Args:
        x: the base (x, y, z, w, p, r) [m, rad], shape (6,); Rw ... planar: the inputs of
            :func:`.compiled_kernel.evaluate_bases` (:func:`.compiled.kernel_inputs`), option_slots the slot
            of each option (one per branch searched, in the branches' order).
        rows: the task rows of the base-aligned 6-row Jacobian (:mod:`robot_placement.task_space`), (m,) int,
            m = nv.
        auto: the options are ``auto``'s: hand back where ``mixed`` may be noted (its bound, ``note_gain``
            and ``bound_margin`` as :class:`.single.SingleBase`; ``lane_slack``: :data:`.single.LANE_SLACK`).
        gradient: also write out_S and out_grad.
        out_times (B,) [s] every option's time, inf where unreachable; out_q, out_qc (N, nv) URDF and
            controller angles [rad]; out_dq, out_T (moves, nv) controller motions [rad] and joint times [s]
            (eq. 1); out_lim (moves,) limiting joint; out_S (N, nv, 6) d q_c / d x_b (eq. 12-14); out_grad
            (6,) d t / d x_b (eq. 9) [s/m, s/rad].
    """
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    B = option_slots.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = starts.shape[0]
    X = np.empty((1, 6))
    for i in range(6):
        X[0, i] = x[i]
    times = np.empty((1, B))
    move = np.empty((1, nm))
    lim = np.empty((1, nm), dtype=np.int64)
    pick = np.empty(1, dtype=np.int64)
    flag = np.empty(1, dtype=np.int64)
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
    Rb = np.empty((3, 3))
    R = np.empty((3, 3))
    p = np.empty(3)
    w_fk = np.empty(33)
    w_ik = np.empty(36)
    need = np.zeros(S, dtype=np.bool_)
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
        0, 1, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
        tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
        lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
        times, move, lim, pick, flag,
        u, valid, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb, R, p, w_fk, w_ik, need,
        qb, qopt, shift, reachk, back, dmin, is_lane_joint, is_lane_ctrl, ik_kind, planar, dl, failed,
    )  # fmt: skip
    b = pick[0]
    if flag[0] != 0 or b < 0:
        return -1
    t_min = np.inf
    for bo in range(B):
        out_times[bo] = times[0, bo]
        t_min = min(t_min, times[0, bo])
    cut = t_min * (1 + 1e-9)  # Evaluator._pick: the first branch within 1e-9 of the fastest
    for bo in range(B):
        if np.isfinite(times[0, bo]) and abs(times[0, bo] - cut) <= PICK_EDGE * t_min:
            return -1
    out_mixed[0] = 0
    if auto:
        bound = _mixed_bound(Q, ok, lane_ctrl, accel, overhead, starts, ends, cycle, lane_slack)
        # the numpy path computes mixed when bound (1 - margin) < best (1 - gain); here with room for rounding:
        # the caller computes the mixed time then (the targets below are its input)
        if bound * (1 - bound_margin) < times[0, b] * (1 - note_gain) * (1 + PICK_EDGE):
            out_mixed[0] = 1
    # the base rotation and the targets in the base frame (eq. 4-5), as compiled_kernel._block computes them
    cw, sw = math.cos(x[3]), math.sin(x[3])
    cp, sp = math.cos(x[4]), math.sin(x[4])
    cr, sr = math.cos(x[5]), math.sin(x[5])
    Rb[0, 0], Rb[0, 1], Rb[0, 2] = cr * cp, cr * sp * sw - sr * cw, cr * sp * cw + sr * sw
    Rb[1, 0], Rb[1, 1], Rb[1, 2] = sr * cp, sr * sp * sw + cr * cw, sr * sp * cw - cr * sw
    Rb[2, 0], Rb[2, 1], Rb[2, 2] = -sp, cp * sw, cp * cw
    for n in range(N):
        for i in range(3):
            for j in range(3):
                out_R[n, i, j] = Rb[0, i] * Rw[n, 0, j] + Rb[1, i] * Rw[n, 1, j] + Rb[2, i] * Rw[n, 2, j]
        d0, d1, d2 = pw[n, 0] - x[0], pw[n, 1] - x[1], pw[n, 2] - x[2]
        for i in range(3):
            out_p[n, i] = (Rb[0, i] * d0 + Rb[1, i] * d1) + Rb[2, i] * d2
    for n in range(N):
        for j in range(nv):
            out_q[n, j] = qopt[b, n, j]
        for i in range(nv):
            acc = 0.0
            for j in range(nv):
                acc += qopt[b, n, j] * C[i, j]
            out_qc[n, i] = acc
    q_lane = np.empty((N, L))
    for n in range(N):
        for ln in range(L):
            q_lane[n, ln] = out_qc[n, lane_ctrl[ln]]
    if _wraps_unsure(option_slots[b], V, Vok, lane_k, starts, ends, q_lane):
        return -1
    for mv in range(nm):
        a, e = starts[mv], ends[mv]
        li = 0
        for i in range(nv):
            d = out_qc[e, i] - out_qc[a, i]
            out_dq[mv, i] = d
            out_T[mv, i] = 2.0 * math.sqrt(abs(d) / accel[i])
            if out_T[mv, i] > out_T[mv, li]:
                li = i
        out_lim[mv] = li
    if not gradient:
        return b
    # eq. 12-14 in the base frame (robot_placement.sensitivity): du/dx_b = -(S J)^-1 S A B(x_b), dq_c = C du
    Jr = np.zeros((3, 3))  # Pinocchio's computeRpyJacobian(w, p, r), LOCAL: the body rate of the W, P, R angles
    Jr[0, 0], Jr[0, 2] = 1.0, -sp
    Jr[1, 1], Jr[1, 2] = cw, sw * cp
    Jr[2, 1], Jr[2, 2] = -sw, cw * cp
    m = rows.shape[0]
    Js = np.empty((m, nv))
    rhs = np.empty((m, 6))
    full = np.zeros((6, 6))
    du = np.empty((nv, 6))
    qs = np.empty(nv)
    for n in range(N):
        for j in range(nv):
            qs[j] = out_q[n, j]
        _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, qs, o, z, Rt, pt, w_fk)
        for j in range(nv):  # the tip's base-aligned Jacobian (Pinocchio's LOCAL_WORLD_ALIGNED)
            if j >= tip_joint:
                for i in range(6):
                    J[i, j] = 0.0
            elif revolute[j]:
                J[0, j] = z[j, 1] * (pt[2] - o[j, 2]) - z[j, 2] * (pt[1] - o[j, 1])
                J[1, j] = z[j, 2] * (pt[0] - o[j, 0]) - z[j, 0] * (pt[2] - o[j, 2])
                J[2, j] = z[j, 0] * (pt[1] - o[j, 1]) - z[j, 1] * (pt[0] - o[j, 0])
                J[3, j], J[4, j], J[5, j] = z[j, 0], z[j, 1], z[j, 2]
            else:
                J[0, j], J[1, j], J[2, j] = z[j, 0], z[j, 1], z[j, 2]
                J[3, j], J[4, j], J[5, j] = 0.0, 0.0, 0.0
        for i in range(3):
            p[i] = out_p[n, i]  # the target in the base frame (eq. 4-5)
        # A B(x_b): A = [[I, -[p]x], [0, I]], B = diag(Rb^T, Jr)
        for i in range(3):
            for k in range(3):
                full[i, k] = Rb[k, i]
                full[3 + i, 3 + k] = Jr[i, k]
        for k in range(3):  # -[p]x Jr, column k: -(p x Jr[:, k])
            full[0, 3 + k] = -(p[1] * Jr[2, k] - p[2] * Jr[1, k])
            full[1, 3 + k] = -(p[2] * Jr[0, k] - p[0] * Jr[2, k])
            full[2, 3 + k] = -(p[0] * Jr[1, k] - p[1] * Jr[0, k])
        for r in range(m):
            for k in range(nv):
                Js[r, k] = J[rows[r], k]
            for k in range(6):
                rhs[r, k] = -full[rows[r], k]
        if not _solve_into(Js, rhs, du):
            return -1
        for i in range(nv):
            for k in range(6):
                acc = 0.0
                for j in range(nv):
                    acc += C[i, j] * du[j, k]
                out_S[n, i, k] = acc
    for k in range(6):
        out_grad[k] = 0.0
    for mv in range(nm):
        a, e, li = starts[mv], ends[mv], out_lim[mv]
        d = out_dq[mv, li]
        slope = 0.0 if d == 0.0 else math.copysign(1.0, d) / math.sqrt(accel[li] * abs(d))  # eq. 9
        for k in range(6):
            out_grad[k] += slope * (out_S[e, li, k] - out_S[a, li, k])
    return b
