"""Time models: how long a joint-interpolated move takes.

The paper's model (eq. 1-2): each joint accelerates at its maximum for half
the move and decelerates for the other half, so joint i needs

    t_i = 2 sqrt(|dq_i| / amax_i)                       (eq. 1)

and a coordinated move lasts as long as its slowest joint,

    t = max_i t_i                                       (eq. 2).

A task lasts the sum of its moves. Joint motions ``dq`` are controller
angles [rad], accelerations [rad/s^2].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import TaskError

TIME_MODEL_KINDS = ("paper",)


@dataclass(frozen=True, eq=False)
class PaperTimeModel:
    """Bang-bang acceleration per joint, limited by the slowest joint (eq. 1-2).

    Attributes:
        accel: maximum joint accelerations [rad/s^2], shape (nv,), all > 0.
    """

    accel: np.ndarray
    kind: str = "paper"

    def __post_init__(self):
        a = np.asarray(self.accel, dtype=float)
        if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a <= 0):
            shown = np.round(np.rad2deg(np.atleast_1d(a)), 6).tolist()
            raise TaskError(f"joint accelerations must be finite and > 0, got {shown} deg/s^2")
        object.__setattr__(self, "accel", a)

    def joint_times(self, dq: np.ndarray) -> np.ndarray:
        """t_i of eq. 1 [s] for joint motions dq [rad], shape (..., nv)."""
        return 2.0 * np.sqrt(np.abs(dq) / self.accel)

    def joint_motion(self, t: np.ndarray) -> np.ndarray:
        """The inverse of eq. 1: the motion [rad] joint i covers in time t [s], ``amax_i t^2 / 4``.

        Args:
            t: times [s], shape (...); returns shape (..., nv).
        """
        return self.accel * np.asarray(t, dtype=float)[..., None] ** 2 / 4.0

    def joint_time_slopes(self, dq: np.ndarray) -> np.ndarray:
        """d t_i / d dq_i = sign(dq_i) / sqrt(amax_i |dq_i|) [s/rad], shape (nv,).

        This is eq. 9 with the exponent corrected to -3/4:
        ``(1/sqrt(a)) ((dq)^2)^(-3/4) dq``. It is unbounded at dq_i = 0, where
        t_i has a cusp; a joint that does not move is given slope 0 (the
        one-sided slopes are +inf and -inf, and its time 0 is a minimum).
        """
        dq = np.asarray(dq, dtype=float)
        mag = np.abs(dq)
        out = np.zeros_like(dq)
        moving = mag > 0
        out[moving] = np.sign(dq[moving]) / np.sqrt(self.accel[moving] * mag[moving])
        return out

    def move_time(self, dq: np.ndarray) -> tuple[float, np.ndarray, int]:
        """Eq. 2: (move time [s], per-joint times [s], index of the limiting joint)."""
        t = self.joint_times(dq)
        i = int(np.argmax(t))
        return float(t[i]), t, i


def make_time_model(kind: str, accel, nv: int) -> PaperTimeModel:
    """A time model from user units.

    Args:
        kind: ``"paper"``.
        accel: joint accelerations [rad/s^2]: one number for all joints or one per joint.
        nv: number of controller joints.
    """
    if kind not in TIME_MODEL_KINDS:
        raise TaskError(f"time_model kind {kind!r} is unknown; use one of {', '.join(TIME_MODEL_KINDS)}")
    a = np.atleast_1d(np.asarray(accel, dtype=float))
    if a.size == 1:
        a = np.full(nv, float(a[0]))
    if a.shape != (nv,):
        raise TaskError(f"time_model accel has {a.size} values but the robot has {nv} joints; give 1 or {nv}")
    return PaperTimeModel(a)
