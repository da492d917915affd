"""Kernels of the cell's compiled path (numba): every option's configurations from the compiled core.

:func:`option_configurations` runs the compiled core's kernel base by base (:func:`.compiled_kernel._block`: the
closed-form IK of every pose, the checks, the wraps and each option's time, eq. 1-5) and keeps what the
obstacle-free call throws away: each option's chosen configurations (the URDF values the robot is driven to),
so that :mod:`.cell_compiled` can check them for collisions, best first. The arithmetic is the compiled core's
own (the same function), so the times are the obstacle-free compiled call's bit for bit.

Compiled on first use and cached on disk (``cache=True``); ``import robot_placement`` imports no numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..ik import POSITION_TOL, ROTATION_TOL
from .compiled_kernel import CHECK_MARGIN, _block, _fk


@njit(cache=True)
def _solved_poses(
    mb, X, Rw, pw, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, planar, checked, u, valid,
    o, z, Rt, pt, R, p, w_fk,
):  # fmt: skip
    """Whether every pose of base mb has an IK solution (joint limits aside): 1, 0, or -1 when undecided.

    After :func:`.compiled_kernel._block` (its scratch ``u``, ``valid``): the numpy path's ``ik_reach``
    (:meth:`.Evaluator._options`). With ``checked`` (several options: the numpy path solves with the FK check) a
    solution counts when its FK check passes by the kernel's margin; one that does not is undecided (-1: the
    numpy path polishes or drops it). Without (one option: the numpy path's unchecked fast mode) every closed-form
    solution counts.
    """
    N = Rw.shape[0]
    S = valid.shape[1]
    cw, sw = math.cos(X[mb, 3]), math.sin(X[mb, 3])
    cp, sp = math.cos(X[mb, 4]), math.sin(X[mb, 4])
    cr, sr = math.cos(X[mb, 5]), math.sin(X[mb, 5])
    Rb = np.empty((3, 3))
    Rb[0, 0], Rb[0, 1], Rb[0, 2] = cr * cp, cr * sp * sw - sr * cw, cr * sp * cw + sr * sw
    Rb[1, 0], Rb[1, 1], Rb[1, 2] = sr * cp, sr * sp * sw + cr * cw, sr * sp * cw - cr * sw
    Rb[2, 0], Rb[2, 1], Rb[2, 2] = -sp, cp * sw, cp * cw
    out = 1
    for n in range(N):
        solved = False
        undecided = False
        for s in range(S):
            if not valid[n, s]:
                continue
            if not checked:
                solved = True
                break
            for i in range(3):
                for j in range(3):
                    R[i, j] = Rb[0, i] * Rw[n, 0, j] + Rb[1, i] * Rw[n, 1, j] + Rb[2, i] * Rw[n, 2, j]
            d0, d1, d2 = pw[n, 0] - X[mb, 0], pw[n, 1] - X[mb, 1], pw[n, 2] - X[mb, 2]
            for i in range(3):
                p[i] = (Rb[0, i] * d0 + Rb[1, i] * d1) + Rb[2, i] * d2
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
            if dp <= CHECK_MARGIN * POSITION_TOL and angle <= CHECK_MARGIN * ROTATION_TOL:
                solved = True
                break
            undecided = True
        if not solved:
            if undecided:
                return -1
            out = 0
    return out


@njit(cache=True, parallel=True)
def option_configurations(
    X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
    out_times, out_move, out_lim, out_pick, out_flag, out_q, out_reach, n_blocks, ik_kind=0, planar=False,
):  # fmt: skip
    """:func:`.compiled_kernel.evaluate_bases` (same arguments and outputs), plus ``out_q``.

    Args:
        out_q: each option's configurations at each base, shape (M, B, N, nv), URDF [rad]; only the rows of
            options with a finite ``out_times`` are meaningful (the others hold whatever the scratch held).
        out_reach: at a base with no option (every ``out_times`` inf) and not flagged, 1 where every pose has
            an IK solution on the options' branches, joint limits aside (:func:`_solved_poses`; the status
            ``joint limit``), else 0; an undecided base is flagged.
    """
    M = X.shape[0]
    N = Rw.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    B = option_slots.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = starts.shape[0]
    nblk = min(M, max(n_blocks, 1))
    for blk in prange(nblk):
        # the scratch of evaluate_bases, one block's, reused base after base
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
        for mb in range(blk * M // nblk, (blk + 1) * M // nblk):
            _block(
                mb, mb + 1, X, Rw, pw, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
                tests, label_map, option_slots, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
                lo_u, hi_u, lo_c, hi_c, accel, overhead, starts, ends, cycle, w_singular,
                out_times, out_move, out_lim, out_pick, out_flag,
                u, valid, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik, need,
                qb, qopt, shift, reachk, back, dmin, is_lane_joint, is_lane_ctrl, ik_kind, planar, dl, failed,
            )  # fmt: skip
            finite = False
            for bo in range(B):
                finite = finite or out_times[mb, bo] < np.inf
                for n in range(N):
                    for j in range(nv):
                        out_q[mb, bo, n, j] = qopt[bo, n, j]
            out_reach[mb] = 0
            if not finite and out_flag[mb] == 0:
                r = _solved_poses(
                    mb, X, Rw, pw, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, planar, B > 1,
                    u, valid, o, z, Rt, pt, R, p, w_fk,
                )  # fmt: skip
                if r < 0:
                    out_flag[mb] = 1
                else:
                    out_reach[mb] = r
