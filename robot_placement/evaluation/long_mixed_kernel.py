"""The kernel of :mod:`.long_mixed` (numba): one base's ``mixed`` choice, each pose's slot and 2-pi turns.

:func:`choice_given` runs, for one base, the numpy path's exact mixed selection of :mod:`.compiled_mixed_kernel`
(the bound's Viterbi, the lanes along its slots, the slot-and-lane programme, the programme over every
combination) on the numpy path's own candidates (its IK solutions, limits and wraps), and returns the choice
instead of its time alone: the slot of every pose and the turns (integers k of u + 2 pi k) of every joint, so
that the caller builds the configurations from the numpy path's own solutions (:meth:`.long_mixed.LongMixed.options`).

:func:`mixed_choice` makes the same choice from the targets alone (the kernels' own IK, FK check, labels and
wraps, :func:`.compiled_mixed_kernel._candidates`, then the same selection with its near-tie bands on): the
compiled one-base evaluation's mixed note (:mod:`.single_compiled`) uses it.

Concurrency: each call allocates its own scratch and writes only its own outputs. Compiled on first use and
cached on disk (``cache=True``); numba's cache does not see changes in :mod:`.compiled_mixed_kernel` or
:mod:`.compiled_kernel`: after editing those, touch this file too.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .compiled_kernel import TWO_PI
from .compiled_mixed_kernel import BAND, MAX_BACK, _candidates, _mixed_select

# move costs a cycle's programme over every combination keeps for one base (8 bytes each: 256 MiB), against the
# compiled core's 32 MiB per thread: one base at a time here (a UR10 cycle of 100 poses, 256 candidates a pose: 52 MiB)
MAX_COSTS = 1 << 25


@njit(cache=True)
def choice_given(
    ok, u, Q, V, Vok, label_map, C, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, full_ok, exact_full,
    out_slots, out_turns,
):  # fmt: skip
    """The numpy path's ``mixed`` choice at one base from the numpy path's own candidates (no IK here).

    The selection of :func:`.compiled_mixed_kernel._mixed_select` (the compiled mixed core's), on the arrays of
    :class:`.wraps.Candidates` of one base: the same inputs bit for bit, so that the Viterbi's sums and ties are the
    numpy path's (the same elementwise operations in the same order) and no near tie of it needs the numpy path:
    its band is off. So is the band of the programme over every combination where ``exact_full`` (the candidates'
    controller angles are the numpy path's own: an identity controller map, see :mod:`.long_mixed`). The ties on
    the time of the chosen slots keep their band (the numpy path sums the moves pairwise).

    Args:
        ok (N, S), u (N, S, nv), Q (N, S, nv), V (N, S, L, K), Vok (N, S, L, K): the candidates of the base
            (:class:`.wraps.Candidates`, its lanes ``lane_joint``, ``lane_ctrl``, ``lane_k`` (L, K)) [rad].
        label_map: the branch of each slot (S,); C, accel, overhead, cycle, full_ok as
            :func:`.compiled_mixed_kernel.evaluate_mixed` (the moves: the chain of the poses, closed when ``cycle``).
        out_slots: (N,) int64, written with each pose's solution slot.
        out_turns: (N, nv) int64, written with each joint's turns k (the configuration of pose n is
            ``u[n, slot] + 2 pi k``).

    Returns:
        (time [s], status): status 0 with the outputs written, 1 for the numpy path (a tie on the time of the
        chosen slots, a programme too big, no choice reaching every pose).
    """
    full_band = BAND
    if exact_full:
        full_band = -1.0
    return _choose(
        ok, u, Q, V, Vok, label_map, C, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, full_ok,
        -1.0, full_band, MAX_COSTS, out_slots, out_turns,
    )  # fmt: skip


@njit(cache=True)
def _choose(
    ok, u, Q, V, Vok, label_map, C, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, full_ok,
    slot_band, full_band, max_costs, out_slots, out_turns,
):  # fmt: skip
    """:func:`.compiled_mixed_kernel._mixed_select` on one base's candidates with the given near-tie bands and cost
    limit, its choice written as slots and turns (:func:`choice_given`, :func:`mixed_choice`)."""
    N, S = ok.shape
    nv = C.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    nm = N if cycle else N - 1
    ctrl_lane = np.full(nv, -1, dtype=np.int64)
    for ln in range(L):
        ctrl_lane[lane_ctrl[ln]] = ln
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
    T, status = _mixed_select(
        ok, u, Q, V, Vok, C, label_map, lane_joint, lane_ctrl, lane_k, ctrl_lane, accel, overhead, cycle,
        slots, slots2, keep, group, failed, failed2, d, caps, reachk, backk, shift, q, q2, qc, no_skip, thr,
        full_ok, slot_band, full_band, max_costs,
    )  # fmt: skip
    if status != 0 or not T < np.inf:
        return T, 1
    for n in range(N):
        out_slots[n] = slots[n]
        for j in range(nv):
            out_turns[n, j] = round((q[n, j] - u[n, slots[n], j]) / TWO_PI)
    return T, 0


@njit(cache=True)
def mixed_choice(
    R_b, p_b, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
    tests, label_map, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
    lo_u, hi_u, lo_c, hi_c, accel, overhead, cycle, w_singular, out_slots, out_turns, ik_kind=0, planar=False,
    full_ok=False,
):  # fmt: skip
    """The numpy path's ``mixed`` choice at one base, from its targets in the base frame.

    Args:
        R_b, p_b: the tip targets in the base frame (N, 3, 3), (N, 3) [m]; the other inputs as
            :func:`.compiled_mixed_kernel.evaluate_mixed` (the moves: the chain of the poses, closed when ``cycle``).
        out_slots: (N,) int64, written with each pose's solution slot.
        out_turns: (N, nv) int64, written with each joint's turns k (the configuration of pose n is
            ``u[n, slot] + 2 pi k``, u with the lanes' fixed turns, as :func:`.wraps.candidates` gives it).

    Returns:
        (time [s], status): status 0 with the outputs written; 1 where the kernel cannot vouch for the numpy
        path's answer (every flag of :func:`.compiled_mixed_kernel.evaluate_mixed`) or no choice reaches
        every pose (the numpy path writes that answer and its error).
    """
    N = R_b.shape[0]
    nv = C.shape[0]
    S = label_map.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    X = np.zeros((1, 6))  # the base at the identity: the targets are R_b, p_b exactly
    u = np.empty((N, S, nv))
    ok = np.zeros((N, S), dtype=np.bool_)
    V = np.zeros((N, S, L, Kk))
    Vok = np.zeros((N, S, L, Kk), dtype=np.bool_)
    Q = np.zeros((N, S, nv))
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
    flag, _ = _candidates(
        0, X, R_b, p_b, geo, chain_R, chain_p, axes, K, K2, revolute, tip_joint, tip_R, tip_p, reach,
        tests, label_map, C, fixed_k, lane_joint, lane_ctrl, lane_sign, lane_k, lane_k_ok,
        lo_u, hi_u, lo_c, hi_c, w_singular, ik_kind, planar, is_lane_joint, is_lane_ctrl,
        u, ok, V, Vok, Q, us, vs, edge, o, z, Rt, pt, J, Rb_, R, p, w_fk, w_ik,
    )  # fmt: skip
    if flag:
        return np.inf, 1
    return _choose(
        ok, u, Q, V, Vok, label_map, C, lane_joint, lane_ctrl, lane_k, accel, overhead, cycle, full_ok,
        BAND, BAND, MAX_BACK, out_slots, out_turns,
    )  # fmt: skip
