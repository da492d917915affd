"""The base and the visiting order together (``order: free``): minimax rounds, each for one fixed order.

The free-order time ``T(x) = min over orders o of T_o(x)`` is a minimum of smooth pieces. A round
polishes the base for one order ``o`` (the local minimax on the task with ``o`` fixed), then
the order is solved again at the base reached (:mod:`robot_placement.evaluation.order`); a new order
starts a new round, until the order is stable (it comes back, or ``MAX_ROUNDS``). Two chains of rounds
are run: from the free order at the initial base and from the listed order (when it keeps the
rules), and the faster end is kept, so that the result is never slower than "the best base for the
listed order, then the best order there". The history's times are those of each round's order.
"""

from __future__ import annotations

import numpy as np

from ..evaluation.order import fixed_task
from .problem import Problem

MAX_ROUNDS = 8  # orders polished in one chain of rounds


def _chain(prob: Problem, z0: np.ndarray, branch: str, order, max_iterations: int, stall: int, polish):
    """Rounds from ``order`` at z0 on ``branch``: (z, free-order evaluation, iterations, history, times) or None.

    The order is solved again on the task's branch rule (``auto``: every branch); the next round
    polishes on the branch of that evaluation, with ``polish`` (:func:`minimax_orders`).
    """
    z, seen, iterations = np.asarray(z0, float), set(), 0
    history, times, best = [], [], None
    for _ in range(MAX_ROUNDS):
        seen.add(order)
        fixed = Problem(fixed_task(prob.task, order), prob.x0, prob.min_manipulability)
        out = polish(fixed, z, branch, max(1, max_iterations - iterations), stall)
        prob.evaluator.evaluations += fixed.evaluator.evaluations
        prob.evaluator.gradient_evaluations += fixed.evaluator.gradient_evaluations
        if out is None:
            break
        z_new, _, it, h, t, _ = out
        iterations += it
        # the order solved again at the base reached (on every branch for auto)
        ev = prob.evaluate(z_new, prob.task.branch if prob.task.branch == "auto" else branch, gradient=True)
        if ev is None:
            break
        history += list(h)
        times += list(t)  # the round's order's time at its iterates (the free order's is at most that)
        if best is None or ev.time < best[1].time:
            best = (z_new, ev)
        z = z_new
        if ev.order in seen or iterations >= max_iterations:
            break
        order, branch = ev.order, ev.branch
    if best is None:
        return None
    return best[0], best[1], iterations, history, times


def minimax_orders(prob: Problem, z0: np.ndarray, branch: str, max_iterations: int, stall: int, polish):
    """Minimax for a free-order task, with the same arguments and result tuple as ``polish``.

    Args:
        polish: the fixed-order minimax of each round (:func:`.local.local_minimax`, passed in so that
            this module does not import the solvers that dispatch to it).

    Returns:
        (z, evaluation, iterations, history, times, message), or None when no round finds a base
        that reaches every pose.
    """
    ev0 = prob.evaluate(z0, branch, gradient=True)
    if ev0 is None:
        return None
    task = prob.task
    listed = tuple(range(len(task.poses)))
    starts = [(ev0.order, branch)]
    if listed != ev0.order and task.visit_order.keeps(listed, task.cycle):
        # the listed order on the branch it takes at z0: its first round is the listed order's own polish
        first = Problem(fixed_task(task, listed), prob.x0, prob.min_manipulability)
        ev_listed = first.evaluate(z0, task.branch if task.branch == "auto" else branch)
        if ev_listed is not None:
            starts.append((listed, ev_listed.branch))
    best, iterations, rounds = None, 0, []
    for order, b in starts:
        out = _chain(prob, z0, b, order, max_iterations, stall, polish)
        if out is None:
            continue
        iterations += out[2]
        rounds.append(out[1].time)
        if best is None or out[1].time < best[1].time:
            best = out
    if best is None:
        return None
    z, ev, _, history, times = best
    if not history:
        history, times = [np.asarray(z, float)], [ev.time]
    message = (
        f"order solved again after each polish ({ev.order_solver}, gap {100 * ev.order_gap:.2f} %); "
        f"{len(starts)} start(s): " + ", ".join(f"{t:.4f} s" for t in rounds)
    )
    return z, ev, iterations, history, times, message
