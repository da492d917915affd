"""A proven enclosure of the program's joint Jacobians over a cell of base positions (interval kinematics).

For one pose, the program's IK solution ``u(x)`` (URDF joints [rad or m]) solves ``f(u) = T(x)`` (the tip
pose ``f`` of the chain equal to the target in the base frame, eq. 4-5), and its Jacobian w.r.t. the base is
eq. 12: ``du/dx = -J(u)^-1 A(p) B(x)``, with ``J`` the base-aligned tip Jacobian (rows of the task space),
``A = [[I, -[p]x], [0, I]]`` (``p = f_p(u)``, the tip position) and ``B(x)`` the base twist Jacobian
(``poses.base_twist_jacobian``: ``R(x)^T`` and the LOCAL rpy rate matrix of ``(w, p, r)``).

Everything here is **midpoint-radius interval arithmetic** on numpy arrays: a quantity is a pair
``(m, r)`` meaning every value ``v`` with ``|v - m| <= r`` elementwise; ``(A, a) (B, b) = (A B, |A| b + a |B| +
a b)``. A joint rotation over ``[u - rho, u + rho]`` is ``Rot(u) Rot(delta)`` with
``|Rot(delta) - I| <= rho |K| + rho^2 / 2 |K^2|`` (Rodrigues: ``|sin delta| <= rho``, ``1 - cos delta <=
rho^2 / 2``); sines and cosines of an angle interval move by at most its radius. The inverse of an
interval matrix ``J = (Y^-1, R)`` with ``Delta = |Y| R`` of infinity norm below 1 is enclosed by
``|J^-1 - Y| <= (I - Delta)^-1 Delta |Y|`` (the Neumann series ``sum_n (-Y dJ)^n Y``, term by term).

:func:`jacobian_enclosure` turns this into a proof over a cell ``X = c + [-h, h]`` (the a priori bound of a
continuation): with ``U0 = u(c) + [-rho0, rho0]``, if ``J`` is regular on all of ``U0`` and the enclosure
``D`` of ``du/dx`` over ``U0 x X`` gives ``rho1 = sum_k max|D_k| h_k < rho0``, then the IK solution through
``u(c)`` continues along every segment from ``c`` into the cell without leaving ``U0`` (it would have to
cross the boundary, but its displacement is at most ``rho1``), so ``du/dx`` lies in ``D`` over the whole
cell, and so does ``G = C du/dx`` (controller joints). What is *assumed*, not proven here: that this
continuation is the program's solution (the branch label and the 2 pi wrap, which only change at a
singularity or a half turn, both excluded by ``U0``), and floating-point rounding (every radius is inflated by
a relative ``ROUNDING``, not directed rounding).

SI inside: m, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import rotations_about

ROUNDING = 1e-9  # the relative inflation of every radius for floating-point rounding (not directed rounding)
GROWTH = 1.5  # the a priori joint box U0 is this times the linear joint motion over the cell, then re-grown
ROUNDS = 3  # tries of the a priori box before the cell is reported as not proven (it is then split)


def _mul(Am, Ar, Bm, Br):
    """Midpoint-radius matrix product (..., a, b) @ (..., b, c)."""
    return Am @ Bm, np.abs(Am) @ Br + Ar @ np.abs(Bm) + Ar @ Br


def _abs_skew(v: np.ndarray) -> np.ndarray:
    """The elementwise |[v]x| of nonnegative v (..., 3): [[0, v3, v2], [v3, 0, v1], [v2, v1, 0]]."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = out[..., 1, 0] = v[..., 2]
    out[..., 0, 2] = out[..., 2, 0] = v[..., 1]
    out[..., 1, 2] = out[..., 2, 1] = v[..., 0]
    return out


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _cross(am, ar, bm, br):
    """Midpoint-radius cross product of vectors (..., 3)."""
    m = np.cross(am, bm)
    r = (_abs_skew(np.abs(am)) @ br[..., None])[..., 0] + (_abs_skew(ar) @ (np.abs(bm) + br)[..., None])[..., 0]
    return m, r


def _rotation_interval(axis: np.ndarray, K: np.ndarray, K2: np.ndarray, um: np.ndarray, ur: np.ndarray):
    """Rot(axis, u) for u in [um - ur, um + ur] (B,), as (mid (B, 3, 3), radius (B, 3, 3))."""
    Rm = rotations_about(axis, um)
    E = ur[:, None, None] * np.abs(K) + 0.5 * ur[:, None, None] ** 2 * np.abs(K2)
    return Rm, np.abs(Rm) @ E


