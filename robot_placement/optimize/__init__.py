"""Optimize: where to put the base so that the task takes the least time.

Three methods:

* ``paper``: the steepest descent of eq. 7, as the paper describes it: the
  gradient of the slowest joint followed with a step ``alpha`` (1e4 in mm and
  s units at the start, halved whenever the task time goes up), then the next
  joints of the ranking; per-DOF alpha scaling holds the orientation nearly
  fixed. It stops on the kinks of the max in eq. 2 (where two joints
  take equally long), which is why it is kept for reproduction only.
* ``minimax`` (default): the epigraph form of the task time,

      minimize  sum_j tau_j   over (x_b, tau)
      s.t.      |dq_ij(x_b)| <= d_i(tau_j)   for every joint i of move j,

  with ``d_i`` the time model's ``joint_motion`` (the inverse of t_i; for
  eq. 1 ``amax_i tau_j^2 / 4``), i.e. ``t_ij <= tau_j`` written so that the
  constraints stay smooth where a joint does not move (``d sqrt|dq| / d dq``
  is unbounded at dq = 0). It is
  solved by SLSQP with the analytic Jacobians of eq. 12, with the controller
  joint limits at every pose, the base bounds and an optional minimum
  manipulability as further constraints.
* ``global``: a scrambled Sobol sequence of base poses over the bounds
  (deterministic for a seed), every IK branch at each, then ``minimax`` from
  the best seeds of every branch; the distinct local optima are returned.

The optimizer never returns a time worse than the initial base's.

One module per method (:mod:`.paper`, :mod:`.minimax`, :mod:`.global_`), the problem they share
(:mod:`.problem`), minimax's constraint groups (:mod:`.constraints`), and the entry point
(:mod:`.api`).
"""

from __future__ import annotations

from .api import optimize
from .global_ import GlobalOptions
from .problem import GUARD, METHODS, OptimizationResult

__all__ = ["GUARD", "METHODS", "GlobalOptions", "OptimizationResult", "optimize"]
