"""Jerk-limited, time-optimal point-to-point moves computed by the ruckig package.

`ruckig <https://github.com/pantor/ruckig>`_ (PyPI ``ruckig``) computes the time-optimal
trajectory from rest to rest under per-joint velocity, acceleration and jerk limits and
synchronizes the joints to the slowest one. Per-joint times are single-DOF ruckig runs;
for rest-to-rest moves every duration above a joint's least one is feasible, so the
synchronized duration (``Trajectory.duration`` of the multi-DOF run) is their maximum
(checked in tests/timing/test_time_models.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import TaskError
from .base import TimeModel, per_joint

DEG = 180.0 / np.pi
FD_STEP = 1e-6  # relative step of the central differences of joint_time_slopes


def _ruckig():
    try:
        import ruckig
    except ImportError:  # pragma: no cover - a dependency
        raise TaskError("time_model kind ruckig needs the ruckig package; pip install ruckig") from None
    return ruckig


def jerk_motion(t, v: np.ndarray, a: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The farthest a joint gets from rest to rest in time t [s] under limits v, a, j, and d/dt.

    Closed form of the time-optimal rest-to-rest profile (jerk phases of ``a/j``, acceleration
    phases, cruise), checked against ruckig's times in tests. With ``t_j = a / j``:

    * ``t <= 4 t_j`` or, when ``a^2 / j > v``, ``t <= 4 sqrt(v / j)``: ``d = 2 j (t/4)^3``
      (the acceleration limit is not reached);
    * up to ``2 T1``, ``T1 = v / a + a / j`` (v not reached): peak velocity
      ``vp = a (t/2 - a/j)``, ``d = vp t / 2``;
    * beyond: ``d = v (t - T1)`` with ``T1 = v/a + a/j`` (or ``2 sqrt(v/j)`` when the
      acceleration limit is never reached).

    d(t) is continuous, increasing and C1 except where the velocity limit is first reached.

    Args:
        t: times [s], shape (...); limits shape (nv,).

    Returns:
        d [rad] and d d / d t [rad/s], shape (..., nv).
    """
    t = np.maximum(np.asarray(t, dtype=float)[..., None], 0.0)
    reach_a = a * a / j <= v
    T1 = np.where(reach_a, v / a + a / j, 2.0 * np.sqrt(v / j))
    t1 = np.where(reach_a, 4.0 * a / j, 2.0 * T1)  # end of the jerk-only regime
    # jerk only
    d1, s1 = 2.0 * j * (t / 4.0) ** 3, 1.5 * j * (t / 4.0) ** 2
    # constant acceleration reached, velocity not
    vp = a * (t / 2.0 - a / j)
    d2, s2 = vp * t / 2.0, a * t / 4.0 + vp / 2.0
    # cruise
    d3, s3 = v * (t - T1), np.broadcast_to(v, np.broadcast(t, v).shape)
    d = np.where(t <= t1, d1, np.where(t <= 2.0 * T1, d2, d3))
    s = np.where(t <= t1, s1, np.where(t <= 2.0 * T1, s2, s3))
    return d, s


