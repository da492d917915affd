"""Trapezoidal velocity profiles: per-joint acceleration and velocity limits, synchronized to the slowest joint."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import TimeModel, per_joint, trapezoid_profile

DEG = 180.0 / np.pi  # [deg/rad], for messages


def trapezoid_times(dq: np.ndarray, a: np.ndarray, v: np.ndarray, d_v: np.ndarray) -> np.ndarray:
    """``t = 2 sqrt(d/a)`` if ``d <= d_v = v^2/a`` else ``d/v + v/a`` [s], d = |dq|, shape (..., nv).

    The first branch is eq. 1 written exactly as :class:`PaperTimeModel` writes it.
    """
    d = np.abs(dq)
    with np.errstate(over="ignore"):
        return np.where(d <= d_v, 2.0 * np.sqrt(d / a), d / v + v / a)


def trapezoid_slopes(dq: np.ndarray, a: np.ndarray, v: np.ndarray, d_v: np.ndarray) -> np.ndarray:
    """d t / d dq = sign(dq) / sqrt(a |dq|) below d_v, sign(dq) / v above; 0 where dq = 0 [s/rad].

    The two branches meet with the same slope 1/v at d_v (t is C1).
    """
    dq = np.asarray(dq, dtype=float)
    d = np.abs(dq)
    root = np.sqrt(a * d)
    inv = np.where(d <= d_v, np.divide(1.0, root, out=np.zeros(np.broadcast(d, root).shape), where=d > 0), 1.0 / v)
    return np.sign(dq) * inv


def trapezoid_motion(t, a: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`trapezoid_times` and its slope: ``(d(t), d'(t))``, t shape (...) -> (..., nv).

    ``d = a t^2 / 4, d' = a t / 2`` for ``t <= 2 v / a`` (the velocity is not reached), else
    ``d = v (t - v/a), d' = v``; C1 at ``t = 2 v / a``.
    """
    t = np.asarray(t, dtype=float)[..., None]
    with np.errstate(over="ignore", invalid="ignore"):
        t_v = 2.0 * v / a
        short = t <= t_v
        d = np.where(short, a * t**2 / 4.0, v * (t - v / a))
        slope = np.where(short, a * t / 2.0, v)
    return d, np.broadcast_to(slope, d.shape).copy()


@dataclass(frozen=True, eq=False)
class TrapezoidTimeModel(TimeModel):
    """Per-joint acceleration and velocity limits, every joint synchronized to the slowest.

    A joint moving d = |dq_i| accelerates at a_i until it reaches v_i, cruises, and brakes at a_i:

        t_i = 2 sqrt(d / a_i)          if d <= v_i^2 / a_i   (eq. 1: v_i not reached)
        t_i = d / v_i + v_i / a_i      otherwise

    and the joint-interpolated move lasts ``max_i t_i`` (eq. 2), as on industrial controllers.

    Attributes:
        accel: maximum joint accelerations [rad/s^2], shape (nv,).
        velocity: maximum joint velocities [rad/s], shape (nv,).
    """

    accel: np.ndarray
    velocity: np.ndarray
    kind: str = "trapezoid"

    def __post_init__(self):
        a = per_joint(self.accel, np.size(self.accel), "time_model.accel", "deg/s^2", scale=DEG)
        v = per_joint(self.velocity, a.size, "time_model.velocity", "deg/s", scale=DEG)
        object.__setattr__(self, "accel", a)
        object.__setattr__(self, "velocity", v)
        with np.errstate(over="ignore"):
            object.__setattr__(self, "_d_v", v * v / a)

    @property
    def effective_accel(self) -> np.ndarray:
        """The acceleration the profile uses [rad/s^2] (``accel`` here)."""
        return self.accel

    def joint_times(self, dq: np.ndarray) -> np.ndarray:
        return trapezoid_times(dq, self.effective_accel, self.velocity, self._d_v)

    def joint_time_slopes(self, dq: np.ndarray) -> np.ndarray:
        return trapezoid_slopes(dq, self.effective_accel, self.velocity, self._d_v)

    def joint_motion(self, t) -> np.ndarray:
        return trapezoid_motion(t, self.effective_accel, self.velocity)[0]

    def joint_motion_slope(self, t) -> np.ndarray:
        return trapezoid_motion(t, self.effective_accel, self.velocity)[1]

    def normalized(self) -> TrapezoidTimeModel:
        """Times x c, c = sqrt(max a): accelerations / c^2 (= a / max a), velocities / c."""
        m = float(np.max(self.accel))
        return TrapezoidTimeModel(self.accel / m, self.velocity / np.sqrt(m))

    def profile(self, d: np.ndarray, T: float, tau: np.ndarray) -> np.ndarray:
        """Each joint a trapezoid at its own acceleration, its cruise velocity lowered to end at T."""
        return trapezoid_profile(d, T, tau, self.effective_accel)


