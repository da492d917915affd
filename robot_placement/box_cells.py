"""Cells of a box of bases: their vertices, halving (branch and bound) and the tangent bound of the task time.

The pieces shared by the two proven bounds of the worst case over an installation box (docs/robustness.md): the
interval kinematics of :func:`robot_placement.robustness.prove_box` and the Taylor models of
:func:`robot_placement.affine_ik.prove_box_affine`. A cell is ``c + [-h, h]`` over the box's DOFs (x, y, z [m],
roll, pitch, yaw [rad]).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np


def _vertex_offsets(k: int) -> np.ndarray:
    """The sign patterns of the 2^k vertices of a cell, shape (2^k, k)."""
    return np.array(list(product((-1.0, 1.0), repeat=k))) if k else np.zeros((1, 0))


def _tangent_bound(tm, a: np.ndarray, G0: np.ndarray, r: np.ndarray, hk: np.ndarray, lin: np.ndarray) -> np.ndarray:
    """The vertex maximum of the tangent bounds of the task time over each cell (step 2 of the module), (C,).

    Args:
        a: the joint motions at the centres (C, nm, nv) [rad]; G0: their gradients (C, nm, nv, k);
        r: the remainders (C, nm, nv) [rad]; hk: the half-widths (C, k); lin: ``|G0| h`` (C, nm, nv) [rad].
    """
    k = hk.shape[1]
    y0 = np.abs(a)
    ext = lin + r
    y_lo, y_hi = y0 - ext, y0 + ext
    t0 = tm.joint_times(y0)
    slope0 = tm.joint_time_slopes(y0)
    probe = [tm.joint_time_slopes(np.maximum(y_lo + f * (y_hi - y_lo), 0.0)) for f in np.linspace(0.0, 1.0, 5)]
    concave = np.all([probe[i] >= probe[i + 1] * (1 - 1e-12) - 1e-15 for i in range(4)], axis=0)
    concave &= (probe[0] >= slope0 * (1 - 1e-12)) & (slope0 >= probe[-1] * (1 - 1e-12))
    tangent = (y_lo > 0) & concave
    const = np.where(tangent, t0 + slope0 * r, tm.joint_times(np.maximum(y_hi, 0.0)))
    coef = np.where(tangent[..., None], (slope0 * np.sign(a))[..., None] * G0, 0.0)  # (C, nm, nv, k)
    D = _vertex_offsets(k)[None] * hk[:, None, :]  # (C, 2^k, k)
    vals = const[:, None] + np.einsum("cjik,cvk->cvji", coef, D)  # (C, 2^k, nm, nv)
    return np.sum(vals.max(axis=-1) + tm.move_overhead_s, axis=-1).max(axis=1)


@dataclass(frozen=True)
class ProvenBound:
    """:func:`prove_box`'s answer.

    Attributes:
        worst_time: the proven upper bound of the task time over the box [s] (inf when not proven).
        proven: every cell closed (:mod:`robot_placement.validated`): the box is usable and the bound holds.
        sampled_worst: the largest time at the cell centres [s] (a lower bound of the worst case).
        cells: cells evaluated.
    """

    worst_time: float
    proven: bool
    sampled_worst: float
    cells: int


def _halve(centers: np.ndarray, h: np.ndarray, delta: np.ndarray, ways: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Each cell (centres (C, 6), half-widths (C, 6)) halved along its ``ways`` widest sides relative to ``delta``.

    Returns the 2^ways C children (centres, half-widths).
    """
    # the relative widths halve with their sides (exactly: a division by 2), so this is _halve_by over them
    rel = np.where(delta > 0, h / np.where(delta > 0, delta, 1.0), 0.0)
    return _halve_by(centers, h, np.broadcast_to(rel, np.shape(h)), ways)


def _halve_by(centers: np.ndarray, h: np.ndarray, spread: np.ndarray, ways: int) -> tuple[np.ndarray, np.ndarray]:
    """Each cell halved along the ``ways`` DOFs of largest ``spread`` (C, 6) (:attr:`CellBounds.spread`).

    The share of the side halved is halved before the next side is chosen (the remainder is at least linear in each
    side). Returns the 2^ways C children (centres, half-widths), in :func:`_halve`'s order.
    """
    spread = np.array(spread, float)
    for _ in range(ways):
        d = np.argmax(spread, axis=1)
        idx = np.arange(len(centers))
        h = h.copy()
        h[idx, d] /= 2.0
        lo, hi = centers.copy(), centers.copy()
        lo[idx, d] -= h[idx, d]
        hi[idx, d] += h[idx, d]
        spread[idx, d] /= 2.0
        centers, h, spread = np.vstack([lo, hi]), np.vstack([h, h]), np.vstack([spread, spread])
    return centers, h
