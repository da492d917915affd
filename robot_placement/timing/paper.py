"""The paper's time model (eq. 1-2): bang-bang acceleration per joint, limited by the slowest joint."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import TaskError
from .base import TimeModel, bang_bang


@dataclass(frozen=True, eq=False)
class PaperTimeModel(TimeModel):
    """Bang-bang acceleration per joint, limited by the slowest joint (eq. 1-2).

    Each joint accelerates at its maximum for half the move and decelerates for
    the other half:

        t_i = 2 sqrt(|dq_i| / amax_i)                       (eq. 1)
        t   = max_i t_i                                     (eq. 2)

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

    def joint_motion(self, t) -> np.ndarray:
        """The inverse of eq. 1: the motion [rad] joint i covers in time t [s], ``amax_i t^2 / 4``.

        Args:
            t: times [s], shape (...); returns shape (..., nv).
        """
        return self.accel * np.asarray(t, dtype=float)[..., None] ** 2 / 4.0

    def joint_motion_slope(self, t) -> np.ndarray:
        """d joint_motion / d t = ``amax_i t / 2`` [rad/s], shape (..., nv)."""
        return self.accel * np.asarray(t, dtype=float)[..., None] / 2.0

    def joint_time_slopes(self, dq: np.ndarray) -> np.ndarray:
        """d t_i / d dq_i = sign(dq_i) / sqrt(amax_i |dq_i|) [s/rad], shape (..., nv).

        This is eq. 9 with the exponent corrected to -3/4:
        ``(1/sqrt(a)) ((dq)^2)^(-3/4) dq``. It is unbounded at dq_i = 0, where
        t_i has a cusp; a joint that does not move is given slope 0 (the
        one-sided slopes are +inf and -inf, and its time 0 is a minimum).
        """
        dq = np.asarray(dq, dtype=float)
        mag = np.abs(dq)
        moving = mag > 0
        root = np.sqrt(self.accel * mag)
        return np.divide(np.sign(dq), root, out=np.zeros(np.broadcast(dq, root).shape), where=moving)

    def normalized(self) -> PaperTimeModel:
        """Accelerations ``amax_i / max(amax)`` (exactly 1 for equal ones): times x sqrt(max amax)."""
        return PaperTimeModel(self.accel / np.max(self.accel))

    def motion_caps(self, unit: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(amax_i unit^2 / 4) s_j^2`` and ``2 (amax_i unit^2 / 4) s_j`` (eq. 1 is homogeneous in t).

        Written as a product with ``s_j^2`` so that the caps are the same numbers whatever the
        time scale (see :func:`robot_placement.optimize.minimax.minimax`).
        """
        s = np.asarray(s, dtype=float)
        a_n = self.accel * unit * unit / 4.0  # how far joint i gets in s_j = 1 (eq. 1)
        return a_n[None, :] * s[:, None] ** 2, 2.0 * a_n[None, :] * s[:, None]

    def profile(self, d: np.ndarray, T: float, tau: np.ndarray) -> np.ndarray:
        """Every joint bang-bang over T: the slowest at its own acceleration, the others at 4 d_i / T^2."""
        return bang_bang(d, T, tau)
