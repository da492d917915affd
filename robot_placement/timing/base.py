"""The time-model interface: per-joint times of a joint-interpolated move.

Every model is "per-joint time ``t_i(|dq_i|)``; a move lasts ``max_i t_i`` plus a
constant ``move_overhead_s``" (eq. 2 generalized). The rest of the package uses a
model only through the methods of :class:`TimeModel`. Inside, joint motions are
controller angles [rad], times [s].
"""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError


def per_joint(value, nv: int, key: str, unit: str, *, positive: bool = True, scale: float = 1.0) -> np.ndarray:
    """One value per controller joint from one number or ``nv`` numbers (SI), checked.

    Args:
        value: a number or a sequence of numbers [SI].
        nv: number of controller joints.
        key: the task-file key for messages (``"time_model.velocity"``).
        unit: the task-file unit for messages (``"deg/s"``).
        positive: values must be > 0 (else >= 0).
        scale: factor from SI to the task-file unit, for messages (``180 / pi`` for angles).

    Raises:
        TaskError: a wrong count, a non-finite or out-of-range value.
    """
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1:
        raise TaskError(f"{key} must be one number or a list of {nv} numbers ({unit})")
    if a.size == 1:
        a = np.full(nv, float(a[0]))
    if a.shape != (nv,):
        raise TaskError(f"{key} has {a.size} values but the robot has {nv} joints; give 1 or {nv} ({unit})")
    bad = ~np.isfinite(a) | ((a <= 0) if positive else (a < 0))
    if np.any(bad):
        i = int(np.argmax(bad))
        what = "> 0" if positive else ">= 0"
        raise TaskError(f"{key} must be finite and {what} ({unit}); joint {i + 1} has {a[i] * scale:g}")
    return a


