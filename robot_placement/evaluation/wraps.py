"""Joint wraps and branch choice: which representation of each IK solution a task uses.

A revolute joint shifted by 2 pi reaches the same pose; where a joint's range
spans more than 2 pi (J4, J6 at +-360 deg, every UR joint) several
representations are in the limits and the task time depends on the choice.
The exact choice minimizes

    sum over moves m of  max_i t_i(|dq_im|) + overhead   (eq. 2, summed over the task)

over the solution slot of every pose (one per branch, or any for ``mixed``)
and the wraps of every joint. Two facts make this cheap and still exact:

* a joint whose URDF column of the controller map is a unit vector (every
  joint of most arms; J4 and J6 of the S-800, whose J2/J3 coupling involves
  joints with a single representation) can be wrapped on its own: its shifts
  change only its own controller angle. Such a joint is a *lane*;
* for a fixed sequence of slots, the task time is bounded below by
  ``sum_m max_i t_i(d_im)`` with ``d_im`` the least |dq_im| over the lane's
  shifts at the two ends of move m. When one sequence of shifts reaches that
  least value in every move of every lane, the bound is the exact minimum.

:func:`along_path` computes the bound and checks (and traces) such a sequence
with a small dynamic programme per lane (at most a few shifts per pose). Where
none exists (rare: a lane wound past its range over several moves), the caller
falls back to the dynamic programme over every combination
(:func:`select_wraps`), as for robots whose lanes are coupled by the
controller map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import wrap_angles
from .arrays import all_short, any_short, at_slots, reduce_short
from .dp import is_cycle, lane_dp, lanes_min_dp

TOL = 1e-9  # [rad] limit tolerance, as the IK's
MAX_TURNS = 3  # shifts of at most 3 turns each way are considered for one joint
MAX_JOINT_LANES = 3  # lanes that wind at one base, chosen together by one product-state DP


@dataclass(frozen=True, eq=False)
class Lanes:
    """How the joints of a robot can be wrapped (cached per evaluator).

    Attributes:
        fixed_k: the one 2-pi shift of each non-lane joint (0 for lanes), shape (nv,).
        joint: URDF index of each lane, shape (L,).
        ctrl: controller index each lane moves, shape (L,).
        sign: +-1, the controller map's entry, shape (L,).
        k: shifts of each lane (padded), shape (L, K).
        k_ok: which entries of ``k`` exist, shape (L, K).
        separable: False when a multi-wrap joint's column of the controller map is not a unit
            vector; then every selection takes the full dynamic programme.
    """

    fixed_k: np.ndarray
    joint: np.ndarray
    ctrl: np.ndarray
    sign: np.ndarray
    k: np.ndarray
    k_ok: np.ndarray
    separable: bool


def lanes_of(robot) -> Lanes:
    """The lanes of a robot from its URDF limits and controller map, built once per robot and kept on it.

    Every evaluator asks (``rp.evaluate`` builds one per call); the limits and the map do not change after
    the robot is loaded. The arrays are read-only.
    """
    lanes = robot.__dict__.get("_lanes")
    if lanes is None:
        lanes = _lanes(robot)
        for arr in (lanes.fixed_k, lanes.joint, lanes.ctrl, lanes.sign, lanes.k, lanes.k_ok):
            arr.flags.writeable = False
        robot._lanes = lanes
    return lanes


def _lanes(robot) -> Lanes:
    """:func:`lanes_of`, computed."""
    nv = robot.nv
    fixed_k = np.zeros(nv, dtype=int)
    lanes: list[tuple[int, int, float, list[int]]] = []
    separable = True
    for j in range(nv):
        if not robot.revolute[j]:
            continue
        lo, hi = robot.urdf_lower[j] - TOL, robot.urdf_upper[j] + TOL
        # shifts k whose (-pi, pi] + 2 pi k meets [lo, hi]
        k_lo = max(int(np.ceil((lo - np.pi) / (2 * np.pi))), -MAX_TURNS)
        k_hi = min(int(np.floor((hi + np.pi) / (2 * np.pi))), MAX_TURNS)
        ks = [k for k in range(k_lo, k_hi + 1) if -np.pi + 2 * np.pi * k < hi and np.pi + 2 * np.pi * k >= lo]
        if len(ks) <= 1:
            fixed_k[j] = ks[0] if ks else 0
            continue
        col = robot.C[:, j]
        rows = np.nonzero(col)[0]
        if len(rows) != 1 or abs(abs(col[rows[0]]) - 1.0) > 1e-12 or any(lane[1] == rows[0] for lane in lanes):
            separable = False
            rows = rows[:1] if len(rows) else np.array([j])
        lanes.append((j, int(rows[0]), float(np.sign(col[rows[0]]) or 1.0), ks))
    K = max((len(lane[3]) for lane in lanes), default=1)
    k = np.zeros((len(lanes), K), dtype=int)
    k_ok = np.zeros((len(lanes), K), dtype=bool)
    for i, lane in enumerate(lanes):
        k[i, : len(lane[3])] = lane[3]
        k_ok[i, : len(lane[3])] = True
    return Lanes(
        fixed_k,
        np.array([lane[0] for lane in lanes], dtype=int),
        np.array([lane[1] for lane in lanes], dtype=int),
        np.array([lane[2] for lane in lanes]),
        k,
        k_ok,
        separable,
    )


@dataclass(frozen=True, eq=False)
class Candidates:
    """The solution slots of M bases x N poses with their wrap options.

    Attributes:
        u: URDF values with the non-lane shifts applied [rad], shape (M, N, S, nv).
        Q: controller angles of ``u`` (lanes unshifted) [rad], shape (M, N, S, nv).
        V: controller angle of each lane under each shift [rad], shape (M, N, S, L, K).
        V_ok: shift inside the URDF and controller limits, shape (M, N, S, L, K).
        ok: slot is an IK solution with every joint inside its limits, shape (M, N, S).
        C: the controller map ``q_c = C u``, shape (nv, nv).
        lanes: the lanes with more than one shift in use in this batch (the others are folded
            into ``u`` and ``Q``).
    """

    u: np.ndarray
    Q: np.ndarray
    V: np.ndarray
    V_ok: np.ndarray
    ok: np.ndarray
    C: np.ndarray
    lanes: Lanes


def to_controller(u: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Controller angles ``u @ C.T`` [rad] of URDF values u, shape (..., nv).

    One (n, nv) @ (nv, nv) product: numpy multiplies a stack of small matrices one by one,
    5-8x slower here.
    """
    return (u.reshape(-1, u.shape[-1]) @ C.T).reshape(u.shape)


