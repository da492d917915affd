"""Trajectories: the joint motion in time of a move, as the time model has it.

A time model says how long a move takes (:mod:`robot_placement.timing`); the
profile here says where the joints are meanwhile. The paper's model (eq. 1-2)
is bang-bang: all joints start and stop together, and each joint accelerates
for the first half of the move and decelerates for the second half, scaled so
that every joint ends at the move time T. With ``tau = t / T``,

    q(t) = q0 + (q1 - q0) s(tau),   s(tau) = 2 tau^2            for tau <= 1/2,
                                    s(tau) = 1 - 2 (1 - tau)^2  after.

A time model plugs in its own profile with a method ``trajectory(q0, q1, t)``
(positions at times t from the start of the move, shape (K, nv); the models of
:mod:`robot_placement.timing` have one), or by registering a function of the
normalized time under its ``kind`` in :data:`PROFILES`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .exceptions import TaskError
from .timing.base import bang_bang_fraction as bang_bang  # the paper's profile s(t / T)

PROFILES: dict[str, Callable[[np.ndarray], np.ndarray]] = {"paper": bang_bang}


def joint_trajectory(time_model, q0: np.ndarray, q1: np.ndarray, T: float, t) -> np.ndarray:
    """Joint values at times ``t`` of a move from ``q0`` to ``q1`` lasting ``T``.

    Args:
        time_model: the task's time model: its own ``trajectory(q0, q1, t)`` when it has
            one, else the profile registered for its ``kind``.
        q0, q1: controller joint angles at the start and the end [rad], shape (nv,).
        T: move time [s] (from the time model, eq. 2) for a registered profile; 0 gives ``q1``
            at every t. A model's own ``trajectory`` derives it from the motion.
        t: times from the start of the move [s], scalar or shape (K,); clipped to [0, T].

    Returns:
        joint angles [rad], shape (nv,) for a scalar t, else (K, nv).

    Raises:
        TaskError: a time model with no known profile.
    """
    own = getattr(time_model, "trajectory", None)
    if callable(own):  # the model's own profile, ``trajectory(q0, q1, t)`` -> (K, nv); it knows its T
        q = own(q0, q1, np.atleast_1d(np.asarray(t, dtype=float)))
        return q[0] if np.ndim(t) == 0 else q
    kind = getattr(time_model, "kind", None)
    if kind not in PROFILES:
        raise TaskError(f"no trajectory profile for time model {kind!r}; known: {', '.join(PROFILES)}")
    q0 = np.asarray(q0, dtype=float)
    dq = np.asarray(q1, dtype=float) - q0
    t = np.asarray(t, dtype=float)
    s = np.ones_like(t) if T <= 0.0 else PROFILES[kind](t / T)
    return q0 + s[..., None] * dq


def task_trajectory(time_model, q_start: np.ndarray, moves: Sequence, t) -> np.ndarray:
    """Controller joint angles at times ``t`` of a task played move after move.

    Args:
        time_model: the task's time model.
        q_start: controller joint angles at each pose [rad], shape (N, nv)
            (``Evaluation.q_controller``).
        moves: the task's moves (``Evaluation.moves``: ``start``, ``dq`` [rad], ``time`` [s]);
            each starts from ``q_start[move.start]`` and covers ``move.dq`` (a joint may turn
            more than the difference of the two poses' angles when it wraps).
        t: times from the start of the task [s], shape (K,); after the last move the robot
            stays at its end.

    Returns:
        controller joint angles [rad], shape (K, nv).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    q = np.empty((t.size, np.shape(q_start)[1]))
    begin = 0.0
    q[:] = q_start[moves[0].start] if moves else q_start[0]
    for m in moves:
        q0 = np.asarray(q_start[m.start], dtype=float)
        sel = t >= begin
        if sel.any():
            q[sel] = joint_trajectory(time_model, q0, q0 + m.dq, m.time, t[sel] - begin)
        begin += m.time
    return q


def task_duration(moves: Sequence) -> float:
    """The time of a task [s]: the sum of its move times."""
    return float(sum(m.time for m in moves))
