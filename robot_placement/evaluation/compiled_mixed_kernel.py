"""The kernels of the compiled ``mixed`` selection (numba): per base, the numpy path's exact mixed choice, fused.

For every base (a ``prange`` over blocks of bases): every pose's closed-form solutions with their FK check,
labels and in-limit 2-pi wraps, as :mod:`.compiled_kernel` (the same code, every slot), then the selection of
the numpy path (:mod:`.selection`, :mod:`.wraps`, :mod:`.dp`), the same steps in the same order:

1. the Viterbi over the slots on the lane bound (:func:`.selection.best_slots`; ties within 1e-9 of the least
   decided by branch order, :func:`.dp.viterbi`);
2. along those slots, each lane's shifts reaching its least motion in every move, or the true-cost programme of
   the lanes that wind (:func:`.wraps.along_path`);
3. where a lane winds, the pruning by the bound through every slot and the slot-and-lane programme over a lane
   set that only grows (:func:`.selection.exact_mixed`): the least task time over every solution of every pose
   and every in-limit wrap;
4. where more than ``MAX_JOINT_LANES`` lanes wind, the programme over every combination of every pose's
   solutions and wraps (:func:`.dp.select_wraps`, as :meth:`.Evaluator._fallback` runs it).

Nothing of shape (bases x poses x slots x joints) is materialized: one base's scratch is (poses x slots x
joints), plus the back-pointers of its programmes. The costs and sums are the numpy path's, term for term, so
every decision is the same unless an input differs by rounding (the two paths' IK differ by an ulp) right at a
threshold of the numpy path: a value within ``BAND`` (relative) of a tie window (1e-9), of the pruning margin
(1e-12) or of the time it replaces flags its base, as does everything :mod:`.compiled_kernel` flags (limits,
singularities, reach edges, FK checks), more than ``MAX_JOINT_LANES`` winding lanes where the kernel's
candidates are not ``Robot.wrap_candidates``' (:func:`.compiled_mixed.full_programme_applies`) or a programme
over ``MAX_BACK`` back-pointers; :mod:`.compiled_mixed` evaluates flagged bases again
on the numpy path. So the answers are the numpy path's to rounding (1e-12 s), with the same per-pose branches and
limiting joints (tests/evaluation/test_compiled_mixed.py).

Concurrency: as :mod:`.compiled_kernel`, each call writes only its caller's output rows and its own scratch.
Compiled on first use and cached on disk (``cache=True``); ``import robot_placement`` does not import numba.
The kernel calls :mod:`.compiled_kernel`'s closed forms and FK, and numba's disk cache does not see a change in
another file: after editing those, touch this file (or clear its ``__pycache__``) so that it compiles again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..ik import POSITION_TOL, ROTATION_TOL
from .compiled_kernel import CHECK_MARGIN, EDGE, SINGULAR_MARGIN, TWO_PI, _det, _fk, _solve
from .wraps import MAX_JOINT_LANES

NEAR = 1e-9  # [-] the numpy path's tie window (dp.viterbi's ``first``: within 1e-9 of the least, by branch order)
PRUNE = 1e-12  # [-] exact_mixed's pruning margin: a slot whose bound is below T (1 - PRUNE) is kept
# [-] a value this close (relative) to one of the numpy path's thresholds: rounding could decide it either way (the
# two paths' times agree to about 1e-15 relative; a slot's bound equal to the time, 1e-12 from the pruning cut, is
# common: a winding lane that does not limit its moves)
BAND = 1e-13
MAX_BACK = 1 << 22  # back-pointers of one programme (16 MB of int32): above, the numpy path


@njit(cache=True)
def _candidates(
    mb, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, w_singular, ik_kind, planar, is_lane_joint, is_lane_ctrl,
    u, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik,
):  # fmt: skip
    """Every pose's solutions at base mb with their wraps (:func:`.compiled_kernel._one_base`'s first part).

    Writes u (N, S, nv) URDF values with the non-lane turns [rad], Q (N, S, nv) their controller angles,
    V, Vok (N, S, L, K) each lane's angle under each shift and its limits, ok (N, S) usable slots.

    Returns:
        (flag, ik_reach): flag when a decision of the numpy path could go either way here (see
        :mod:`.compiled_kernel`), ik_reach when every pose has a closed-form solution (limits aside).
    """
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nt = tests.shape[0]
    flag = False
    ik_reach = True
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
        _solve(ik_kind, geo, R, p, us, vs, edge, w_ik)
        if edge[0]:
            flag = True
        any_valid = False
        for s in range(S):
            any_valid = any_valid or vs[s]
            ok[n, s] = False
            for j in range(nv):
                u[n, s, j] = us[s, j] if vs[s] else 0.0
            if not vs[s]:
                continue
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
            if not good:
                continue  # outside the limits by more than EDGE: the numpy path cannot use it either
            _fk(chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, u[n, s], o, z, Rt, pt, w_fk)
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
            if dp > CHECK_MARGIN * POSITION_TOL or angle > CHECK_MARGIN * ROTATION_TOL:
                flag = True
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
            if planar:
                wm = abs(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0])
            else:
                wm = abs(_det(J))
            if wm < SINGULAR_MARGIN * w_singular:
                flag = True  # the numpy path settles singular poses
        ik_reach = ik_reach and any_valid
    return flag, ik_reach


@njit(cache=True, inline="always")
def _lane_least(V, Vok, a, sa, b, sb, ln):
    """Least |dq| [rad] of lane ln over its valid shifts at (a, sa) and (b, sb); inf when no pair (wraps.move_bound)."""
    d = np.inf
    Kk = V.shape[3]
    for ka in range(Kk):
        if not Vok[a, sa, ln, ka]:
            continue
        for kb in range(Kk):
            if Vok[b, sb, ln, kb]:
                d = min(d, abs(V[b, sb, ln, kb] - V[a, sa, ln, ka]))
    return d


@njit(cache=True)
def _bound_time(V, Vok, Q, a, sa, b, sb, ctrl_lane, skip, accel):
    """The lane bound of the move (a, sa) -> (b, sb) [s]: max_i 2 sqrt(d_i / amax_i), joints ``skip`` left out."""
    nv = Q.shape[2]
    t = 0.0
    for i in range(nv):
        if skip[i]:
            continue
        ln = ctrl_lane[i]
        if ln >= 0:
            d = _lane_least(V, Vok, a, sa, b, sb, ln)
        else:
            d = abs(Q[b, sb, i] - Q[a, sa, i])
        t = max(t, 2.0 * math.sqrt(d / accel[i]))
    return t


@njit(cache=True)
def _slot_dp(keep, group, V, Vok, Q, label_map, ctrl_lane, lane_ctrl, accel, cycle, out_slots):
    """Slots of least time, the shifts of the lanes in ``group`` chosen exactly, the others at their bound.

    :func:`.selection._slot_lane_dp` (and, with an empty group, :func:`.selection.best_slots`) through
    :func:`.dp.viterbi`: the state of a pose is (slot, shift of each group lane), in the numpy path's order
    (slot, then the lanes' valid shifts in C order); the start state is kept; ties within ``NEAR`` of the
    least go to the lowest branch label, then the first state; the final pick by the labels of the start and
    end states. The moves are the chain 0-1-...-N-1 (-0 for a cycle).

    Args:
        keep: usable slots (N, S); group: which lanes are chosen exactly (L,).

    Returns:
        0 with ``out_slots`` (N,) written, 1 when rounding could decide a tie here or the programme is too big
        (the numpy path settles it), 2 when no sequence of kept slots exists.
    """
    N, S = keep.shape
    L = group.shape[0]
    nv = Q.shape[2]
    Kk = V.shape[3]
    nf = 0
    for ln in range(L):
        if group[ln]:
            nf += 1
    gl = np.empty(nf, dtype=np.int64)
    c = 0
    for ln in range(L):
        if group[ln]:
            gl[c] = ln
            c += 1
    skip = np.zeros(nv, dtype=np.bool_)  # the group lanes' joints: their own time, not the bound
    for li in range(nf):
        skip[lane_ctrl[gl[li]]] = True
    # each pose's states: (slot, the compact index of each group lane's valid shift), lexicographic
    pmax = S * Kk**nf
    st_s = np.empty((N, pmax), dtype=np.int64)
    st_k = np.empty((N, pmax, max(nf, 1)), dtype=np.int64)
    n_st = np.zeros(N, dtype=np.int64)
    valid_k = np.empty((max(nf, 1), Kk), dtype=np.int64)
    cnt = np.empty(max(nf, 1), dtype=np.int64)
    digit = np.empty(max(nf, 1), dtype=np.int64)
    for n in range(N):
        j = 0
        for s in range(S):
            if not keep[n, s]:
                continue
            total = 1
            for li in range(nf):
                m = 0
                for kk in range(Kk):
                    if Vok[n, s, gl[li], kk]:
                        valid_k[li, m] = kk
                        m += 1
                cnt[li] = m
                total *= m
            for a in range(total):
                r = a
                for li in range(nf - 1, -1, -1):
                    digit[li] = r % cnt[li]
                    r //= cnt[li]
                st_s[n, j] = s
                for li in range(nf):
                    st_k[n, j, li] = valid_k[li, digit[li]]
                j += 1
        if j == 0:
            return 2
        n_st[n] = j
    P = 0
    for n in range(N):
        P = max(P, n_st[n])
    P0 = n_st[0]
    nchain = N - 1
    if nchain * P0 * P > MAX_BACK:
        return 1
    best = np.empty((P0, P))
    nxt = np.empty((P0, P))
    back = np.zeros((max(nchain, 1), P0, P), dtype=np.int32)
    cost = np.empty((P, P))
    tot = np.empty(P)
    tother = np.empty((S, S))
    for i0 in range(P0):
        for j in range(P0):
            best[i0, j] = 0.0 if i0 == j else np.inf
    flag = False
    for mv in range(N if cycle else N - 1):
        a = mv
        b = mv + 1 if mv < N - 1 else 0
        pa, pb = n_st[a], n_st[b]
        for sa in range(S):
            for sb in range(S):
                if keep[a, sa] and keep[b, sb]:
                    tother[sa, sb] = _bound_time(V, Vok, Q, a, sa, b, sb, ctrl_lane, skip, accel)
        for ja in range(pa):
            sa = st_s[a, ja]
            for jb in range(pb):
                sb = st_s[b, jb]
                t = tother[sa, sb]
                for li in range(nf):
                    ln = gl[li]
                    dq = abs(V[b, sb, ln, st_k[b, jb, li]] - V[a, sa, ln, st_k[a, ja, li]])
                    t = max(t, 2.0 * math.sqrt(dq / accel[lane_ctrl[ln]]))
                cost[ja, jb] = t
        if mv == N - 1:  # the closing move of a cycle, N - 1 -> 0: back to the start state
            for i0 in range(P0):
                for ja in range(pa):
                    best[i0, ja] = best[i0, ja] + cost[ja, i0]
            break
        for i0 in range(P0):
            for jb in range(pb):
                least = np.inf
                for ja in range(pa):
                    v = best[i0, ja] + cost[ja, jb]
                    tot[ja] = v
                    least = min(least, v)
                thr = least * (1 + NEAR) + 1e-300
                pick = 0
                key = S + 1
                for ja in range(pa):
                    v = tot[ja]
                    if v <= thr:
                        k = label_map[st_s[a, ja]]
                        if k < key:
                            key, pick = k, ja
                    if least < np.inf and v < np.inf and v != least and abs(v - thr) <= BAND * least:
                        flag = True
                nxt[i0, jb] = tot[pick]
                back[mv, i0, jb] = pick
        for i0 in range(P0):
            for jb in range(pb):
                best[i0, jb] = nxt[i0, jb]
    pl = n_st[N - 1]
    least = np.inf
    for i0 in range(P0):
        for j in range(pl):
            least = min(least, best[i0, j])
    if least == np.inf:
        return 2
    thr = least * (1 + NEAR) + 1e-300
    b0, bl = 0, 0
    key = (S + 1) * (S + 1)
    for i0 in range(P0):
        for j in range(pl):
            v = best[i0, j]
            if v <= thr:
                k = label_map[st_s[0, i0]] * (S + 1) + label_map[st_s[N - 1, j]]
                if k < key:
                    key, b0, bl = k, i0, j
            if v < np.inf and v != least and abs(v - thr) <= BAND * least:
                flag = True
    if flag:
        return 1
    cur = bl
    for n in range(N - 1, -1, -1):
        out_slots[n] = st_s[n, cur]
        if n > 0:
            cur = back[n - 1, b0, cur]
    return 0


@njit(cache=True)
def _lane_reach(slots, ln, caps, V, Vok, cycle, reachk, backk, shift):
    """Shifts of lane ln with |dq| within ``caps`` (nm,) in every move (:func:`.dp.lane_dp`: the same first choice).

    Returns True and writes shift[:, ln] when such a sequence exists.
    """
    N = slots.shape[0]
    Kk = V.shape[3]
    for k0 in range(Kk):
        if not Vok[0, slots[0], ln, k0]:
            continue
        for kk in range(Kk):
            reachk[0, kk] = kk == k0
        for n in range(1, N):
            sa, sb = slots[n - 1], slots[n]
            for kb in range(Kk):
                reachk[n, kb] = False
                backk[n, kb] = 0
                if not Vok[n, sb, ln, kb]:
                    continue
                for ka in range(Kk):
                    if reachk[n - 1, ka] and abs(V[n, sb, ln, kb] - V[n - 1, sa, ln, ka]) <= caps[n - 1]:
                        reachk[n, kb] = True
                        backk[n, kb] = ka
                        break
        for kl in range(Kk):
            if not reachk[N - 1, kl]:
                continue
            if cycle and not abs(V[0, slots[0], ln, k0] - V[N - 1, slots[N - 1], ln, kl]) <= caps[N - 1]:
                continue
            kk = kl
            for n in range(N - 1, 0, -1):
                shift[n, ln] = kk
                kk = backk[n, kk]
            shift[0, ln] = k0
            return True
    return False


@njit(cache=True)
def _winding_dp(slots, failed, nf, V, Vok, d, lane_ctrl, accel, cycle, shift):
    """Shifts of the winding lanes at these slots, as :func:`.dp.lanes_min_dp` (ties to the first state).

    The other lanes keep their least motions (``d``, the bound per move and controller joint); the winding
    lanes' shifts are one product state (C order), chosen on ``sum_m max(T_m, max_l t_l(|dq_lm|))``.
    """
    N = slots.shape[0]
    Kk = V.shape[3]
    nv = d.shape[1]
    L = failed.shape[0]
    fl = np.empty(nf, dtype=np.int64)
    c = 0
    for ln in range(L):
        if failed[ln]:
            fl[c] = ln
            c += 1
    P = Kk**nf
    stk = np.empty((P, nf), dtype=np.int64)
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
                good = good and Vok[n, slots[n], fl[li], stk[st, li]]
            okst[n, st] = good
    nm = N if cycle else N - 1
    skip = np.zeros(nv, dtype=np.bool_)
    for li in range(nf):
        skip[lane_ctrl[fl[li]]] = True
    others = np.zeros(nm)
    for mv in range(nm):
        t = 0.0
        for i in range(nv):
            if not skip[i]:
                t = max(t, 2.0 * math.sqrt(d[mv, i] / accel[i]))
        others[mv] = t
    P0 = P if cycle else 1
    best = np.empty((P0, P))
    nxt = np.empty((P0, P))
    back = np.zeros((max(N - 1, 1), P0, P), dtype=np.int64)
    cost = np.empty((P, P))
    for a0 in range(P0):
        for st in range(P):
            best[a0, st] = 0.0 if okst[0, st] and (not cycle or a0 == st) else np.inf
    for mv in range(nm):
        a = mv
        b = mv + 1 if mv < N - 1 else 0
        sa, sb_ = slots[a], slots[b]
        for ka in range(P):
            for kb in range(P):
                if not (okst[a, ka] and okst[b, kb]):
                    cost[ka, kb] = np.inf
                    continue
                t = others[mv]
                for li in range(nf):
                    ln = fl[li]
                    dq = abs(V[b, sb_, ln, stk[kb, li]] - V[a, sa, ln, stk[ka, li]])
                    t = max(t, 2.0 * math.sqrt(dq / accel[lane_ctrl[ln]]))
                cost[ka, kb] = t
        if mv < N - 1:
            for a0 in range(P0):
                for kb in range(P):
                    bv = best[a0, 0] + cost[0, kb]
                    ba = 0
                    for ka in range(1, P):
                        v = best[a0, ka] + cost[ka, kb]
                        if v < bv:
                            bv, ba = v, ka
                    nxt[a0, kb] = bv
                    back[mv, a0, kb] = ba
            for a0 in range(P0):
                for kb in range(P):
                    best[a0, kb] = nxt[a0, kb]
        else:
            for a0 in range(P0):
                for ka in range(P):
                    best[a0, ka] += cost[ka, a0]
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


@njit(cache=True)
def _along(
    slots, u, Q, V, Vok, ok, C, lane_joint, lane_ctrl, lane_k, ctrl_lane, accel, overhead, cycle,
    d, caps, reachk, backk, shift, failed, q, qc,
):  # fmt: skip
    """The task along given slots (N,): :func:`.wraps.along_path` for one base.

    Writes q (N, nv) the URDF values (lanes shifted), failed (L,) the lanes that wind.

    Returns:
        (time [s], exact): inf where a slot is not usable; exact False where more than ``MAX_JOINT_LANES``
        lanes wind (the numpy path's full programme).
    """
    N = slots.shape[0]
    nv = Q.shape[2]
    L = lane_joint.shape[0]
    Kk = V.shape[3]
    nm = N if cycle else N - 1
    usable = True
    for n in range(N):
        usable = usable and ok[n, slots[n]]
    base_ok = usable
    for mv in range(nm):
        a = mv
        b = mv + 1 if mv < N - 1 else 0
        for i in range(nv):
            ln = ctrl_lane[i]
            if ln >= 0:
                d[mv, i] = _lane_least(V, Vok, a, slots[a], b, slots[b], ln)
            else:
                d[mv, i] = abs(Q[b, slots[b], i] - Q[a, slots[a], i])
            if not d[mv, i] < np.inf:
                base_ok = False
    nf = 0
    for ln in range(L):
        multi = False
        feasible = True
        for n in range(N):
            m = 0
            first = -1
            for kk in range(Kk):
                if Vok[n, slots[n], ln, kk]:
                    m += 1
                    if first < 0:
                        first = kk
            multi = multi or m > 1
            feasible = feasible and m > 0
            shift[n, ln] = max(first, 0)
        if multi:
            for mv in range(nm):
                caps[mv] = d[mv, lane_ctrl[ln]] * (1.0 + 1e-12) + 1e-300
            feasible = _lane_reach(slots, ln, caps, V, Vok, cycle, reachk, backk, shift)
        failed[ln] = base_ok and not feasible
        if failed[ln]:
            nf += 1
    exact = base_ok and nf <= MAX_JOINT_LANES
    if exact and nf > 0:
        _winding_dp(slots, failed, nf, V, Vok, d, lane_ctrl, accel, cycle, shift)
    for n in range(N):
        for j in range(nv):
            q[n, j] = u[n, slots[n], j]
        for ln in range(L):
            q[n, lane_joint[ln]] += TWO_PI * lane_k[ln, shift[n, ln]]
        for i in range(nv):
            acc = 0.0
            for j in range(nv):
                acc += C[i, j] * q[n, j]
            qc[n, i] = acc
    total = 0.0
    for mv in range(nm):
        a = mv
        b = mv + 1 if mv < N - 1 else 0
        tm = 0.0
        for i in range(nv):
            tm = max(tm, 2.0 * math.sqrt(abs(qc[b, i] - qc[a, i]) / accel[i]))
        total += tm
    total += nm * overhead
    if not usable:
        total = np.inf
    return total, exact


@njit(cache=True)
def _through(ok, V, Vok, Q, ctrl_lane, accel, cycle, no_skip, out):
    """Least lane bound of a slot sequence through each slot of each pose [s], out (N, S) (selection._through).

    A forward and a backward pass of the bound's programme, the start slot kept so that a cycle closes on it,
    the sums in the numpy path's order; the move overhead not included.
    """
    N, S = ok.shape
    nchain = N - 1
    cost = np.empty((max(nchain, 1), S, S))
    for mv in range(nchain):
        for sa in range(S):
            for sb in range(S):
                if ok[mv, sa] and ok[mv + 1, sb]:
                    cost[mv, sa, sb] = _bound_time(V, Vok, Q, mv, sa, mv + 1, sb, ctrl_lane, no_skip, accel)
                else:
                    cost[mv, sa, sb] = np.inf
    fwd = np.empty((N, S, S))  # (pose, s0, s)
    for s0 in range(S):
        for s in range(S):
            fwd[0, s0, s] = 0.0 if s0 == s and ok[0, s] else np.inf
    for mv in range(nchain):
        for s0 in range(S):
            for sb in range(S):
                v = np.inf
                for sa in range(S):
                    v = min(v, fwd[mv, s0, sa] + cost[mv, sa, sb])
                fwd[mv + 1, s0, sb] = v
    bwd = np.empty((N, S, S))
    for s0 in range(S):
        for s in range(S):
            if cycle:
                if ok[N - 1, s] and ok[0, s0]:
                    bwd[N - 1, s0, s] = _bound_time(V, Vok, Q, N - 1, s, 0, s0, ctrl_lane, no_skip, accel)
                else:
                    bwd[N - 1, s0, s] = np.inf
            else:
                bwd[N - 1, s0, s] = 0.0
    for mv in range(nchain - 1, -1, -1):
        for s0 in range(S):
            for sa in range(S):
                v = np.inf
                for sb in range(S):
                    v = min(v, cost[mv, sa, sb] + bwd[mv + 1, s0, sb])
                bwd[mv, s0, sa] = v
    for n in range(N):
        for s in range(S):
            v = np.inf
            for s0 in range(S):
                v = min(v, fwd[n, s0, s] + bwd[n, s0, s])
            out[n, s] = v


@njit(cache=True)
def _full_dp(ok, u, Q, V, Vok, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, slots, q):
    """The programme over every usable slot and every in-limit wrap of every pose (:func:`.dp.select_wraps`).

    What :meth:`.Evaluator._fallback` runs where more than ``MAX_JOINT_LANES`` lanes wind: the candidates of a
    pose in its order (the usable slots, then the lanes' shifts in C order: ``Robot.wrap_candidates``), the
    chain's first least (``np.argmin``) at every step, a cycle from every start (in the order of a lower bound,
    until none left can be faster) and the first least over (start, last). A near tie (within ``BAND``, not
    equal) at the final pick or on the chosen path's steps could go either way by rounding: the numpy path
    settles it.

    Returns:
        (time [s], status): status 0 with ``slots`` (N,) and ``q`` (N, nv) the choice, 1 for the numpy path.
    """
    N, S = ok.shape
    nv = Q.shape[2]
    L = lane_joint.shape[0]
    Kk = V.shape[3]
    nm = N if cycle else N - 1
    # the candidates of each pose: slot, the shift index of each lane
    kmax = 0
    for n in range(N):
        k = 0
        for s in range(S):
            if ok[n, s]:
                total = 1
                for ln in range(L):
                    m = 0
                    for kk in range(Kk):
                        if Vok[n, s, ln, kk]:
                            m += 1
                    total *= m
                k += total
        kmax = max(kmax, k)
    if kmax == 0 or N * kmax * nv > MAX_BACK or (cycle and N * kmax * kmax > MAX_BACK):
        return np.inf, 1
    n_c = np.zeros(N, dtype=np.int64)
    c_slot = np.empty((N, kmax), dtype=np.int64)
    c_k = np.empty((N, kmax, max(L, 1)), dtype=np.int64)
    Xc = np.empty((N, kmax, nv))  # controller angles of each candidate [rad]
    cnt = np.empty(max(L, 1), dtype=np.int64)
    idx = np.empty((max(L, 1), Kk), dtype=np.int64)
    digit = np.empty(max(L, 1), dtype=np.int64)
    ctrl_of = np.full(nv, -1, dtype=np.int64)
    for ln in range(L):
        ctrl_of[lane_ctrl[ln]] = ln
    for n in range(N):
        j = 0
        for s in range(S):
            if not ok[n, s]:
                continue
            total = 1
            for ln in range(L):
                m = 0
                for kk in range(Kk):
                    if Vok[n, s, ln, kk]:
                        idx[ln, m] = kk
                        m += 1
                cnt[ln] = m
                total *= m
            for a in range(total):
                r = a
                for ln in range(L - 1, -1, -1):
                    digit[ln] = r % cnt[ln]
                    r //= cnt[ln]
                c_slot[n, j] = s
                for ln in range(L):
                    c_k[n, j, ln] = idx[ln, digit[ln]]
                for i in range(nv):
                    ln = ctrl_of[i]
                    Xc[n, j, i] = V[n, s, ln, c_k[n, j, ln]] if ln >= 0 else Q[n, s, i]
                j += 1
        n_c[n] = j
    # per move the candidate pairs' times: 2 sqrt(max_i |dq_i| / amax_i) = max_i 2 sqrt(|dq_i| / amax_i) exactly
    # (sqrt is monotone and correctly rounded), in a cycle kept for every start
    K0 = n_c[0]
    best_all = np.empty((N, kmax))
    back = np.zeros((N, kmax), dtype=np.int32)
    costs = np.empty((nm if cycle else 1, kmax, kmax))
    if cycle:
        for mv in range(nm):
            a = mv
            b = mv + 1 if mv < N - 1 else 0
            for pa in range(n_c[a]):
                for pb in range(n_c[b]):
                    r = 0.0
                    for i in range(nv):
                        r = max(r, abs(Xc[b, pb, i] - Xc[a, pa, i]) / accel[i])
                    costs[mv, pa, pb] = 2.0 * math.sqrt(r)
    flag = False
    if not cycle:
        for c in range(K0):
            best_all[0, c] = 0.0
        for n in range(1, N):
            for pb in range(n_c[n]):
                bv = np.inf
                ba = 0
                for pa in range(n_c[n - 1]):
                    r = 0.0
                    for i in range(nv):
                        r = max(r, abs(Xc[n, pb, i] - Xc[n - 1, pa, i]) / accel[i])
                    v = best_all[n - 1, pa] + 2.0 * math.sqrt(r)
                    if v < bv:
                        bv, ba = v, pa
                best_all[n, pb] = bv
                back[n, pb] = ba
        cur = 0
        bv = best_all[N - 1, 0]
        for c in range(1, n_c[N - 1]):
            if best_all[N - 1, c] < bv:
                bv, cur = best_all[N - 1, c], c
        for c in range(n_c[N - 1]):
            v = best_all[N - 1, c]
            if v != bv and abs(v - bv) <= BAND * bv:
                flag = True
        total = bv
    else:
        # the lower bound of each start: the cycle closed on any start (one backward pass)
        to_end = np.empty(kmax)
        nxt = np.empty(kmax)
        for pa in range(n_c[N - 1]):
            v = np.inf
            for pb in range(K0):
                v = min(v, costs[N - 1, pa, pb])
            to_end[pa] = v
        for mv in range(N - 2, -1, -1):
            for pa in range(n_c[mv]):
                v = np.inf
                for pb in range(n_c[mv + 1]):
                    v = min(v, costs[mv, pa, pb] + to_end[pb])
                nxt[pa] = v
            for pa in range(n_c[mv]):
                to_end[pa] = nxt[pa]
        order = np.argsort(to_end[:K0], kind="mergesort")
        finals = np.full(K0, np.inf)  # each evaluated start's least over its last candidate
        found_t, found_s, found_c = np.inf, K0, 0
        row = np.empty(kmax)
        for oi in range(K0):
            s0 = order[oi]
            if to_end[s0] > found_t * (1 + 1e-12):
                break
            for c in range(n_c[1] if N > 1 else 0):
                row[c] = costs[0, s0, c]
            for mv in range(1, N - 1):
                for pb in range(n_c[mv + 1]):
                    v = np.inf
                    for pa in range(n_c[mv]):
                        v = min(v, row[pa] + costs[mv, pa, pb])
                    nxt[pb] = v
                for pb in range(n_c[mv + 1]):
                    row[pb] = nxt[pb]
            bv, bc = np.inf, 0
            for c in range(n_c[N - 1]):
                v = row[c] + costs[N - 1, c, s0]
                if v < bv:
                    bv, bc = v, c
            finals[s0] = bv
            if bv < found_t or (bv == found_t and s0 < found_s):
                found_t, found_s, found_c = bv, s0, bc
        for s0 in range(K0):
            v = finals[s0]
            if v != found_t and v < np.inf and abs(v - found_t) <= BAND * found_t:
                flag = True  # another start as fast to rounding: the two paths could order them differently
        # the chosen start's chain again, with its back-pointers (the same sums as above)
        s0 = found_s
        for c in range(K0):
            best_all[0, c] = 0.0 if c == s0 else np.inf
        for n in range(1, N):
            for pb in range(n_c[n]):
                bv = np.inf
                ba = 0
                for pa in range(n_c[n - 1]):
                    v = best_all[n - 1, pa] + costs[n - 1, pa, pb]
                    if v < bv:
                        bv, ba = v, pa
                best_all[n, pb] = bv
                back[n, pb] = ba
        cur = found_c
        for c in range(n_c[N - 1]):
            v = best_all[N - 1, c] + costs[N - 1, c, s0]
            if v != found_t and abs(v - found_t) <= BAND * found_t:
                flag = True
        total = found_t
    # the chosen path: a near tie at any of its steps could change it
    for n in range(N - 1, 0, -1):
        pb = cur
        ch = back[n, pb]
        vch = np.inf
        for pa in range(n_c[n - 1]):
            if cycle:
                t = costs[n - 1, pa, pb]
            else:
                r = 0.0
                for i in range(nv):
                    r = max(r, abs(Xc[n, pb, i] - Xc[n - 1, pa, i]) / accel[i])
                t = 2.0 * math.sqrt(r)
            v = best_all[n - 1, pa] + t
            if pa == ch:
                vch = v
        for pa in range(n_c[n - 1]):
            if pa == ch:
                continue
            if cycle:
                t = costs[n - 1, pa, pb]
            else:
                r = 0.0
                for i in range(nv):
                    r = max(r, abs(Xc[n, pb, i] - Xc[n - 1, pa, i]) / accel[i])
                t = 2.0 * math.sqrt(r)
            v = best_all[n - 1, pa] + t
            if v != vch and v < np.inf and abs(v - vch) <= BAND * vch:
                flag = True  # equal ones go to the first, in both paths; a near tie could go either way
        slots[n] = c_slot[n, pb]
        for j in range(nv):
            q[n, j] = u[n, c_slot[n, pb], j]
        for ln in range(L):
            q[n, lane_joint[ln]] += TWO_PI * lane_k[ln, c_k[n, pb, ln]]
        cur = ch
    slots[0] = c_slot[0, cur]
    for j in range(nv):
        q[0, j] = u[0, c_slot[0, cur], j]
    for ln in range(L):
        q[0, lane_joint[ln]] += TWO_PI * lane_k[ln, c_k[0, cur, ln]]
    if flag:
        return np.inf, 1
    return total + nm * overhead, 0


@njit(cache=True)
def _mixed_select(
    ok, u, Q, V, Vok, C, label_map, lane_joint, lane_ctrl, lane_k, ctrl_lane, accel, overhead, cycle,
    slots, slots2, keep, group, failed, failed2, d, caps, reachk, backk, shift, q, q2, qc, no_skip, thr, full_ok,
):  # fmt: skip
    """The numpy path's mixed choice at one base (:meth:`.Evaluator._option` with ``label=None``).

    Where the numpy path gives up on the lanes (more than ``MAX_JOINT_LANES`` wind) it runs its programme over
    every combination (:func:`_full_dp`), here too when ``full_ok`` (the candidates are ``wrap_candidates``').

    Returns:
        (time [s], status): status 0 with ``slots`` and ``q`` the choice, 1 when the numpy path must settle it;
        time inf where some pose has no usable slot.
    """
    N, S = ok.shape
    L = lane_joint.shape[0]
    for n in range(N):
        reach = False
        for s in range(S):
            reach = reach or ok[n, s]
        if not reach:
            return np.inf, 0
    for ln in range(L):
        group[ln] = False
    st = _slot_dp(ok, group, V, Vok, Q, label_map, ctrl_lane, lane_ctrl, accel, cycle, slots)
    if st != 0:
        return np.inf, 1
    T, exact = _along(
        slots, u, Q, V, Vok, ok, C, lane_joint, lane_ctrl, lane_k, ctrl_lane, accel, overhead, cycle,
        d, caps, reachk, backk, shift, failed, q, qc,
    )  # fmt: skip
    if not exact:
        return (
            _full_dp(ok, u, Q, V, Vok, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, slots, q)
            if full_ok
            else (np.inf, 1)
        )
    nf = 0
    for ln in range(L):
        if failed[ln]:
            nf += 1
    if nf == 0:
        return T, 0
    # exact_mixed: only slot sequences of bound below T can be faster
    _through(ok, V, Vok, Q, ctrl_lane, accel, cycle, no_skip, thr)
    nm = N if cycle else N - 1
    cut = T * (1 - PRUNE)
    alone = True
    for n in range(N):
        kept = 0
        for s in range(S):
            t = thr[n, s] + nm * overhead
            if ok[n, s] and abs(t - cut) <= BAND * T:
                return np.inf, 1
            keep[n, s] = ok[n, s] and t < cut
            if keep[n, s]:
                kept += 1
        alone = alone and kept <= 1
    if alone:
        return T, 0
    for ln in range(L):
        group[ln] = failed[ln]
    while True:
        nf = 0
        for ln in range(L):
            if group[ln]:
                nf += 1
        if nf > MAX_JOINT_LANES:
            return (
                _full_dp(ok, u, Q, V, Vok, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, slots, q)
                if full_ok
                else (np.inf, 1)
            )
        st = _slot_dp(keep, group, V, Vok, Q, label_map, ctrl_lane, lane_ctrl, accel, cycle, slots2)
        if st != 0:
            return np.inf, 1
        T2, exact2 = _along(
            slots2, u, Q, V, Vok, ok, C, lane_joint, lane_ctrl, lane_k, ctrl_lane, accel, overhead, cycle,
            d, caps, reachk, backk, shift, failed2, q2, qc,
        )  # fmt: skip
        if not exact2:
            return (
                _full_dp(ok, u, Q, V, Vok, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, slots, q)
                if full_ok
                else (np.inf, 1)
            )
        more = False
        for ln in range(L):
            if failed2[ln] and not group[ln]:
                more = True
                group[ln] = True
        if more:
            continue
        same = True
        for n in range(N):
            same = same and slots2[n] == slots[n]
        if same:
            return T, 0
        if abs(T2 - T) <= BAND * T:
            return np.inf, 1  # a tie the two paths' rounding could break either way
        if T2 < T:
            for n in range(N):
                slots[n] = slots2[n]
                for j in range(q.shape[1]):
                    q[n, j] = q2[n, j]
            return T2, 0
        return T, 0


@njit(cache=True, parallel=True)
def evaluate_mixed(
    X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, cycle, w_singular,
    out_time, out_move, out_lim, out_labels, out_flag, out_ik_reach, n_blocks, ik_kind=0, planar=False,
    full_ok=False,
):  # fmt: skip
    """The ``mixed`` task time at every base, its moves and each pose's branch (see the module docstring).

    Args:
        X: base vectors (M, 6) (x, y, z, w, p, r) [m, rad]; Rw, pw: world tip poses (N, 3, 3), (N, 3) [m];
            the other inputs as :func:`.compiled_kernel.evaluate_bases` (the moves: the chain of the poses,
            closed when ``cycle``).
        out_time (M,) [s] inf where unreachable; out_move (M, moves) [s]; out_lim (M, moves) limiting controller
        joint (-1 where unreachable); out_labels (M, N) each pose's branch (-1); out_flag (M,) 1 where the numpy
        path must redo; out_ik_reach (M,) 1 where every pose has a closed-form solution (limits aside).
        n_blocks: blocks of bases the parallel loop runs over.
        full_ok: the lanes' shifts are the candidates of ``Robot.wrap_candidates`` (no window capped: see
            :func:`.compiled_mixed.full_programme_applies`), so the programme over every combination runs here.
    """
    M = X.shape[0]
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = N if cycle else N - 1
    nblk = min(M, max(n_blocks, 1))
    for blk in prange(nblk):
        u = np.empty((N, S, nv))
        ok = np.zeros((N, S), dtype=np.bool_)
        V = np.zeros((N, S, L, Kk))
        Vok = np.zeros((N, S, L, Kk), dtype=np.bool_)
        Q = np.zeros((N, S, nv))
        us = np.empty((S, nv))
        vs = np.zeros(S, dtype=np.bool_)
        is_lane_joint = np.zeros(nv, dtype=np.bool_)
        is_lane_ctrl = np.zeros(nv, dtype=np.bool_)
        ctrl_lane = np.full(nv, -1, dtype=np.int64)
        for ln in range(L):
            is_lane_joint[lane_joint[ln]] = True
            is_lane_ctrl[lane_ctrl[ln]] = True
            ctrl_lane[lane_ctrl[ln]] = ln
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
        slots = np.zeros(N, dtype=np.int64)
        slots2 = np.zeros(N, dtype=np.int64)
        keep = np.zeros((N, S), dtype=np.bool_)
        group = np.zeros(L, dtype=np.bool_)
        failed = np.zeros(L, dtype=np.bool_)
        failed2 = np.zeros(L, dtype=np.bool_)
        d = np.empty((max(nm, 1), nv))
        caps = np.empty(max(nm, 1))
        reachk = np.zeros((N, Kk), dtype=np.bool_)
        backk = np.zeros((N, Kk), dtype=np.int64)
        shift = np.zeros((N, L), dtype=np.int64)
        q = np.empty((N, nv))
        q2 = np.empty((N, nv))
        qc = np.empty((N, nv))
        no_skip = np.zeros(nv, dtype=np.bool_)
        thr = np.empty((N, S))
        for mb in range(blk * M // nblk, (blk + 1) * M // nblk):
            flag, ikr = _candidates(
                mb, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
                tests, label_map, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
                lo_u, hi_u, lo_c, hi_c, w_singular, ik_kind, planar, is_lane_joint, is_lane_ctrl,
                u, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik,
            )  # fmt: skip
            T, status = _mixed_select(
                ok, u, Q, V, Vok, C, label_map, lane_joint, lane_ctrl, lane_k, ctrl_lane, accel, overhead, cycle,
                slots, slots2, keep, group, failed, failed2, d, caps, reachk, backk, shift, q, q2, qc, no_skip, thr,
                full_ok,
            )  # fmt: skip
            out_flag[mb] = 1 if flag or status != 0 else 0
            out_ik_reach[mb] = 1 if ikr else 0
            out_time[mb] = T
            for mv in range(nm):
                out_move[mb, mv] = np.inf
                out_lim[mb, mv] = -1
            for n in range(N):
                out_labels[mb, n] = -1
            if status != 0 or not T < np.inf:
                continue
            for n in range(N):
                out_labels[mb, n] = label_map[slots[n]]
                for i in range(nv):
                    acc = 0.0
                    for j in range(nv):
                        acc += C[i, j] * q[n, j]
                    qc[n, i] = acc
            for mv in range(nm):
                a = mv
                b = mv + 1 if mv < N - 1 else 0
                tm = -1.0
                li = -1
                for i in range(nv):
                    t = 2.0 * math.sqrt(abs(qc[b, i] - qc[a, i]) / accel[i])
                    if t > tm:
                        tm = t
                        li = i
                out_move[mb, mv] = tm + overhead
                out_lim[mb, mv] = li