def candidates(robot, lanes: Lanes, u: np.ndarray, valid: np.ndarray) -> Candidates:
    """Wrap options of IK solutions u [rad], shape (M, N, S, nv), valid shape (M, N, S).

    Long on purpose: one pass over the batch that builds only the arrays a lane needs (see docs/evaluation.md,
    Speed).
    """
    u = np.asarray(u, dtype=float)
    # the shifts are counted from (-pi, pi]; solvers may return any 2-pi representation
    u = wrap_angles(u) if robot.revolute.all() else np.where(robot.revolute, wrap_angles(u), u)
    if lanes.fixed_k.any():
        u = u + 2 * np.pi * lanes.fixed_k
    Q = to_controller(u, robot.C)
    lo_u, hi_u = robot.urdf_lower - TOL, robot.urdf_upper + TOL
    lo_c, hi_c = robot.lower - TOL, robot.upper + TOL
    ok = np.array(valid, dtype=bool)
    # the joints and controller rows that are not lanes have one representation: check it
    for j in sorted(set(range(robot.nv)) - set(lanes.joint.tolist())):
        ok &= (u[..., j] >= lo_u[j]) & (u[..., j] <= hi_u[j])
    for i in sorted(set(range(robot.nv)) - set(lanes.ctrl.tolist())):
        ok &= (Q[..., i] >= lo_c[i]) & (Q[..., i] <= hi_c[i])
    shift = 2 * np.pi * lanes.k  # (L, K)
    L, K = shift.shape
    uj, Vj = u[..., lanes.joint], Q[..., lanes.ctrl]  # (M, N, S, L)
    lo_uj, hi_uj = lo_u[lanes.joint][:, None], hi_u[lanes.joint][:, None]
    lo_cj, hi_cj = lo_c[lanes.ctrl][:, None], hi_c[lanes.ctrl][:, None]
    sshift = lanes.sign[:, None] * shift
    # the shifts that can be inside the limits at some slot of this batch, from each lane's range
    # over the slots (a necessary condition: x + s is monotonic in x): a lane with at most one
    # (a +-180 deg joint is a lane only at the very limit) needs no (M, N, S, L, K) arrays
    if ok.any() and L:
        okl = ok[..., None]
        u_lo, u_hi = np.where(okl, uj, np.inf).min(axis=(0, 1, 2)), np.where(okl, uj, -np.inf).max(axis=(0, 1, 2))
        v_lo, v_hi = np.where(okl, Vj, np.inf).min(axis=(0, 1, 2)), np.where(okl, Vj, -np.inf).max(axis=(0, 1, 2))
        possible = (
            lanes.k_ok
            & (u_lo[:, None] + shift <= hi_uj)
            & (u_hi[:, None] + shift >= lo_uj)
            & (v_lo[:, None] + sshift <= hi_cj)
            & (v_hi[:, None] + sshift >= lo_cj)
        )
    else:
        possible = np.zeros((L, K), dtype=bool)
    n_possible = possible.sum(axis=1)
    full, single = np.nonzero(n_possible >= 2)[0], np.nonzero(n_possible == 1)[0]
    if (n_possible == 0).any():
        ok[:] = False  # a lane with no shift inside its limits at any slot
    used = np.zeros((L, K), dtype=bool)  # the shifts in use at the slots that remain
    if single.size:  # a lane with one possible shift: its limits at that shift, (M, N, S, L_single)
        a_single = np.argmax(possible[single], axis=1)
        x = uj[..., single] + shift[single, a_single]
        v = Vj[..., single] + sshift[single, a_single]
        single_ok = (x >= lo_uj[single, 0]) & (x <= hi_uj[single, 0])
        single_ok &= (v >= lo_cj[single, 0]) & (v <= hi_cj[single, 0])
        ok &= all_short(single_ok, -1)
    if full.size:
        V = Vj[..., full][..., None] + sshift[full]  # (M, N, S, L_full, K)
        x = uj[..., full][..., None] + shift[full]
        V_ok = lanes.k_ok[full] & (x >= lo_uj[full]) & (x <= hi_uj[full]) & (V >= lo_cj[full]) & (V <= hi_cj[full])
        ok &= all_short(any_short(V_ok, -1), -1)
        used[full] = (V_ok & ok[..., None, None]).any(axis=(0, 1, 2))
    if single.size:
        used[single, a_single] = (single_ok & ok[..., None]).any(axis=(0, 1, 2))
    # a lane with one shift in use is folded into u and Q
    keep = used.sum(axis=1) >= 2
    for lane in np.nonzero(~keep)[0]:
        a = int(np.argmax(used[lane]))
        u[..., lanes.joint[lane]] += shift[lane, a]
        Q[..., lanes.ctrl[lane]] += lanes.sign[lane] * shift[lane, a]
    kept = np.nonzero(keep)[0]
    K = max(int(used[keep].sum(axis=1).max(initial=1)), 1)
    idx = np.zeros((len(kept), K), dtype=int)
    k_ok = np.zeros((len(kept), K), dtype=bool)
    for r, lane in enumerate(kept):
        cols = np.nonzero(used[lane])[0]
        idx[r, : len(cols)], k_ok[r, : len(cols)] = cols, True
    k = lanes.k[kept[:, None], idx] if len(kept) else np.zeros((0, 1), dtype=int)
    batch = Lanes(lanes.fixed_k, lanes.joint[keep], lanes.ctrl[keep], lanes.sign[keep], k, k_ok, lanes.separable)
    if not len(kept):
        return Candidates(
            u, Q, np.zeros((*ok.shape, 0, 1)), np.zeros((*ok.shape, 0, 1), dtype=bool), ok, robot.C, batch
        )
    # kept lanes are full lanes (a single lane uses at most one shift): their rows in V
    at = np.searchsorted(full, kept)[:, None]
    return Candidates(u, Q, V[..., at, idx], V_ok[..., at, idx] & k_ok, ok, robot.C, batch)


