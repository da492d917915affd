"""The local method: minimax on the solver that fits the task, and the free visiting order's rounds around it.

* ``order: free`` (:mod:`.order`): rounds of a fixed-order polish, the order solved again after each;
* ``SPARSE_MOVES`` moves or more: the sparse trust-region sequential LP (:mod:`.sequential_lp`, its
  cost per iteration linear in the moves);
* fewer: SLSQP on the epigraph form (:mod:`.minimax`, the shipped tasks' path).

The three return the same tuple. They import scipy.optimize: this module is imported where a run
starts (``import robot_placement`` does not load it).
"""

from __future__ import annotations

import numpy as np

from .minimax import minimax
from .order import minimax_orders
from .pieces import STALL_ITERATIONS
from .problem import Problem
from .sequential_lp import sequential_lp

SPARSE_MOVES = 12  # the sequential LP from this many moves on (SLSQP below; benchmarks/bench_scale.py)


def local_minimax(prob: Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int = STALL_ITERATIONS):
    """Minimax from z0 (free coordinates [m, rad]) on ``branch``, on the solver that fits the task (module doc).

    Args:
        prob: the problem.
        z0: the start, shape (k,).
        branch: the start's branch (``mixed`` for a mixed task).
        max_iterations: iterations at most (SLSQP's, or programmes of the sequential LP), over all rounds.
        stall: stop once this many iterations changed the time by less than 1e-7 of the initial time.

    Returns:
        (z, evaluation with gradient, iterations, history of z, history of times [s], message), or None when
        no point visited keeps the guard or the margin.
    """
    if prob.task.visit_order is not None:  # order: free: rounds of this polish, each for one fixed order
        return minimax_orders(prob, z0, branch, max_iterations, stall, local_minimax)
    if len(prob.task.moves) >= SPARSE_MOVES:  # SLSQP's subproblem is dense in the moves: the sparse one
        return sequential_lp(prob, z0, branch, max_iterations, stall)
    from . import redundant

    if redundant.applies(prob):  # a redundant arm: the base and the arm angles together (.redundant)
        return redundant.joint_minimax(prob, z0, branch, max_iterations, stall)
    return minimax(prob, z0, branch, max_iterations, stall)
