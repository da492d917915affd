"""The dynamic programmes of the selection: over wrap shifts, over slots, over every combination.

Each minimizes a sum over the task's moves of move times (eq. 2 summed over the task) over one
choice per pose; a cycle keeps its start in the state, so that it closes on it. One back-trace
(:func:`backtrack`) serves them all.
"""

from __future__ import annotations

import numpy as np

MAX_DP_CELLS = 2_000_000


def is_cycle(moves, n_poses: int) -> bool:
    """True when the task's moves close a cycle: ``(0, 1), ..., (N - 2, N - 1), (N - 1, 0)``."""
    return len(moves) == n_poses and n_poses > 1 and moves[-1] == (n_poses - 1, 0)


def backtrack(back: list[np.ndarray], start: np.ndarray, last: np.ndarray) -> np.ndarray:
    """The states of every pose from a programme's back-pointers, shape (M, N).

    Args:
        back: per move p -> p + 1, the best state at pose p for each (start, state at p + 1),
            shape (M, S0, S) each.
        start: the start state of each base (index into S0), shape (M,).
        last: the state of the last pose, shape (M,).
    """
    M, N = len(last), len(back) + 1
    out = np.zeros((M, N), dtype=int)
    out[:, N - 1] = last
    m = np.arange(M)
    for p in range(N - 1, 0, -1):
        out[:, p - 1] = back[p - 1][m, start, out[:, p]]
    return out


def lanes_min_dp(Vs, oks, others: list[np.ndarray], lane_times, moves, cycle: bool) -> list[np.ndarray]:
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
    states = backtrack(back, a0, a)
    return [ia[states] for ia in index]


def lane_dp(V: np.ndarray, ok: np.ndarray, caps: list[np.ndarray], moves, cycle: bool):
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
    return flat.any(axis=1), backtrack(back, a0, a)


def viterbi(cost, mask: np.ndarray, labels: np.ndarray, moves, starts: np.ndarray) -> np.ndarray:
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
    cycle = is_cycle(moves, N)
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
    return backtrack(back, s0, cur)


def select_wraps(time_model, cycle: bool, candidates: list[np.ndarray]) -> tuple[list[int], float]:
    """Pick one representation per pose minimizing the task time over every combination (dynamic programming).

    ``best[s, c]`` is the least time from candidate s of the first pose to
    candidate c of the current pose; a cycle closes with the move back to s.
    An open task needs no start state. A cycle with very many candidates
    (more than ``MAX_DP_CELLS`` cells) takes its starts one at a time, in the
    order of a lower bound (the least time from the start with the cycle
    closed on any start, one backward pass), until no start left can be
    faster: the least over every combination, and the same choice as the
    programme over every start at once (the first least in (start, last)
    order, as ``np.argmin``).

    Args:
        candidates: per pose, controller angles of its in-limit representations, shape (K_k, nv).

    Returns:
        chosen index per pose and the task time [s].
    """
    tm = time_model

    def cost(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # (Ka, Kb) move times
        return tm.joint_times(b[None, :, :] - a[:, None, :]).max(axis=2)

    def chain(starts: np.ndarray, first: np.ndarray, costs=None) -> tuple[np.ndarray, list[np.ndarray]]:
        best = starts  # (S, K0)
        back = []
        prev = first
        for i, c in enumerate(candidates[1:]):
            total = best[:, :, None] + (cost(prev, c) if costs is None else costs[i])[None, :, :]  # (s, prev, cur)
            back.append(np.argmin(total, axis=1))
            best = total.min(axis=1)
            prev = c
        return best, back

    k0 = len(candidates[0])
    big = max(len(c) for c in candidates)
    n_moves = len(candidates) - 1 + int(cycle)  # the constant per move does not change the choice
    if cycle and k0 * big * big > MAX_DP_CELLS:
        costs = [cost(a, b) for a, b in zip(candidates[:-1], candidates[1:], strict=True)]
        close = cost(candidates[-1], candidates[0])  # (K_last, K0)
        bound = close.min(axis=1)
        for k in reversed(costs):
            bound = (k + bound[None, :]).min(axis=1)  # (K0,): from each start, closed on any start
        found_t, found_s, path = np.inf, k0, []
        for s in np.argsort(bound, kind="stable"):
            # the bound sums in another order: a margin of 1e-12 (relative) for its rounding
            if bound[s] > found_t * (1 + 1e-12):
                break
            starts = np.full((1, k0), np.inf)
            starts[0, s] = 0.0
            best, back = chain(starts, candidates[0], costs)
            best = best[0] + close[:, s]
            c_idx = int(np.argmin(best))
            if best[c_idx] < found_t or (best[c_idx] == found_t and s < found_s):
                found_t, found_s = float(best[c_idx]), int(s)
                path = _trace(back, 0, c_idx)
        return path, found_t + n_moves * tm.move_overhead_s
    if not cycle:
        best, back = chain(np.zeros((1, k0)), candidates[0])
    else:
        starts = np.full((k0, k0), np.inf)
        np.fill_diagonal(starts, 0.0)
        best, back = chain(starts, candidates[0])
        best = best + cost(candidates[-1], candidates[0]).T  # (s, last) + move last -> s
    s_idx, c_idx = np.unravel_index(int(np.argmin(best)), best.shape)
    return _trace(back, int(s_idx), int(c_idx)), float(best[s_idx, c_idx]) + n_moves * tm.move_overhead_s


def _trace(back: list[np.ndarray], s_idx: int, c_idx: int) -> list[int]:
    """The path of one programme (back-pointers without the base axis) ending at c_idx from start s_idx."""
    return backtrack([b[None] for b in back], np.array([s_idx]), np.array([c_idx]))[0].tolist()
