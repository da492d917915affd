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

from .kinematics import wrap_angles

TOL = 1e-9  # [rad] limit tolerance, as the IK's
MAX_TURNS = 3  # shifts of at most 3 turns each way are considered for one joint
MAX_DP_CELLS = 2_000_000
MAX_JOINT_LANES = 3  # lanes that wind at one base, chosen together by one product-state DP
PRODUCT_DP_VALUES = 1 << 22  # bases x states^3 of one batch of the slot-and-lane programme (32 MB a float array)
SHORT_AXIS = 16  # reductions over axes up to this length are written as elementwise calls (see reduce_short)


def _entries(a: np.ndarray, axis: int) -> list[np.ndarray]:
    """The views ``a[..., k, ...]`` along an axis (np.moveaxis costs more than the indexing)."""
    axis %= a.ndim
    head = (slice(None),) * axis
    return [a[(*head, k)] for k in range(a.shape[axis])]


def reduce_short(ufunc, a: np.ndarray, axis: int) -> np.ndarray:
    """``ufunc.reduce(a, axis)`` for an order-free ufunc (maximum, minimum, logical_and, logical_or).

    Over a short axis (joints, poses, slots) it is one elementwise call per entry: numpy's
    reduction along an axis of 2-6 entries costs 10-30x more. Exact: these ufuncs do not round.
    """
    a = np.asarray(a)
    n = a.shape[axis]
    if n == 0 or n > SHORT_AXIS:
        return ufunc.reduce(a, axis=axis)
    first, *rest = _entries(a, axis)
    out = first.copy()
    for x in rest:
        ufunc(out, x, out=out)
    return out


def any_short(a: np.ndarray, axis: int) -> np.ndarray:
    """``a.any(axis)`` over a short axis (:func:`reduce_short`)."""
    return reduce_short(np.logical_or, a, axis)


def all_short(a: np.ndarray, axis: int) -> np.ndarray:
    """``a.all(axis)`` over a short axis (:func:`reduce_short`)."""
    return reduce_short(np.logical_and, a, axis)


def argmax_short(a: np.ndarray, axis: int) -> np.ndarray:
    """``np.argmax(a, axis)`` (the first index of the largest; a without NaN) over a short axis."""
    a = np.asarray(a)
    n = a.shape[axis]
    if n == 0 or n > SHORT_AXIS:
        return np.argmax(a, axis=axis)
    first, *rest = _entries(a, axis)
    best, index = first.copy(), np.zeros(first.shape, dtype=np.intp)
    for k, x in enumerate(rest, start=1):
        more = x > best
        index[more] = k
        best[more] = x[more]
    return index