class TimeModel:
    """Base of the time models (a mixin of frozen dataclasses).

    A subclass defines ``kind``, ``accel`` [rad/s^2] (nv,) and the per-joint maps:

    * :meth:`joint_times` ``t_i(|dq_i|)`` [s] and :meth:`joint_time_slopes` ``d t_i / d dq_i`` [s/rad];
    * :meth:`joint_motion` ``d_i(t)``, the inverse: the motion joint i covers in time t [rad],
      and :meth:`joint_motion_slope` ``d d_i / d t`` [rad/s];
    * :meth:`normalized`: the same model with every time multiplied by ``sqrt(max_i accel_i)``
      (for the scale-free minimax of :mod:`robot_placement.optimize`);
    * :meth:`profile`: the joint's position over a move of a given duration (for :meth:`trajectory`).
    """

    kind: str = ""
    accel: np.ndarray

    @property
    def nv(self) -> int:
        """Number of controller joints."""
        return int(self.accel.size)

    @property
    def move_overhead_s(self) -> float:
        """A constant added to every move [s] (0 except the fanuc model's filter)."""
        return 0.0

    # -- to be defined by the models ------------------------------------------------------

    def joint_times(self, dq: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """t_i(|dq_i|) [s] for joint motions dq [rad], shape (..., nv)."""
        raise NotImplementedError

    def joint_time_slopes(self, dq: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """d t_i / d dq_i [s/rad], shape (..., nv); 0 where a joint does not move."""
        raise NotImplementedError

    def joint_motion(self, t) -> np.ndarray:  # pragma: no cover - abstract
        """The motion [rad] joint i covers in time t [s] (the inverse of t_i); t shape (...) -> (..., nv)."""
        raise NotImplementedError

    def joint_motion_slope(self, t) -> np.ndarray:  # pragma: no cover - abstract
        """d joint_motion_i / d t [rad/s]; t shape (...) -> (..., nv)."""
        raise NotImplementedError

    def normalized(self) -> TimeModel:  # pragma: no cover - abstract
        """The model whose times are this model's times x sqrt(max_i accel_i) (limits rescaled)."""
        raise NotImplementedError

    def profile(self, d: np.ndarray, T: float, tau: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """Position [rad] of joints moving d >= 0 [rad], shape (nv,), in a move of duration T [s].

        ``tau`` are times [s], shape (K,); returns shape (K, nv), 0 before 0 and d after the move.
        """
        raise NotImplementedError

    # -- shared --------------------------------------------------------------------------

    def move_times(self, dq: np.ndarray) -> np.ndarray:
        """Move times ``max_i t_i + move_overhead_s`` [s] for motions dq, shape (..., nv) -> (...)."""
        return self.joint_times(dq).max(axis=-1) + self.move_overhead_s

    def move_time(self, dq: np.ndarray) -> tuple[float, np.ndarray, int]:
        """Eq. 2 (+ the overhead): (move time [s], per-joint times [s], index of the limiting joint)."""
        t = self.joint_times(dq)
        i = int(np.argmax(t))
        return float(t[i]) + self.move_overhead_s, t, i

    def motion_caps(self, unit: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The epigraph constraints of minimax: ``d_i(unit s_j)`` and its derivative in s_j.

        Args:
            unit: the time unit [s of this model].
            s: move-time variables, shape (m,), ``tau_j = unit s_j``.

        Returns:
            caps [rad] and d caps / d s_j [rad], shapes (m, nv).
        """
        t = unit * np.asarray(s, dtype=float)
        return self.joint_motion(t), unit * self.joint_motion_slope(t)

    def trajectory(self, q0, q1, t) -> np.ndarray:
        """Joint positions of one move q0 -> q1 [rad] at times t [s] from its start.

        Every joint starts and stops with the others: the kinematic part of the move lasts
        ``T = max_i t_i`` and each joint follows its own profile stretched to T within its
        limits (see each model). Before 0 the positions are q0, after the move q1.

        Args:
            q0: controller angles at the start [rad], shape (nv,).
            q1: controller angles at the end [rad], shape (nv,).
            t: times [s], shape (K,) (or a number).

        Returns:
            positions [rad], shape (K, nv).
        """
        q0 = np.asarray(q0, dtype=float)
        dq = np.asarray(q1, dtype=float) - q0
        tau = np.atleast_1d(np.asarray(t, dtype=float))
        T = float(self.joint_times(dq).max())
        if T <= 0.0:
            return np.broadcast_to(q0, (tau.size, q0.size)).copy()
        return q0 + np.sign(dq) * self.profile(np.abs(dq), T, tau)


def bang_bang_fraction(r: np.ndarray) -> np.ndarray:
    """The paper's normalized profile s(r) (Fig. 2): 0 at r = 0, 1 at r >= 1, s(1/2) = 1/2.

    ``s = 2 r^2`` up to 1/2, ``1 - 2 (1 - r)^2`` after: full acceleration for half the move, full
    deceleration for the other half.

    Args:
        r: normalized time t / T, any shape; clipped to [0, 1].
    """
    r = np.clip(np.asarray(r, dtype=float), 0.0, 1.0)
    return np.where(r <= 0.5, 2.0 * r * r, 1.0 - 2.0 * (1.0 - r) ** 2)


def bang_bang(d: np.ndarray, T: float, tau: np.ndarray) -> np.ndarray:
    """Positions of the bang-bang profile covering d in T: accelerate for T/2, decelerate for T/2.

    ``x = d s(tau / T)`` with :func:`bang_bang_fraction`; the acceleration is ``4 d / T^2``.

    Args:
        d: joint motions [rad], shape (nv,); T: the move time [s]; tau: times [s], shape (K,).

    Returns:
        positions from the start [rad], shape (K, nv).
    """
    return d * bang_bang_fraction(tau / T)[:, None]


def trapezoid_profile(d: np.ndarray, T: float, tau: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Positions of the trapezoid with acceleration a covering d in exactly T (T >= its least time).

    The cruise velocity is the smaller root of ``d = v (T - v/a)``,
    ``v = 2 d / (T + sqrt(T^2 - 4 d / a))`` (<= the joint's limit since T >= t_i), reached
    after ``v / a``.
    """
    v = 2.0 * d / (T + np.sqrt(np.maximum(T * T - 4.0 * d / a, 0.0)))
    ta = v / a
    x = np.clip(tau, 0.0, T)[:, None]
    up = 0.5 * a * x * x
    cruise = 0.5 * a * ta * ta + v * (x - ta)
    down = d - 0.5 * a * (T - x) ** 2
    return np.where(x <= ta, up, np.where(x >= T - ta, down, cruise))
