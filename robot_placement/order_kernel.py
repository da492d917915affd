"""The compiled kernels of :mod:`robot_placement.order` (numba; imported on first use, not with the package)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def held_karp(C, cl, n, succ, pred, starts, end, close):  # pragma: no cover - compiled
    """The least path over every cluster from a start node (exactly one node per cluster).

    Args:
        C: node-to-node costs, shape (V, V).
        cl: cluster (pose) of each node, shape (V,), non-decreasing (a cluster's nodes together).
        succ, pred: forced successor / predecessor cluster of each cluster (-1: any), shape (n,).
        starts: which nodes a path may start at, shape (V,).
        end: the cluster visited last, or -1.
        close: the node a cycle closes to (cost C[last, close] added), or -1 for an open path.

    Returns:
        (cost, node sequence of length n); cost inf when no path exists.
    """
    V = C.shape[0]
    full = (1 << n) - 1
    # the nodes of each cluster are contiguous (sorted by cluster): cluster b is off[b]:off[b + 1]
    off = np.zeros(n + 1, dtype=np.int64)
    for v in range(V):
        off[cl[v] + 1] += 1
    for b in range(n):
        off[b + 1] += off[b]
    dp = np.full((1 << n, V), np.inf)
    par = np.full((1 << n, V), -1, dtype=np.int32)
    for v in range(V):
        if starts[v]:
            dp[1 << cl[v], v] = 0.0
    for mask in range(1, full + 1):
        for a in range(n):
            if not (mask >> a) & 1:
                continue
            for v in range(off[a], off[a + 1]):
                d = dp[mask, v]
                if d == np.inf:
                    continue
                for b in range(n):
                    if (mask >> b) & 1:
                        continue
                    if succ[a] >= 0 and succ[a] != b:
                        continue
                    if pred[b] >= 0 and pred[b] != a:
                        continue
                    nm = mask | (1 << b)
                    if b == end and nm != full:
                        continue
                    for w in range(off[b], off[b + 1]):
                        val = d + C[v, w]
                        if val < dp[nm, w]:
                            dp[nm, w] = val
                            par[nm, w] = v
    best, last = np.inf, -1
    for v in range(V):
        if end >= 0 and cl[v] != end:
            continue
        tot = dp[full, v]
        if close >= 0:
            a, b = cl[v], cl[close]
            if (succ[a] >= 0 and succ[a] != b) or (pred[b] >= 0 and pred[b] != a):
                continue
            tot += C[v, close]
        if tot < best:
            best, last = tot, v
    path = np.full(n, -1, dtype=np.int64)
    if last < 0:
        return best, path
    mask, v = full, last
    for i in range(n - 1, -1, -1):
        path[i] = v
        u = par[mask, v]
        mask ^= 1 << cl[v]
        v = u
    return best, path


@njit(cache=True)
def one_tree(W, pi):  # pragma: no cover - compiled
    """The least 1-tree of W + pi_i + pi_j (node 0 special): its cost and each node's degree."""
    n = W.shape[0]
    in_tree = np.zeros(n, dtype=np.bool_)
    key = np.full(n, np.inf)
    parent = np.full(n, -1)
    deg = np.zeros(n, dtype=np.int64)
    key[1] = 0.0
    total = 0.0
    for _ in range(n - 1):
        u, best = -1, np.inf
        for v in range(1, n):
            if not in_tree[v] and key[v] < best:
                u, best = v, key[v]
        if u < 0:
            return np.inf, deg
        in_tree[u] = True
        total += best
        if parent[u] >= 0:
            deg[u] += 1
            deg[parent[u]] += 1
        for v in range(1, n):
            w = W[u, v] + pi[u] + pi[v]
            if not in_tree[v] and w < key[v]:
                key[v] = w
                parent[v] = u
    e1, e2, i1, i2 = np.inf, np.inf, -1, -1
    for v in range(1, n):
        w = W[0, v] + pi[0] + pi[v]
        if w < e1:
            e2, i2 = e1, i1
            e1, i1 = w, v
        elif w < e2:
            e2, i2 = w, v
    if i2 < 0:
        return np.inf, deg
    deg[0] = 2
    deg[i1] += 1
    deg[i2] += 1
    return total + e1 + e2 - 2.0 * pi.sum(), deg