def at_slots(a: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """``a[m, k, slots[m, k]]`` of an array a of shape (M, N, S, ...) for slots (M, N): shape (M, N, ...), a copy."""
    M, N = slots.shape
    if a.shape[2] == 1:  # one slot per pose (a closed form's single branch): nothing to choose
        return a[:, :, 0].copy()
    flat = a.reshape(M * N, *a.shape[2:])
    return flat[np.arange(M * N), slots.ravel()].reshape(M, N, *a.shape[3:])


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
    """The lanes of a robot from its URDF limits and controller map."""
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
    """Wrap options of IK solutions u [rad], shape (M, N, S, nv), valid shape (M, N, S)."""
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
    cycle = len(moves) == N and N > 1 and moves[-1] == (N - 1, 0)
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
            feasible[rows], shifts[rows] = _lane_dp(V[rows], ok[rows], strict, moves, cycle)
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
        shifts = _lanes_min_dp(
            [views[lane][0][rows] for lane in group],
            [views[lane][1][rows] for lane in group],
            others,
            [lambda D, i=i: _joint_time(time_model, i, D) for i in ctrl],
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


def _joint_time(time_model, i: int, dq: np.ndarray) -> np.ndarray:
    """t_i of joint i alone for motions dq [rad], any shape."""
    full = np.zeros(dq.shape + (time_model.nv,))
    full[..., i] = dq
    return time_model.joint_times(full)[..., i]


def _lanes_min_dp(Vs, oks, others: list[np.ndarray], lane_times, moves, cycle: bool) -> list[np.ndarray]:
    """Shifts of a few lanes minimizing ``sum_m max(others_m, max_l t_l(|dq_lm|))`` (the other joints fixed).

    The lanes' shifts are one product state (at most ``K ** MAX_JOINT_LANES`` of them), so lanes
    that each wind over the task are chosen together, exactly.

    Args:
        Vs, oks: per lane, its angle under each shift [rad] and its validity, shape (M, N, K).
        others: per move, the time of the slowest joint outside these lanes [s], shape (M,).
        lane_times: per lane, |dq| [rad] -> its joint time [s].

    Returns:
        per lane, the shift index of each pose, shape (M, N).
    """
    M, N, _ = Vs[0].shape
    Ks = [V.shape[2] for V in Vs]
    index = np.unravel_index(np.arange(int(np.prod(Ks))), Ks)  # per lane, its shift in each product state
    V = [Vl[:, :, a] for Vl, a in zip(Vs, index, strict=True)]  # (M, N, P) each
    ok = np.all([okl[:, :, a] for okl, a in zip(oks, index, strict=True)], axis=0)
    P = ok.shape[2]

    def cost(i, pa, pb):  # (M, P, P)
        t = np.broadcast_to(others[i][:, None, None], (M, P, P))
        for Vl, lane_time in zip(V, lane_times, strict=True):
            t = np.maximum(t, lane_time(np.abs(Vl[:, pb, None, :] - Vl[:, pa, :, None])))
        return np.where(ok[:, pa, :, None] & ok[:, pb, None, :], t, np.inf)

    # best[m, a0, a]: least time from state a0 at pose 0 to a at the current pose (a0 kept for cycles only)
    if cycle:
        best = np.where(np.eye(P, dtype=bool)[None] & ok[:, 0, :, None], 0.0, np.inf)
    else:
        best = np.where(ok[:, 0, None, :], 0.0, np.inf)
    back = []
    chain = moves[:-1] if cycle else moves
    for i, (pa, pb) in enumerate(chain):
        tot = best[:, :, :, None] + cost(i, pa, pb)[:, None, :, :]
        back.append(np.argmin(tot, axis=2))
        best = tot.min(axis=2)
    if cycle:
        best = best + np.swapaxes(cost(len(moves) - 1, N - 1, 0), 1, 2)
    a0, a = np.divmod(np.argmin(best.reshape(M, -1), axis=1), best.shape[2])
    states = np.zeros((M, N), dtype=int)
    states[:, N - 1] = a
    for p in range(N - 1, 0, -1):
        a = back[p - 1][np.arange(M), a0, a]
        states[:, p - 1] = a
    return [ia[states] for ia in index]


def _lane_dp(V: np.ndarray, ok: np.ndarray, caps: list[np.ndarray], moves, cycle: bool):
    """Shifts of one lane with |dq| within ``caps`` in every move (a dynamic programme over shifts).

    Args:
        V: the lane's controller angle under each shift [rad], shape (M, N, K).
        ok: shift inside the limits, shape (M, N, K).
        caps: per move, the largest |dq| allowed [rad], shape (M,).

    Returns:
        feasible (M,) and the shift index of each pose (M, N).
    """
    M, N, K = V.shape

    def allowed(i, pa, pb):  # (M, K, K): shift a at pa -> a' at pb within the cap
        D = np.abs(V[:, pb, None, :] - V[:, pa, :, None])
        return ok[:, pa, :, None] & ok[:, pb, None, :] & (D <= caps[i][:, None, None])

    # reach[m, a0, a]: a shift sequence from a0 at pose 0 to a at the current pose keeps every cap
    reach = np.zeros((M, K, K), dtype=bool)
    reach[:, np.arange(K), np.arange(K)] = ok[:, 0, :]
    back = []
    chain = moves[:-1] if cycle else moves
    for i, (pa, pb) in enumerate(chain):
        R = reach[:, :, :, None] & allowed(i, pa, pb)[:, None, :, :]  # (M, a0, a, a')
        back.append(np.argmax(R, axis=2))  # (M, a0, a')
        reach = R.any(axis=2)
    final = reach & np.swapaxes(allowed(len(moves) - 1, N - 1, 0), 1, 2) if cycle else reach
    flat = final.reshape(M, -1)
    a0, a = np.divmod(np.argmax(flat, axis=1), K)
    shifts = np.zeros((M, N), dtype=int)
    shifts[:, N - 1] = a
    for p in range(N - 1, 0, -1):
        a = back[p - 1][np.arange(M), a0, a]
        shifts[:, p - 1] = a
    return flat.any(axis=1), shifts


def best_slots(costs: list[np.ndarray], moves, mask: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Slot sequences minimizing the lane bound (a Viterbi over slots), mask shape (M, N, S) -> (M, N).

    Used for ``mixed`` (each pose on any branch); with cycles the start slot is part of the state.
    Ties within 1e-9 of the least time (the two wrist branches of a spherical wrist take exactly
    as long) are decided by branch order, ``labels`` (M, N, S), not by rounding or slot order.
    The bound is exact where every lane reaches it (:func:`along_path`); :func:`exact_mixed`
    settles the other bases.

    Args:
        costs: per move, its lane bound between every pair of slots (:func:`bound_costs`).
    """
    by_move = dict(zip(moves, costs, strict=True))
    return _viterbi(lambda pa, pb: by_move[pa, pb], mask, labels, moves, np.arange(mask.shape[2]))


def _viterbi(cost, mask: np.ndarray, labels: np.ndarray, moves, starts: np.ndarray) -> np.ndarray:
    """Least-time state sequences of M bases (a Viterbi), ties decided by branch order.

    Args:
        cost: (pa, pb) -> move times between the states of two poses [s], shape (M, P, P).
        mask: usable states, shape (M, N, P).
        labels: branch index of each state (the tie-break order), shape (M, N, P).
        moves: the task's chain of moves (a cycle closes with ``(N - 1, 0)``).
        starts: the states of pose 0 a cycle may start from (every usable one among them), shape (P0,);
            the start is part of the state, so that a cycle closes on it.

    Returns:
        the state of each pose, shape (M, N).
    """
    M, N, P = mask.shape
    cycle = len(moves) == N and N > 1 and moves[-1] == (N - 1, 0)
    big = int(labels.max(initial=0)) + 1
    key = np.where(mask, labels, big)

    def first(values: np.ndarray, keys: np.ndarray, axis: int) -> np.ndarray:
        """Index along axis of the smallest key among the values within 1e-9 of their least."""
        least = values.min(axis=axis, keepdims=True)
        near = values <= least * (1 + 1e-9) + 1e-300
        return np.argmin(np.where(near, keys, big * big + 1), axis=axis)

    at_start = np.arange(P)[None, :] == starts[:, None]  # (P0, P)
    best = np.where(at_start[None] & mask[:, 0, None, :], 0.0, np.inf)  # (M, s0, s)
    back = []
    chain = moves[:-1] if cycle else moves
    for pa, pb in chain:
        tot = best[:, :, :, None] + cost(pa, pb)[:, None, :, :]  # (M, s0, s, s')
        b = first(tot, np.broadcast_to(key[:, pa, None, :, None], tot.shape), axis=2)
        back.append(b)
        best = np.take_along_axis(tot, b[:, :, None, :], axis=2)[:, :, 0, :]
    if cycle:
        best = best + np.swapaxes(cost(N - 1, 0)[:, :, starts], 1, 2)
    final_key = key[:, 0, starts, None] * big + key[:, N - 1, None, :]  # (M, s0, s): branch order of both ends
    pick = first(best.reshape(M, -1), final_key.reshape(M, -1), axis=1)
    s0, cur = np.divmod(pick, P)
    out = np.zeros((M, N), dtype=int)
    out[:, N - 1] = cur
    for p in range(N - 1, 0, -1):
        cur = back[p - 1][np.arange(M), s0, cur]
        out[:, p - 1] = cur
    return out


def _rows(c: Candidates, rows) -> Candidates:
    """The candidates of some bases only (rows: indices or a slice)."""
    return Candidates(c.u[rows], c.Q[rows], c.V[rows], c.V_ok[rows], c.ok[rows], c.C, c.lanes)


def _slots_of(c: Candidates, order: np.ndarray) -> Candidates:
    """The candidates with the slots of each base and pose reordered and cut, order shape (M, N, S')."""

    def take(a):
        o = order.reshape(order.shape + (1,) * (a.ndim - 3))
        return np.take_along_axis(a, o, axis=2)

    return Candidates(take(c.u), take(c.Q), take(c.V), take(c.V_ok), take(c.ok), c.C, c.lanes)


def bound_costs(c: Candidates, time_model, moves, mask: np.ndarray) -> list[np.ndarray]:
    """Per move pa -> pb, its lane bound between every pair of usable slots [s], shape (M, S, S) each.

    The time of the move with each lane at its least motion over the shifts (:func:`move_bound`);
    inf where a slot is not usable.
    """
    s = np.arange(mask.shape[2])
    out = []
    for pa, pb in moves:
        d = move_bound(c, pa, pb, s[None, :, None], s[None, None, :])
        t = time_model.joint_times(d).max(axis=-1)
        out.append(np.where(mask[:, pa, :, None] & mask[:, pb, None, :], t, np.inf))
    return out


def _through(costs: list[np.ndarray], mask: np.ndarray, moves) -> np.ndarray:
    """Least lane bound of a slot sequence through each slot of each pose [s], shape (M, N, S).

    A forward and a backward pass of the bound's Viterbi over the moves' ``costs``
    (:func:`bound_costs`), the start slot kept in the state so that a cycle closes on it;
    the move overhead is not included.
    """
    M, N, S = mask.shape
    cycle = len(moves) == N and N > 1 and moves[-1] == (N - 1, 0)
    close = costs[-1] if cycle else None
    costs = costs[:-1] if cycle else costs
    fwd = [np.where(np.eye(S, dtype=bool)[None] & mask[:, 0, None, :], 0.0, np.inf)]  # (M, s0, s)
    for k in costs:
        fwd.append((fwd[-1][:, :, :, None] + k[:, None, :, :]).min(axis=2))
    bwd = [np.swapaxes(close, 1, 2) if cycle else np.zeros((M, S, S))]  # (M, s0, s): to the end
    for k in reversed(costs):
        bwd.append((k[:, None, :, :] + bwd[-1][:, :, None, :]).min(axis=3))
    bwd.reverse()
    return np.stack([(f + b).min(axis=1) for f, b in zip(fwd, bwd, strict=True)], axis=1)


def _slot_lane_dp(c: Candidates, time_model, moves, mask, labels, group: tuple[int, ...]) -> np.ndarray:
    """Slots of least time with the shifts of the lanes in ``group`` chosen exactly, the others relaxed.

    The state of a pose is (slot, shift of each lane in the group); every other lane moves
    its least motion in each move (:func:`move_bound`), a relaxation: the least of this
    programme is a lower bound of the task time over every slot sequence and every wrap,
    and it is the task time of its own slot sequence wherever the other lanes reach their
    least motions along it (:func:`exact_mixed` checks that). Batches above
    ``PRODUCT_DP_VALUES`` are split.

    Args:
        mask: usable slots, shape (M, N, S); labels: their branch indices, shape (M, N, S).
        group: lane indices (into ``c.lanes``).

    Returns:
        the slot of each pose, shape (M, N).
    """
    M, N, S = mask.shape
    lanes = c.lanes
    # each slot's valid shifts first: a lane takes at most 2 of its 3 turns at one slot (+-360 deg)
    Vs, oks = [], []
    for lane in group:
        ok_l = c.V_ok[:, :, :, lane, :] & mask[..., None]
        order = np.argsort(~ok_l, axis=-1, kind="stable")[..., : max(int(ok_l.sum(axis=-1).max(initial=1)), 1)]
        Vs.append(np.take_along_axis(c.V[:, :, :, lane, :], order, axis=-1))
        oks.append(np.take_along_axis(ok_l, order, axis=-1))
    Ks = [V.shape[-1] for V in Vs]
    A = int(np.prod(Ks))
    P = S * A
    if M > 1 and M * P**3 > PRODUCT_DP_VALUES:
        h = M // 2
        return np.vstack(
            [
                _slot_lane_dp(_rows(c, part), time_model, moves, mask[part], labels[part], group)
                for part in (slice(0, h), slice(h, M))
            ]
        )
    index = np.unravel_index(np.arange(A), Ks)  # per lane, its shift in each product state
    ctrl = [int(lanes.ctrl[lane]) for lane in group]
    ok = np.all([ok_l[..., a] for ok_l, a in zip(oks, index, strict=True)], axis=0)
    ok = ok.reshape(M, N, P)  # state (s, a) -> s * A + a
    V = [V_l[..., a].reshape(M, N, P) for V_l, a in zip(Vs, index, strict=True)]
    keys = np.repeat(labels, A, axis=2)
    s = np.arange(S)

    def cost(pa, pb):  # (M, P, P)
        d = move_bound(c, pa, pb, s[None, :, None], s[None, None, :])  # (M, S, S, nv)
        t = time_model.joint_times(d)
        t[..., ctrl] = 0.0
        t = np.repeat(np.repeat(t.max(axis=-1), A, axis=1), A, axis=2)
        for Vl, i in zip(V, ctrl, strict=True):
            t = np.maximum(t, _joint_time(time_model, i, np.abs(Vl[:, pb, None, :] - Vl[:, pa, :, None])))
        return np.where(ok[:, pa, :, None] & ok[:, pb, None, :], t, np.inf)

    starts = np.nonzero(ok[:, 0].any(axis=0))[0]
    if not len(starts):
        return np.zeros((M, N), dtype=int)
    return _viterbi(cost, ok, keys, moves, starts) // A


def exact_mixed(c: Candidates, time_model, moves, mask, labels, costs: list[np.ndarray], sel: Selection) -> Selection:
    """Make a ``mixed`` selection least over every slot sequence and every wrap (in place).

    The Viterbi of :func:`best_slots` minimizes the lane bound, a lower bound of the task
    time of every slot sequence; where its slots reach the bound (no lane failed) their
    time is the least of all. Elsewhere, with T the time of those slots:

    1. only slot sequences of bound below T can be faster: a slot through which every
       sequence has a bound of at least T (forward and backward bound passes) is dropped;
       a base where only the chosen slots remain is settled;
    2. on the slots left, a set F of lanes (those that failed) is chosen exactly together
       with the slots (:func:`_slot_lane_dp`), the other lanes relaxed to their least motion;
       the least of that programme is a lower bound over every choice, and it is reached by
       its own slots when the lanes failing along them lie in F. Otherwise those lanes join
       F and the programme runs again: F only grows, so this ends; a base whose F exceeds
       ``MAX_JOINT_LANES`` lanes stays ``exact = False`` for the full dynamic programme.

    Args:
        mask: usable slots, shape (M, N, S); labels: their branch indices, shape (M, N, S).
        costs: the moves' lane bounds (:func:`bound_costs`), as for :func:`best_slots`.
        sel: the selection along :func:`best_slots`' slots (:func:`along_path`).

    Returns:
        ``sel``, its rows replaced where other slots are faster.
    """
    todo = np.nonzero(sel.exact & sel.failed.any(axis=1))[0]
    if not len(todo):
        return sel
    sub, sub_mask = _rows(c, todo), mask[todo]
    overhead = len(moves) * time_model.move_overhead_s
    through = _through([k[todo] for k in costs], sub_mask, moves) + overhead
    keep = sub_mask & (through < sel.time[todo, None, None] * (1 - 1e-12))
    alone = (keep.sum(axis=2) <= 1).all(axis=1)  # only the chosen slots can reach below T
    groups: dict[tuple[int, ...], list[int]] = {}
    for i in np.nonzero(~alone)[0]:
        groups.setdefault(tuple(np.nonzero(sel.failed[todo[i]])[0]), []).append(int(i))
    while groups:
        group, members = groups.popitem()
        at = np.array(members)
        rows = todo[at]
        if len(group) > MAX_JOINT_LANES:
            sel.exact[rows] = False
            continue
        k = keep[at]
        width = int(k.sum(axis=2).max())
        order = np.argsort(~k, axis=2, kind="stable")[:, :, :width]  # the slots left, first
        part = _rows(sub, at)
        cut = _slots_of(part, order)
        cut_mask = np.take_along_axis(k, order, axis=2)
        cut_labels = np.take_along_axis(labels[rows], order, axis=2)
        slots = _slot_lane_dp(cut, time_model, moves, cut_mask, cut_labels, group)
        slots = np.take_along_axis(order, slots[:, :, None], axis=2)[:, :, 0]
        new = along_path(part, time_model, moves, slots)
        for j, m in enumerate(rows):
            more = set(np.nonzero(new.failed[j])[0]) - set(group)
            if not new.exact[j]:
                sel.exact[m] = False
            elif more:
                groups.setdefault(tuple(sorted(set(group) | more)), []).append(int(at[j]))
            elif new.time[j] < sel.time[m]:
                sel.time[m], sel.slots[m], sel.q[m], sel.failed[m] = new.time[j], new.slots[j], new.q[j], new.failed[j]
    return sel


def select_wraps(time_model, cycle: bool, candidates: list[np.ndarray]) -> tuple[list[int], float]:
    """Pick one representation per pose minimizing the task time over every combination (dynamic programming).

    ``best[s, c]`` is the least time from candidate s of the first pose to
    candidate c of the current pose; a cycle closes with the move back to s.
    An open task needs no start state. A cycle with very many candidates
    (more than ``MAX_DP_CELLS`` cells) is closed from the open chain's best
    start only, which may miss a faster wrap of the first pose.

    Args:
        candidates: per pose, controller angles of its in-limit representations, shape (K_k, nv).

    Returns:
        chosen index per pose and the task time [s].
    """
    tm = time_model

    def cost(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # (Ka, Kb) move times
        return tm.joint_times(b[None, :, :] - a[:, None, :]).max(axis=2)

    def chain(starts: np.ndarray, first: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        best = starts  # (S, K0)
        back = []
        prev = first
        for c in candidates[1:]:
            total = best[:, :, None] + cost(prev, c)[None, :, :]  # (s, prev, cur)
            back.append(np.argmin(total, axis=1))
            best = total.min(axis=1)
            prev = c
        return best, back

    k0 = len(candidates[0])
    big = max(len(c) for c in candidates)
    if not cycle or k0 * big * big > MAX_DP_CELLS:
        best, back = chain(np.zeros((1, k0)), candidates[0])
        if cycle:  # close from the open chain's best start
            start = _trace(back, 0, int(np.argmin(best[0])))[0]
            starts = np.full((1, k0), np.inf)
            starts[0, start] = 0.0
            best, back = chain(starts, candidates[0])
            best = best + cost(candidates[-1], candidates[0][start : start + 1]).T
    else:
        starts = np.full((k0, k0), np.inf)
        np.fill_diagonal(starts, 0.0)
        best, back = chain(starts, candidates[0])
        best = best + cost(candidates[-1], candidates[0]).T  # (s, last) + move last -> s
    s_idx, c_idx = np.unravel_index(int(np.argmin(best)), best.shape)
    n_moves = len(candidates) - 1 + int(cycle)  # the constant per move does not change the choice
    return _trace(back, int(s_idx), int(c_idx)), float(best[s_idx, c_idx]) + n_moves * tm.move_overhead_s


def _trace(back: list[np.ndarray], s_idx: int, c_idx: int) -> list[int]:
    path = [c_idx]
    for b in reversed(back):
        path.append(int(b[s_idx, path[-1]]))
    path.reverse()
    return path