def tip_enclosure(chain, um: np.ndarray, ur: np.ndarray):
    """Interval forward kinematics over the joint boxes um +- ur (B, nv): (J (mid, rad) (B, 6, nv), tip p (mid, rad)).

    J is :meth:`Chain.jacobians`' base-aligned tip Jacobian ``[z_j x (p_tip - o_j); z_j]`` (prismatic: ``[z_j; 0]``).
    """
    B, nv = um.shape
    Rm, Rr = np.broadcast_to(np.eye(3), (B, 3, 3)).copy(), np.zeros((B, 3, 3))
    pm, pr = np.zeros((B, 3)), np.zeros((B, 3))
    zs_m, zs_r = np.empty((B, nv, 3)), np.empty((B, nv, 3))
    ps_m, ps_r = np.empty((B, nv, 3)), np.empty((B, nv, 3))
    Rs_m, Rs_r = np.empty((B, nv, 3, 3)), np.empty((B, nv, 3, 3))
    for j in range(nv):
        pp = chain.place_p[j]
        pm = pm + Rm @ pp
        pr = pr + Rr @ np.abs(pp)
        Rm, Rr = Rm @ chain.place_R[j], Rr @ np.abs(chain.place_R[j])
        a = chain.axes[j]
        zm, zr = Rm @ a, Rr @ np.abs(a)
        if chain.revolute[j]:
            Qm, Qr = _rotation_interval(a, chain._K[j], chain._K2[j], um[:, j], ur[:, j])
            Rm, Rr = _mul(Rm, Rr, Qm, Qr)
        else:
            u_m, u_r = um[:, j, None], ur[:, j, None]
            pm, pr = pm + zm * u_m, pr + np.abs(zm) * u_r + zr * (np.abs(u_m) + u_r)
        zs_m[:, j], zs_r[:, j], ps_m[:, j], ps_r[:, j] = zm, zr, pm, pr
        Rs_m[:, j], Rs_r[:, j] = Rm, Rr
    t = chain.tip_joint - 1
    tip_m = ps_m[:, t] + Rs_m[:, t] @ chain.tip_p
    tip_r = ps_r[:, t] + Rs_r[:, t] @ np.abs(chain.tip_p)
    lin_m, lin_r = _cross(zs_m, zs_r, tip_m[:, None] - ps_m, tip_r[:, None] + ps_r)
    rev = chain.revolute[:, None]
    lin_m, lin_r = np.where(rev, lin_m, zs_m), np.where(rev, lin_r, zs_r)
    ang_m, ang_r = np.where(rev, zs_m, 0.0), np.where(rev, zs_r, 0.0)
    Jm = np.swapaxes(np.concatenate([lin_m, ang_m], axis=-1), -1, -2)
    Jr = np.swapaxes(np.concatenate([lin_r, ang_r], axis=-1), -1, -2)
    Jm[..., :, chain.tip_joint :] = 0.0
    Jr[..., :, chain.tip_joint :] = 0.0
    return (Jm, Jr), (tip_m, tip_r)


def base_twist_enclosure(xm: np.ndarray, xr: np.ndarray):
    """``poses.base_twist_jacobian`` over the boxes xm +- xr (C, 6) [m, rad], as (mid, rad) (C, 6, 6)."""
    C = len(xm)
    axes = np.eye(3)
    Rm, Rr = np.broadcast_to(np.eye(3), (C, 3, 3)).copy(), np.zeros((C, 3, 3))
    for a, col in ((2, 5), (1, 4), (0, 3)):  # R = Rz(r) Ry(p) Rx(w)
        K = _skew(axes[a])
        Qm, Qr = _rotation_interval(axes[a], K, K @ K, xm[:, col], xr[:, col])
        Rm, Rr = _mul(Rm, Rr, Qm, Qr)
    Mm, Mr = np.zeros((C, 6, 6)), np.zeros((C, 6, 6))
    Mm[:, :3, :3], Mr[:, :3, :3] = np.swapaxes(Rm, -1, -2), np.swapaxes(Rr, -1, -2)
    # the LOCAL rpy rates: [[1, 0, -sp], [0, cw, sw cp], [0, -sw, cw cp]]; sin, cos move by at most the radius
    w, p = xm[:, 3], xm[:, 4]
    rw, rp = np.minimum(xr[:, 3], 2.0), np.minimum(xr[:, 4], 2.0)
    sw, cw, sp, cp = np.sin(w), np.cos(w), np.sin(p), np.cos(p)
    E = Mm[:, 3:, 3:]
    F = Mr[:, 3:, 3:]
    E[:, 0, 0] = 1.0
    E[:, 0, 2], F[:, 0, 2] = -sp, rp
    E[:, 1, 1], F[:, 1, 1] = cw, rw
    E[:, 2, 1], F[:, 2, 1] = -sw, rw
    E[:, 1, 2], F[:, 1, 2] = sw * cp, np.abs(sw) * rp + rw * np.abs(cp) + rw * rp
    E[:, 2, 2], F[:, 2, 2] = cw * cp, np.abs(cw) * rp + rw * np.abs(cp) + rw * rp
    return Mm, Mr