def _gather(a: np.ndarray, pose: int, slot: np.ndarray) -> np.ndarray:
    """a[m, pose, slot[m, ...]] for an array a of shape (M, N, S, ...); slot shape (M, ...)."""
    M = a.shape[0]
    if a.shape[2] == 1 and slot.shape == (M,):  # one slot per pose: a view
        return a[:, pose, 0]
    m = np.arange(M).reshape((M,) + (1,) * (slot.ndim - 1))
    return a[m, pose, slot]


def move_bound(c: Candidates, pa: int, pb: int, sa: np.ndarray, sb: np.ndarray):
    """Least |dq| per controller joint of the move pa -> pb over the lane shifts [rad].

    Args:
        sa, sb: slot indices at the two poses, shapes broadcastable to (M, ...).

    Returns:
        d: shape (M, ..., nv); inf where a lane has no pair of valid shifts.
    """
    lanes = c.lanes
    sa, sb = np.broadcast_arrays(sa, sb)
    d = np.abs(_gather(c.Q, pb, sb) - _gather(c.Q, pa, sa))
    if lanes.joint.size:
        Va, Vb = _gather(c.V, pa, sa), _gather(c.V, pb, sb)  # (M, ..., L, K)
        oka, okb = _gather(c.V_ok, pa, sa), _gather(c.V_ok, pb, sb)
        D = np.abs(Vb[..., None, :] - Va[..., :, None])
        D = np.where(oka[..., :, None] & okb[..., None, :], D, np.inf)
        d[..., lanes.ctrl] = D.min(axis=(-1, -2))
    return d


