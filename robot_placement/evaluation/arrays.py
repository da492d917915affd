"""Reductions over short axes (joints, poses, slots), written as elementwise calls.

numpy's reduction along an axis of 2-6 entries costs 10-30x more than a few elementwise calls;
these helpers are exact (the ufuncs used do not round) and used by every stage of the evaluation.
"""

from __future__ import annotations

import numpy as np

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