def _inverse_enclosure(Jm: np.ndarray, Jr: np.ndarray):
    """(Y, radius, regular, beta) of the inverses of the interval matrices (Jm, Jr) (B, m, m) (module doc).

    ``beta = || |Y| Jr ||_inf``: where below 1, every J of the interval is regular.
    """
    B, m = Jm.shape[0], Jm.shape[-1]
    try:
        Y = np.linalg.inv(Jm)
    except np.linalg.LinAlgError:
        return np.zeros_like(Jm), np.zeros_like(Jm), np.zeros(B, bool), np.ones(B)
    absY = np.abs(Y)
    D = absY @ Jr
    beta = D.sum(axis=-1).max(axis=-1)
    regular = np.all(np.isfinite(D), axis=(1, 2)) & (beta < 1.0)
    D = np.where(regular[:, None, None], D, 0.0)
    Yr = np.linalg.solve(np.eye(m) - D, D @ absY)
    return Y, np.where(regular[:, None, None], np.maximum(Yr, 0.0), 0.0), regular, np.where(regular, beta, 1.0)


def _du_enclosure(chain, rows, um, ur, Mm, Mr):
    """du/dx over the joint boxes um +- ur (B, nv) and base boxes (Mm, Mr) (B, 6, 6).

    Returns:
        (mid, rad, regular, w_low): the enclosure, whether J is regular over the joint box, and a lower bound of
        the manipulability |det J| there.
    """
    (Jm, Jr), (pm, pr) = tip_enclosure(chain, um, ur)
    Jm, Jr = Jm[:, rows], Jr[:, rows]
    B = len(um)
    Am, Ar = np.broadcast_to(np.eye(6), (B, 6, 6)).copy(), np.zeros((B, 6, 6))
    Am[:, :3, 3:], Ar[:, :3, 3:] = -_skew(pm), _abs_skew(pr)
    Hm, Hr = _mul(Am, Ar, Mm, Mr)
    Hm, Hr = Hm[:, rows], Hr[:, rows]
    Y, Yr, regular, beta = _inverse_enclosure(Jm, Jr)
    Dm, Dr = _mul(Y, Yr, Hm, Hr)
    # |det J| = |det Jm| |det(I + Y dJ)| >= |det Jm| (1 - beta)^m: every eigenvalue of I + Y dJ is >= 1 - beta
    w_low = np.abs(np.linalg.det(Jm)) * (1.0 - beta) ** Jm.shape[-1]
    return -Dm, Dr * (1.0 + ROUNDING), regular, w_low


