"""The largest time over a set of box points minimized with the program held: a trust-region sequential LP.

``--robust``'s polish (:mod:`.robust`). For a centre ``z`` (the free DOFs, in units ``scale`` of the tolerance:
``z = z0 + y scale``) and box offsets ``V`` (the box's centre and its 2^k corners, (nV, 6) [m, rad]), the objective

    f(y) = max_v ( sum_j max_i t_i(|dq_ij(x(y) + v)|) + overheads )

is the largest task time of the program taught at ``ev0`` over the bases ``x(y) + v`` (eq. 1 per joint; the program
held: each pose keeps its branch and wrap, :class:`robot_placement.robustness.Program`). Every iteration solves the
linearization of its epigraph form at y within the trust region ``|dy_l| <= r`` (in tolerances)

    minimize  s   over (dy, s, s_vj)
    s.t.      s >= sum_j s_vj + overheads                       for every point v,
              s_vj >= t_vji + g_vji . dy                        for every point v, move j, joint i,
              lo <= y + dy <= hi,

``g_vji`` the gradient of the joint time (eq. 12's sensitivities through the slope of eq. 1), with HiGHS. Before
that, the rows that cannot bind anywhere in the trust region are dropped (a joint whose linear time stays below
another joint's least over the region), and a move left with one row is substituted into its point's row
(``s_vj`` is then affine in dy): near the optimum nearly every move has one limiting joint, so the programme has a
few dozen rows where the dense epigraph SLSQP had ``nV nm nv`` (1560 on a 4-move 6-axis program over 65 points, a
dense least-squares subproblem of ~260 variables per iteration). The step is taken when f drops by at least
``ACCEPT`` of the programme's prediction (every point of the box usable there: reached, within the limits, off
the singular guard, :func:`robot_placement.robustness.base_status`); the trust region doubles on good steps at its
edge and shrinks by 4 otherwise. It stops where the prediction is below ``DESCENT_TOL`` of f, the trust region
below ``RADIUS_MIN``, or at the iteration budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_array

from ..robustness import OK, Program, base_status
from .problem import Problem

RADIUS_START = 1.0  # the first trust region, in tolerances
RADIUS_MAX = 8.0
RADIUS_MIN = 1e-4  # in tolerances (0.5 um of a 5 mm box)
ACCEPT = 0.1  # a step is taken when f drops by this fraction of the predicted decrease
GOOD = 0.75  # above this fraction, on the trust region's edge, the region doubles
DESCENT_TOL = 1e-7  # stop when the programme predicts a decrease below this fraction of f (the certificate: 2e-5)
LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


@dataclass(frozen=True)
class BoxMinimax:
    """:func:`box_minimax`'s answer.

    Attributes:
        z: the best centre found (free DOFs) [m, rad], or None when a point of the start's box is not usable.
        value: its largest time over the points [s] (inf when z is None).
        evaluations: the centres evaluated (each: the program at every point, with the Jacobians).
        iterations: the LPs solved.
    """

    z: np.ndarray | None
    value: float
    evaluations: int
    iterations: int


class _Pieces:
    """The joint times and their gradients at every point of the box around a centre (cached state of one run)."""

    def __init__(self, prob: Problem, prog: Program, z0: np.ndarray, V: np.ndarray, scale: np.ndarray):
        task = prob.task
        self.prob, self.prog, self.z0, self.V, self.scale = prob, prog, z0, V, scale
        self.tm = task.time_model
        self.starts = np.array([i for i, _ in task.moves])
        self.ends = np.array([j for _, j in task.moves])
        self.overhead = task.time_model.move_overhead_s * len(task.moves)
        self.evaluations = 0

    def at(self, y: np.ndarray):
        """(f, t (nV, nm, nv) [s], g (nV, nm, nv, nz) [s per tolerance]) at y, or None where a point is unusable."""
        self.evaluations += 1
        P = self.prog.at(self.prob.full(self.z0 + y * self.scale) + self.V)
        code, _, _ = base_status(self.prog, P)
        if np.any(code != OK):
            return None
        dq = P.q_controller[:, self.ends] - P.q_controller[:, self.starts]  # (nV, nm, nv)
        G = (P.S[:, self.ends] - P.S[:, self.starts])[..., self.prob.free] * self.scale  # (nV, nm, nv, nz)
        t = self.tm.joint_times(np.abs(dq))
        g = (self.tm.joint_time_slopes(np.abs(dq)) * np.sign(dq))[..., None] * G
        f = float((t.max(axis=-1).sum(axis=1) + self.overhead).max())
        return f, t, g


def _step(t: np.ndarray, g: np.ndarray, overhead: float, dlo: np.ndarray, dhi: np.ndarray):
    """The linearized epigraph within ``dlo <= dy <= dhi`` (module docstring): (dy, predicted f), or None."""
    nV, nm, nv, nz = g.shape
    lo_t = t + np.sum(np.minimum(g * dlo, g * dhi), axis=-1)  # the least linear time of each joint in the region
    hi_t = t + np.sum(np.maximum(g * dlo, g * dhi), axis=-1)
    floor = lo_t.max(axis=-1, keepdims=True)  # every move takes at least this long anywhere in the region
    alive = hi_t >= floor - 1e-15 * np.abs(floor)  # (nV, nm, nv): rows that can bind somewhere in the region
    count = alive.sum(axis=-1)  # (nV, nm), >= 1
    single = count == 1
    # single moves substituted: their point's row reads t + g . dy of the one joint
    i_single = np.argmax(alive, axis=-1)
    t1 = np.take_along_axis(t, i_single[..., None], axis=-1)[..., 0]
    g1 = np.take_along_axis(g, i_single[..., None, None], axis=2)[:, :, 0]
    const_v = np.where(single, t1, 0.0).sum(axis=1) + overhead  # (nV,)
    gz_v = np.where(single[..., None], g1, 0.0).sum(axis=1)  # (nV, nz)
    vm = np.argwhere(~single)  # the moves with several live rows: one s_vj column each
    n_u = len(vm)
    col = np.full((nV, nm), -1)
    col[vm[:, 0], vm[:, 1]] = nz + 1 + np.arange(n_u)
    # variables (dy, s, u); rows A w <= b
    # point rows: gz_v . dy - s + sum_{multi j} u_vj <= -const_v
    r_rows = [np.repeat(np.arange(nV), nz), np.arange(nV), vm[:, 0]]
    r_cols = [np.tile(np.arange(nz), nV), np.full(nV, nz), col[vm[:, 0], vm[:, 1]]]
    r_vals = [gz_v.ravel(), -np.ones(nV), np.ones(n_u)]
    b = [-const_v]
    # joint rows of the multi moves: g_vji . dy - u_vj <= -t_vji
    live = alive & ~single[..., None]
    v_, j_, i_ = np.nonzero(live)
    n_r = len(v_)
    rows = nV + np.arange(n_r)
    r_rows += [np.repeat(rows, nz), rows]
    r_cols += [np.tile(np.arange(nz), n_r), col[v_, j_]]
    r_vals += [g[v_, j_, i_].ravel(), -np.ones(n_r)]
    b.append(-t[v_, j_, i_])
    A = csr_array(
        (np.concatenate(r_vals), (np.concatenate(r_rows), np.concatenate(r_cols))), shape=(nV + n_r, nz + 1 + n_u)
    )
    cost = np.zeros(nz + 1 + n_u)
    cost[nz] = 1.0
    bounds = [(a, b_) for a, b_ in zip(dlo, dhi, strict=True)] + [(None, None)] * (1 + n_u)
    lp = linprog(cost, A_ub=A, b_ub=np.concatenate(b), bounds=bounds, method="highs", options=LP_OPTIONS)
    if lp.status != 0:
        return None
    return lp.x[:nz].copy(), float(lp.fun)


def box_minimax(
    prob: Problem,
    ev0,
    z0: np.ndarray,
    V: np.ndarray,
    scale: np.ndarray,
    max_iterations: int,
) -> BoxMinimax:
    """Minimize the largest time over the points ``x(z) + V`` with the program taught at ev0 held (module docstring).

    Args:
        prob: the problem (free DOFs, bounds, the full base vector of a centre).
        ev0: the evaluation whose program is held (:class:`robot_placement.robustness.Program`).
        z0: the start (free DOFs) [m, rad].
        V: the box points as offsets (nV, 6) [m, rad].
        scale: the unit of each free DOF [m, rad] (its tolerance).
        max_iterations: the LPs at most.
    """
    prog = Program(prob.task, ev0)
    pieces = _Pieces(prob, prog, np.asarray(z0, float), V, scale)
    y = np.zeros(len(z0))
    here = pieces.at(y)
    if here is None:
        return BoxMinimax(None, np.inf, pieces.evaluations, 0)
    lo, hi = (prob.lo - z0) / scale, (prob.hi - z0) / scale  # the base bounds in tolerances (inf where unbounded)
    radius = RADIUS_START
    iterations = 0
    while iterations < max_iterations and radius >= RADIUS_MIN:
        f, t, g = here
        iterations += 1
        dlo, dhi = np.maximum(-radius, lo - y), np.minimum(radius, hi - y)
        step = _step(t, g, pieces.overhead, dlo, dhi)
        if step is None:
            break
        dy, model = step
        predicted = f - model
        if not predicted > DESCENT_TOL * f:
            break
        trial = pieces.at(y + dy)
        ratio = (f - trial[0]) / predicted if trial is not None else -np.inf
        if ratio >= ACCEPT:
            y, here = y + dy, trial
            if ratio >= GOOD and np.max(np.abs(dy)) >= 0.99 * radius:
                radius = min(2.0 * radius, RADIUS_MAX)
        else:
            radius = min(radius, np.max(np.abs(dy))) / 4.0
    return BoxMinimax(z0 + y * scale, here[0], pieces.evaluations, iterations)
