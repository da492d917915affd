"""The kernel of the collision pre-test (numba): bounding spheres of the links against obstacle boxes.

See :mod:`.collision_bounds` for the bounds and why they are conservative. Compiled on first use and cached on
disk (``cache=True``); ``import robot_placement`` imports no numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def bounds_free(
    X, U, chain_R, chain_p, axes, K, K2, revolute, sphere_joint, sphere_centre, sphere_radius, first,
    box_R, box_o, box_h, pair_obstacle, pair_self, margin, out,
):  # fmt: skip
    """out[k] = True where every pair's distance bound exceeds ``margin`` at base X[k] and configuration U[k].

    Args:
        X: bases (K, 6) (x, y, z, w, p, r) [m, rad]; U: URDF joint values (K, nv) [rad or m].
        chain_*, axes, K, K2, revolute: the chain's constants (:meth:`.kinematics.Chain._frames_3d`).
        the rest: :class:`.collision_bounds.LinkBounds`' fields; out: (K,) bool, written.
    """
    nK = X.shape[0]
    nv = U.shape[1]
    G = sphere_centre.shape[0]
    for k in prange(nK):
        # the base, eq. 4-5: R = Rz(r) Ry(p) Rx(w)
        cw, sw = math.cos(X[k, 3]), math.sin(X[k, 3])
        cp, sp = math.cos(X[k, 4]), math.sin(X[k, 4])
        cr, sr = math.cos(X[k, 5]), math.sin(X[k, 5])
        Rb = np.empty((3, 3))
        Rb[0, 0], Rb[0, 1], Rb[0, 2] = cr * cp, cr * sp * sw - sr * cw, cr * sp * cw + sr * sw
        Rb[1, 0], Rb[1, 1], Rb[1, 2] = sr * cp, sr * sp * sw + cr * cw, sr * sp * cw - cr * sw
        Rb[2, 0], Rb[2, 1], Rb[2, 2] = -sp, cp * sw, cp * cw
        # every joint's frame in the world (index 0: the base link), the chain's product
        Rj = np.empty((nv + 1, 3, 3))
        pj = np.empty((nv + 1, 3))
        for i in range(3):
            pj[0, i] = X[k, i]
            for c in range(3):
                Rj[0, i, c] = Rb[i, c]
        R2 = np.empty((3, 3))
        for j in range(nv):
            for i in range(3):
                pj[j + 1, i] = pj[j, i] + Rj[j, i, 0] * chain_p[j, 0] + Rj[j, i, 1] * chain_p[j, 1] + (
                    Rj[j, i, 2] * chain_p[j, 2]
                )
                for c in range(3):
                    R2[i, c] = Rj[j, i, 0] * chain_R[j, 0, c] + Rj[j, i, 1] * chain_R[j, 1, c] + (
                        Rj[j, i, 2] * chain_R[j, 2, c]
                    )
            if revolute[j]:
                sj, cj = math.sin(U[k, j]), math.cos(U[k, j])
                for i in range(3):
                    for c in range(3):
                        rk = R2[i, 0] * K[j, 0, c] + R2[i, 1] * K[j, 1, c] + R2[i, 2] * K[j, 2, c]
                        rk2 = R2[i, 0] * K2[j, 0, c] + R2[i, 1] * K2[j, 1, c] + R2[i, 2] * K2[j, 2, c]
                        Rj[j + 1, i, c] = R2[i, c] + sj * rk + (1.0 - cj) * rk2
            else:
                for i in range(3):
                    zi = R2[i, 0] * axes[j, 0] + R2[i, 1] * axes[j, 1] + R2[i, 2] * axes[j, 2]
                    pj[j + 1, i] += zi * U[k, j]
                    for c in range(3):
                        Rj[j + 1, i, c] = R2[i, c]
        # the spheres' centres in the world
        W = np.empty((G, 3))
        for g in range(G):
            j = sphere_joint[g]
            for i in range(3):
                W[g, i] = pj[j, i] + (
                    Rj[j, i, 0] * sphere_centre[g, 0] + Rj[j, i, 1] * sphere_centre[g, 1] + Rj[j, i, 2] * sphere_centre[g, 2]
                )
        free = True
        for pr in range(pair_obstacle.shape[0]):
            if not free:
                break
            ob, ga = pair_obstacle[pr, 0], pair_obstacle[pr, 1]
            for g in range(first[ga], first[ga + 1]):
                d0, d1, d2 = W[g, 0] - box_o[ob, 0], W[g, 1] - box_o[ob, 1], W[g, 2] - box_o[ob, 2]
                acc = 0.0
                for i in range(3):  # the centre in the box's frame, its excess over the half size
                    e = abs(box_R[ob, 0, i] * d0 + box_R[ob, 1, i] * d1 + box_R[ob, 2, i] * d2) - box_h[ob, i]
                    if e > 0.0:
                        acc += e * e
                if math.sqrt(acc) - sphere_radius[g] <= margin:
                    free = False
                    break
        for pr in range(pair_self.shape[0]):
            if not free:
                break
            ga, gb = pair_self[pr, 0], pair_self[pr, 1]
            for g in range(first[ga], first[ga + 1]):
                if not free:
                    break
                for h in range(first[gb], first[gb + 1]):
                    d0, d1, d2 = W[g, 0] - W[h, 0], W[g, 1] - W[h, 1], W[g, 2] - W[h, 2]
                    if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - sphere_radius[g] - sphere_radius[h] <= margin:
                        free = False
                        break
        out[k] = free
