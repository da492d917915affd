"""The paper's method: steepest descent along the slowest joint (eq. 7-9), as the paper describes it."""

from __future__ import annotations

import numpy as np

from ..evaluation import Evaluation
from ..task import Task
from .problem import UNIT, Problem, respects_margin

PAPER_TIME_UNIT_S = 1.0  # the paper's alpha is per second of task time: eq. 7 runs on t / t0 at this unit


def _joint_time_gradient(task: Task, ev: Evaluation, joint: int) -> np.ndarray:
    """d/dx_b of joint ``joint``'s time summed over the moves (eq. 9) [s/m, s/rad], shape (6,)."""
    S = ev.joint_jacobians
    g = np.zeros(6)
    for m in ev.moves:
        g += task.time_model.joint_time_slopes(m.dq)[joint] * (S[m.end, joint] - S[m.start, joint])
    return g


def paper_descent(prob: Problem, branch: str, alpha0: float, dof_scale: np.ndarray, max_iterations: int):
    """Eq. 7 with the paper's joint ranking and alpha schedule.

    First each step follows the gradient of the joint that takes longest
    (eq. 8: the slowest joint is re-ranked at every step). Alpha starts at
    ``alpha0`` (mm^2/s, the paper's mm and s, applied to the relative time t / t0 times
    1 s, which makes the method scale-free) and is halved whenever the time
    goes up; after 30 halvings the local minimum along that joint is reached.
    Then, as the paper does, the next joints in the ranking are followed in
    turn, each from ``alpha0``, a step being kept only if the task time drops.
    On a kink of eq. 2 every step raises the time of the other joint, which is
    where this method stalls.
    """
    task = prob.task
    z = prob.x0[prob.free].copy()
    ev = prob.evaluate(z, branch, gradient=True)
    history, times = [z.copy()], [ev.time]
    unit = UNIT[prob.free]
    scale = dof_scale[prob.free]
    iterations = 0
    t0 = ev.time
    if t0 <= 0.0:
        return z, ev, 0, history, times, "the task takes 0 s (its poses are identical): nothing to optimize"
    # the descent is on the time relative to the initial one, t / t0, with alpha in mm^2 per unit of
    # relative time per second: at t0 = 1 s these are the paper's mm and s; scaling every acceleration
    # by k scales t and its gradient by 1/sqrt(k) alike, so the steps do not change (scale-free)
    relative = PAPER_TIME_UNIT_S / t0

    def descend(direction) -> None:
        nonlocal z, ev, iterations
        alpha = alpha0
        while alpha >= alpha0 * 2.0**-30 and iterations < max_iterations:
            g = direction(ev)[prob.free] * unit  # [s/mm, s/deg]
            if not np.any(g):
                return
            z_new = np.clip(z - alpha * relative * scale * g * unit, prob.lo, prob.hi)  # alpha g is in mm, deg
            ev_new = prob.evaluate(z_new, branch, gradient=True)
            if ev_new is not None and ev_new.time < ev.time - 1e-12 * t0 and respects_margin(prob, ev_new):
                z, ev = z_new, ev_new
                iterations += 1
                history.append(z.copy())
                times.append(ev.time)
            else:
                alpha *= 0.5

    descend(lambda e: e.gradient)
    ranking = np.argsort(-sum(m.joint_times for m in ev.moves), kind="stable")
    for joint in ranking[1:]:
        descend(lambda e, j=int(joint): _joint_time_gradient(task, e, j))
    message = "alpha exhausted on every joint of the ranking (a kink or a minimum)"
    if iterations >= max_iterations:
        message = "iteration limit reached"
    return z, ev, iterations, history, times, message