def jerk_time(d, v: np.ndarray, a: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The least rest-to-rest time [s] for distances d >= 0 [rad] (the inverse of :func:`jerk_motion`).

    ``t = 4 (d / (2 j))^(1/3)`` in the jerk-only regime, ``t = 2 (vp / a + a / j)`` with
    ``vp = (sqrt(a^4 / j^2 + 4 a d) - a^2 / j) / 2`` while v is not reached, ``d / v + T1`` beyond.
    Used where ruckig reports an error (on a regime boundary, e.g. d exactly ``2 a^3 / j^2``).
    """
    d = np.abs(np.asarray(d, dtype=float))
    reach_a = a * a / j <= v
    T1 = np.where(reach_a, v / a + a / j, 2.0 * np.sqrt(v / j))
    t1 = np.where(reach_a, 4.0 * a / j, 2.0 * T1)
    d1 = 2.0 * j * (t1 / 4.0) ** 3
    d_v = v * T1
    b = a * a / j
    vp = (np.sqrt(b * b + 4.0 * a * d) - b) / 2.0
    return np.where(d <= d1, 4.0 * np.cbrt(d / (2.0 * j)), np.where(d <= d_v, 2.0 * (vp / a + a / j), d / v + T1))


@dataclass(frozen=True, eq=False)
class RuckigTimeModel(TimeModel):
    """Synchronized, jerk-limited, time-optimal point-to-point motion (ruckig), rest to rest.

    ``t_i`` is the duration of ruckig's single-DOF trajectory from rest at 0 to rest at
    ``|dq_i|`` under ``velocity_i``, ``accel_i``, ``jerk_i``; the move lasts ``max_i t_i``,
    which equals the duration of ruckig's synchronized multi-DOF trajectory.
    ``joint_time_slopes`` are central finite differences of t_i (relative step 1e-6);
    ``joint_motion`` is the closed form of :func:`jerk_motion`.

    Attributes:
        accel: maximum joint accelerations [rad/s^2], shape (nv,).
        velocity: maximum joint velocities [rad/s], shape (nv,).
        jerk: maximum joint jerks [rad/s^3], shape (nv,).
    """

    accel: np.ndarray
    velocity: np.ndarray
    jerk: np.ndarray
    kind: str = "ruckig"

    def __post_init__(self):
        a = per_joint(self.accel, np.size(self.accel), "time_model.accel", "deg/s^2", scale=DEG)
        v = per_joint(self.velocity, a.size, "time_model.velocity", "deg/s", scale=DEG)
        j = per_joint(self.jerk, a.size, "time_model.jerk", "deg/s^3", scale=DEG)
        for name, value in (("accel", a), ("velocity", v), ("jerk", j)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_one", None)

    def _single(self):
        """A cached single-DOF ruckig generator (not thread safe)."""
        if self._one is None:
            rk = _ruckig()
            one = (rk.Ruckig(1), rk.InputParameter(1), rk.Trajectory(1), rk.Result, rk.RuckigError)
            object.__setattr__(self, "_one", one)
        return self._one

    def _times(self, d: np.ndarray, i: int) -> np.ndarray:
        """Single-DOF ruckig durations of joint i for distances d >= 0 [rad] (one run per distinct d)."""
        otg, inp, traj, result, error = self._single()
        inp.max_velocity = [float(self.velocity[i])]
        inp.max_acceleration = [float(self.accel[i])]
        inp.max_jerk = [float(self.jerk[i])]
        inp.current_position = [0.0]
        values, inverse = np.unique(d, return_inverse=True)
        out = np.zeros(values.size)
        for k, x in enumerate(values):
            if x <= 0.0:
                continue
            inp.target_position = [float(x)]
            try:
                ok = otg.calculate(inp, traj) in (result.Working, result.Finished)
            except error:  # ruckig.RuckigError, e.g. exactly on a profile boundary
                ok = False
            if ok:
                out[k] = traj.duration
            else:  # the closed form of the same profile (equal to ruckig's within 1e-12 s elsewhere)
                out[k] = float(jerk_time(x, self.velocity[i], self.accel[i], self.jerk[i]))
        return out[inverse].reshape(d.shape)

    def joint_times(self, dq: np.ndarray) -> np.ndarray:
        d = np.abs(np.asarray(dq, dtype=float))
        out = np.empty(d.shape)
        for i in range(self.nv):
            out[..., i] = self._times(d[..., i], i)
        return out

    def joint_time_slopes(self, dq: np.ndarray) -> np.ndarray:
        """Central differences ``(t_i(d (1 + h)) - t_i(d (1 - h))) / (2 h d)``, h = 1e-6, times sign(dq_i).

        0 where a joint does not move (t_i has a cusp ~ d^(1/3) there).
        """
        dq = np.asarray(dq, dtype=float)
        d = np.abs(dq)
        hi, lo = np.empty(d.shape), np.empty(d.shape)
        for i in range(self.nv):
            hi[..., i] = self._times(d[..., i] * (1.0 + FD_STEP), i)
            lo[..., i] = self._times(d[..., i] * (1.0 - FD_STEP), i)
        step = 2.0 * FD_STEP * d
        return np.sign(dq) * np.divide(hi - lo, step, out=np.zeros(d.shape), where=d > 0)

    def joint_motion(self, t) -> np.ndarray:
        return jerk_motion(t, self.velocity, self.accel, self.jerk)[0]

    def joint_motion_slope(self, t) -> np.ndarray:
        return jerk_motion(t, self.velocity, self.accel, self.jerk)[1]

    def normalized(self) -> RuckigTimeModel:
        """Times x c, c = sqrt(max a): accelerations / c^2, velocities / c, jerks / c^3."""
        m = float(np.max(self.accel))
        c = np.sqrt(m)
        return RuckigTimeModel(self.accel / m, self.velocity / c, self.jerk / (m * c))

    def trajectory(self, q0, q1, t) -> np.ndarray:
        """Ruckig's synchronized trajectory q0 -> q1 (``Trajectory.at_time``), positions (K, nv) [rad]."""
        rk = _ruckig()
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        tau = np.atleast_1d(np.asarray(t, dtype=float))
        n = self.nv
        otg, inp, traj = rk.Ruckig(n), rk.InputParameter(n), rk.Trajectory(n)
        inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
            self.velocity.tolist(),
            self.accel.tolist(),
            self.jerk.tolist(),
        )
        r = otg.calculate(inp, traj)
        if r not in (rk.Result.Working, rk.Result.Finished):
            raise TaskError(f"ruckig failed ({r}) for the move; check time_model")
        out = np.empty((tau.size, n))
        for k, x in enumerate(np.clip(tau, 0.0, traj.duration)):
            out[k] = traj.at_time(float(x))[0]
        return out

    def synchronized_duration(self, dq) -> float:
        """The duration of ruckig's multi-DOF synchronized trajectory for the move dq [s]."""
        rk = _ruckig()
        n = self.nv
        otg, inp, traj = rk.Ruckig(n), rk.InputParameter(n), rk.Trajectory(n)
        inp.current_position, inp.target_position = [0.0] * n, np.asarray(dq, dtype=float).tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
            self.velocity.tolist(),
            self.accel.tolist(),
            self.jerk.tolist(),
        )
        otg.calculate(inp, traj)
        return float(traj.duration)