@dataclass(frozen=True, eq=False)
class Selection:
    """The chosen slots and wraps of M bases.

    Attributes:
        time: task time of the configurations ``q`` [s], shape (M,); inf where the slots cannot be used.
        slots: slot of each pose, shape (M, N).
        q: URDF joint values of each pose [rad], shape (M, N, nv).
        exact: False where the wraps of these slots were not chosen exactly (more than
            ``MAX_JOINT_LANES`` lanes wind, or coupled lanes: the caller runs :func:`select_wraps`),
            shape (M,). True means least for these slots; :func:`exact_mixed` makes it least over
            every slot sequence too.
        failed: lanes that did not reach their least motion in every move (their shifts were
            chosen by the true-cost dynamic programme), shape (M, L).
    """

    time: np.ndarray
    slots: np.ndarray
    q: np.ndarray
    exact: np.ndarray
    failed: np.ndarray


def along_path(c: Candidates, time_model, moves, slots: np.ndarray) -> Selection:
    """Bound, exactness and wraps of the task for given slots, shape (M, N) (moves: the task's chain).

    Long on purpose: the per-lane programme and the product programme of failing lanes share the slots' views.

    Each lane first looks for shifts reaching its least motion in every move (the
    natural choice, and exact when every lane finds one). Where one lane cannot (a
    joint that would wind a full turn over a cycle), the other lanes keep their least
    motions, which is optimal whatever that lane does (the task time grows with every
    |dq|), and that lane's shifts are chosen by a dynamic programme on the true cost
    ``sum_m max(T_m, t_lane(|dq_m|))``, with T_m the slowest other joint of move m; up to
    ``MAX_JOINT_LANES`` such lanes at one base are chosen together (their shifts as one state).
    More are left to :func:`select_wraps` (not exact).
    The time returned is computed from the chosen configurations.
    """
    lanes = c.lanes
    M, N = slots.shape
    cycle = is_cycle(moves, N)
    ds = [move_bound(c, pa, pb, slots[:, pa], slots[:, pb]) for pa, pb in moves]  # (M, nv) each
    usable = all_short(at_slots(c.ok, slots), 1)
    q = at_slots(c.u, slots)
    base_ok = usable & lanes.separable
    for d in ds:
        base_ok &= all_short(np.isfinite(d), 1)
    L = lanes.k.shape[0]
    failed = np.zeros((M, L), dtype=bool)
    views = []
    for lane in range(L):
        V = at_slots(c.V[..., lane, :], slots)  # (M, N, K)
        ok = at_slots(c.V_ok[..., lane, :], slots)
        views.append((V, ok))
        # a base with one valid shift at every pose has one sequence, which reaches the bound
        # (the bound is that sequence's motion); the others take the dynamic programme
        shifts, feasible = np.argmax(ok, axis=2), all_short(any_short(ok, 2), 1)
        rows = np.nonzero(any_short(ok.sum(axis=2) > 1, 1))[0]
        if len(rows):
            strict = [d[rows, lanes.ctrl[lane]] * (1.0 + 1e-12) + 1e-300 for d in ds]
            feasible[rows], shifts[rows] = lane_dp(V[rows], ok[rows], strict, moves, cycle)
        failed[:, lane] = base_ok & ~feasible
        q[:, :, lanes.joint[lane]] += 2 * np.pi * lanes.k[lane][shifts]
    exact = base_ok & (failed.sum(axis=1) <= MAX_JOINT_LANES)
    groups: dict[tuple[int, ...], list[int]] = {}
    for m in np.nonzero(exact & failed.any(axis=1))[0]:
        groups.setdefault(tuple(np.nonzero(failed[m])[0]), []).append(int(m))
    for group, members in groups.items():
        rows = np.array(members)
        ctrl = [lanes.ctrl[lane] for lane in group]
        others = []
        for d in ds:
            t = time_model.joint_times(d[rows])
            t[:, ctrl] = 0.0
            others.append(t.max(axis=1))
        shifts = lanes_min_dp(
            [views[lane][0][rows] for lane in group],
            [views[lane][1][rows] for lane in group],
            others,
            [lambda D, i=i: joint_time(time_model, i, D) for i in ctrl],
            moves,
            cycle,
        )
        for lane, sh in zip(group, shifts, strict=True):
            j = lanes.joint[lane]
            q[rows, :, j] = np.take_along_axis(c.u[rows], slots[rows, :, None, None], axis=2)[:, :, 0, j]
            q[rows, :, j] += 2 * np.pi * lanes.k[lane][sh]
    qc = to_controller(q, c.C)
    starts = [a for a, _ in moves]
    ends = [b for _, b in moves]
    total = reduce_short(np.maximum, time_model.joint_times(qc[:, ends] - qc[:, starts]), -1).sum(axis=-1)
    total += len(moves) * time_model.move_overhead_s  # a constant per move (the fanuc filter), 0 for paper
    total[~usable] = np.inf
    return Selection(total, slots, q, exact, failed)


def joint_time(time_model, i: int, dq: np.ndarray) -> np.ndarray:
    """t_i of joint i alone for motions dq [rad], any shape."""
    full = np.zeros(dq.shape + (time_model.nv,))
    full[..., i] = dq
    return time_model.joint_times(full)[..., i]