@dataclass(frozen=True, eq=False)
class FanucTimeModel(TimeModel):
    """The trapezoid with FANUC's minimum acceleration time and trajectory filter.

    The FANUC controller (the paper's "Six Degree of Freedom Example") specifies a joint move
    by maximum joint velocities and a minimum acceleration time, and smooths it with an
    exponential filter. Here:

    * the acceleration phase lasts at least ``t_acc`` = ``min_accel_time_s``: the effective
      acceleration is ``a_eff_i = min(a_i, v_i / t_acc_i)`` (0 means no minimum);
    * :class:`TrapezoidTimeModel` with ``a_eff`` and ``v`` gives ``t_i``;
    * a first-order filter ``T y' + y = x`` of time constant T = ``filter_s`` follows a
      ramp with a lag of exactly T and settles about T after its input stops, so it adds
      T to every move: the move lasts ``max_i t_i + max_i T_i`` (the joints stop together,
      then each settles after its own T_i).

    Attributes:
        accel: maximum joint accelerations [rad/s^2], shape (nv,).
        velocity: maximum joint velocities [rad/s], shape (nv,).
        filter_s: filter time constant T per joint [s], >= 0.
        min_accel_time_s: minimum acceleration time per joint [s], >= 0.
    """

    accel: np.ndarray
    velocity: np.ndarray
    filter_s: np.ndarray
    min_accel_time_s: np.ndarray
    kind: str = "fanuc"

    def __post_init__(self):
        a = per_joint(self.accel, np.size(self.accel), "time_model.accel", "deg/s^2", scale=DEG)
        nv = a.size
        v = per_joint(self.velocity, nv, "time_model.velocity", "deg/s", scale=DEG)
        T = per_joint(self.filter_s, nv, "time_model.filter_s", "s", positive=False)
        t_acc = per_joint(self.min_accel_time_s, nv, "time_model.min_accel_time_s", "s", positive=False)
        for name, value in (("accel", a), ("velocity", v), ("filter_s", T), ("min_accel_time_s", t_acc)):
            object.__setattr__(self, name, value)
        with np.errstate(divide="ignore"):
            a_eff = np.minimum(a, np.where(t_acc > 0, v / np.where(t_acc > 0, t_acc, 1.0), np.inf))
        object.__setattr__(self, "_trap", TrapezoidTimeModel(a_eff, v))

    @property
    def effective_accel(self) -> np.ndarray:
        """``min(a_i, v_i / t_acc_i)`` [rad/s^2]."""
        return self._trap.accel

    @property
    def move_overhead_s(self) -> float:
        """The filter's delay, ``max_i T_i`` [s]."""
        return float(np.max(self.filter_s))

    def joint_times(self, dq: np.ndarray) -> np.ndarray:
        return self._trap.joint_times(dq)

    def joint_time_slopes(self, dq: np.ndarray) -> np.ndarray:
        return self._trap.joint_time_slopes(dq)

    def joint_motion(self, t) -> np.ndarray:
        return self._trap.joint_motion(t)

    def joint_motion_slope(self, t) -> np.ndarray:
        return self._trap.joint_motion_slope(t)

    def normalized(self) -> FanucTimeModel:
        """Times x c, c = sqrt(max a): accelerations / c^2, velocities / c, time constants x c."""
        m = float(np.max(self.accel))
        c = np.sqrt(m)
        return FanucTimeModel(self.accel / m, self.velocity / c, self.filter_s * c, self.min_accel_time_s * c)

    def profile(self, d: np.ndarray, T: float, tau: np.ndarray) -> np.ndarray:
        """The synchronized trapezoid (at a_eff), smoothed by a moving average over each joint's T_i.

        The average over the last T_i of a trapezoid ``x``, ``y(t) = (X(t) - X(t - T_i)) / T_i``
        with ``X`` the integral of x, ends exactly at ``T + T_i`` and keeps x's velocity and
        acceleration bounds; it stands for the filter in trajectories (the first-order filter's
        output reaches q1 only asymptotically, with the same delay T_i).
        """
        a = self.effective_accel
        Tf = self.filter_s
        X = _trapezoid_integral(d, T, a)
        tau = tau[:, None]
        smooth = (X(tau) - X(tau - Tf)) / np.where(Tf > 0, Tf, 1.0)
        raw = trapezoid_profile(d, T, tau[:, 0], a)
        return np.where(Tf > 0, smooth, raw)


def _trapezoid_integral(d: np.ndarray, T: float, a: np.ndarray):
    """``X(tau) = int_0^tau x``, x the trapezoid of :func:`trapezoid_profile` (0 before 0, d after T)."""
    v = 2.0 * d / (T + np.sqrt(np.maximum(T * T - 4.0 * d / a, 0.0)))
    ta = v / a
    x1 = 0.5 * a * ta * ta  # position at the end of the acceleration
    I1 = a * ta**3 / 6.0
    I2 = I1 + x1 * (T - 2 * ta) + 0.5 * v * (T - 2 * ta) ** 2  # at T - ta
    IT = I2 + d * ta - a * ta**3 / 6.0  # at T

    def X(tau):
        x = np.clip(tau, 0.0, T)
        r = T - x
        up = a * x**3 / 6.0
        cruise = I1 + x1 * (x - ta) + 0.5 * v * (x - ta) ** 2
        down = IT - (d * r - a * r**3 / 6.0)
        inside = np.where(x <= ta, up, np.where(x >= T - ta, down, cruise))
        return inside + d * np.maximum(tau - T, 0.0)

    return X