def regularity_excess(robot, u_c: np.ndarray, du_c: np.ndarray, centers: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``beta = || |J(c)^-1| J_rad ||_inf`` of the first a priori joint box of each cell and pose, shape (C, N).

    A cell closes only where beta < 1 (:func:`jacobian_enclosure`); beta grows about linearly with the cell's
    width, so a box with beta ~ b needs about b^k cells of the k DOFs (the cost estimate of
    :func:`robot_placement.robustness.prove_box`, which gives up at once when that exceeds its budget).
    inf for a task Jacobian that is not square (nothing is proven there).
    """
    C, N, nv = u_c.shape
    rows = robot.space.rows
    if len(np.arange(6)[rows]) != nv:
        return np.full((C, N), np.inf)
    um = u_c.reshape(C * N, nv)
    hk = np.repeat(h, N, axis=0)[:, None, :]
    rho = GROWTH * np.sum(np.abs(du_c.reshape(C * N, nv, 6)) * hk, axis=-1) + 1e-12 * (1.0 + np.abs(um))
    (Jm, Jr), _ = tip_enclosure(robot.chain, um, rho)
    Jm, Jr = Jm[:, rows], Jr[:, rows]
    try:
        Y = np.linalg.inv(Jm)
    except np.linalg.LinAlgError:
        return np.full((C, N), np.inf)
    beta = (np.abs(Y) @ Jr).sum(axis=-1).max(axis=-1)
    return np.where(np.isfinite(beta), beta, np.inf).reshape(C, N)


@dataclass(frozen=True, eq=False)
class JacobianEnclosure:
    """:func:`jacobian_enclosure` of C cells and N poses.

    Attributes:
        G_mid, G_rad: every controller-joint Jacobian ``d q_c / d x`` over the cell lies in ``G_mid +- G_rad``,
            shape (C, N, nv, 6) [rad/m, rad/rad].
        u_rad: every URDF joint value over the cell lies within ``u_rad`` of the centre's, shape (C, N, nv).
        w_low: a lower bound of the manipulability ``|det J|`` over the cell, shape (C, N) (0 where not proven).
        proven: the enclosure holds for every pose of the cell (the a priori box closed), shape (C,).
    """

    G_mid: np.ndarray
    G_rad: np.ndarray
    u_rad: np.ndarray
    w_low: np.ndarray
    proven: np.ndarray


def jacobian_enclosure(robot, u_c: np.ndarray, du_c: np.ndarray, centers: np.ndarray, h: np.ndarray):
    """The proven enclosure of the program's Jacobians over cells (module doc).

    Args:
        robot: the robot (its ``chain``, ``space.rows``, ``C``).
        u_c: the program's URDF joints at each cell's centre, shape (C, N, nv) [rad or m].
        du_c: their Jacobians d u / d x there (eq. 12), shape (C, N, nv, 6).
        centers, h: the cells' centres and half-widths (C, 6) [m, rad].

    Only for a square task Jacobian (as many task rows as joints: not a redundant arm): else nothing is proven.
    """
    C, N, nv = u_c.shape
    chain, rows = robot.chain, robot.space.rows
    Mm, Mr = base_twist_enclosure(centers, h)
    Mm, Mr = np.repeat(Mm, N, axis=0), np.repeat(Mr, N, axis=0)
    um = u_c.reshape(C * N, nv)
    hk = np.repeat(h, N, axis=0)[:, None, :]  # (CN, 1, 6)
    lin = np.sum(np.abs(du_c.reshape(C * N, nv, 6)) * hk, axis=-1)
    rho0 = GROWTH * lin + 1e-12 * (1.0 + np.abs(um))
    proven = np.zeros(C * N, bool)
    Dm = np.zeros((C * N, nv, 6))
    Dr = np.zeros((C * N, nv, 6))
    w_low = np.zeros(C * N)
    rho = rho0.copy()
    square = len(np.arange(6)[rows]) == nv
    for _ in range(ROUNDS if square else 0):
        todo = ~proven
        if not todo.any():
            break
        dm, dr, regular, wl = _du_enclosure(chain, rows, um[todo], rho[todo], Mm[todo], Mr[todo])
        rho1 = np.sum((np.abs(dm) + dr) * hk[todo], axis=-1) * (1.0 + ROUNDING)
        ok = regular & np.all(rho1 < rho[todo], axis=-1)
        idx = np.nonzero(todo)[0]
        Dm[idx[ok]], Dr[idx[ok]], w_low[idx[ok]] = dm[ok], dr[ok], wl[ok]
        proven[idx[ok]] = True
        # where the box did not close, grow it past the displacement found and try again
        grow = idx[~ok]
        rho[grow] = np.where(np.isfinite(rho1[~ok]), np.maximum(GROWTH * rho1[~ok], 2.0 * rho[grow]), rho[grow] * 4.0)
    Cm = robot.C
    Gm = np.einsum("ab,nbk->nak", Cm, Dm)
    Gr = np.einsum("ab,nbk->nak", np.abs(Cm), Dr)
    u_rad = np.sum((np.abs(Dm) + Dr) * hk, axis=-1)
    return JacobianEnclosure(
        Gm.reshape(C, N, nv, 6),
        Gr.reshape(C, N, nv, 6),
        np.where(proven[:, None], u_rad, np.inf).reshape(C, N, nv),
        w_low.reshape(C, N),
        proven.reshape(C, N).all(axis=1),
    )
