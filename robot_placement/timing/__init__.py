"""Time models: how long a joint-interpolated move takes.

Every model gives a per-joint time ``t_i(|dq_i|)`` [s] for a controller joint motion
``dq_i`` [rad]; a coordinated move lasts as long as its slowest joint, plus a constant
``move_overhead_s`` (the fanuc model's filter), and a task lasts the sum of its moves:

    t_move = max_i t_i(|dq_i|) + move_overhead_s          (eq. 2, generalized)

Kinds (see docs/time-models.md):

* ``paper``: eq. 1, ``t_i = 2 sqrt(|dq_i| / amax_i)`` (:class:`PaperTimeModel`);
* ``trapezoid``: acceleration and velocity limits (:class:`TrapezoidTimeModel`);
* ``fanuc``: the trapezoid with a minimum acceleration time and a filter delay (:class:`FanucTimeModel`);
* ``ruckig``: jerk-limited time-optimal moves computed by ruckig (:class:`RuckigTimeModel`).

The rest of the package uses a model only through the :class:`TimeModel` interface.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import TaskError
from .base import TimeModel, per_joint
from .paper import PaperTimeModel
from .ruckig_model import RuckigTimeModel
from .trapezoid import FanucTimeModel, TrapezoidTimeModel

TIME_MODEL_KINDS = ("paper", "trapezoid", "fanuc", "ruckig")
FANUC_FILTER_S = 0.1  # [s] default filter time constant: "this filter adds approximately 0.1 seconds"
# which optional parameters each kind takes (accel is taken by all)
KIND_PARAMETERS = {
    "paper": (),
    "trapezoid": ("velocity",),
    "fanuc": ("velocity", "filter_s", "min_accel_time_s"),
    "ruckig": ("velocity", "jerk"),
}
UNITS = {"accel": "deg/s^2", "velocity": "deg/s", "jerk": "deg/s^3", "filter_s": "s", "min_accel_time_s": "s"}

__all__ = [
    "FANUC_FILTER_S",
    "KIND_PARAMETERS",
    "TIME_MODEL_KINDS",
    "FanucTimeModel",
    "PaperTimeModel",
    "RuckigTimeModel",
    "TimeModel",
    "TrapezoidTimeModel",
    "make_time_model",
]


def make_time_model(
    kind: str,
    accel,
    nv: int,
    *,
    velocity=None,
    jerk=None,
    filter_s=None,
    min_accel_time_s=None,
) -> TimeModel:
    """A time model from SI values (the task file's are converted by :mod:`robot_placement.task`).

    Args:
        kind: one of ``TIME_MODEL_KINDS``.
        accel: joint accelerations [rad/s^2]: one number for all joints or one per joint.
        nv: number of controller joints.
        velocity: joint velocities [rad/s] (trapezoid, fanuc, ruckig; required by them).
        jerk: joint jerks [rad/s^3] (ruckig; required).
        filter_s: the fanuc filter's time constant [s] (default 0.1 s).
        min_accel_time_s: the fanuc minimum acceleration time [s] (default 0: none).

    Raises:
        TaskError: unknown kind, a parameter the kind does not take or lacks, a wrong count or value.
    """
    if kind not in TIME_MODEL_KINDS:
        raise TaskError(f"time_model kind {kind!r} is unknown; use one of {', '.join(TIME_MODEL_KINDS)}")
    given = {"velocity": velocity, "jerk": jerk, "filter_s": filter_s, "min_accel_time_s": min_accel_time_s}
    for key, value in given.items():
        if value is not None and key not in KIND_PARAMETERS[kind]:
            users = [k for k, p in KIND_PARAMETERS.items() if key in p]
            raise TaskError(f"time_model.{key} is not used by kind {kind}; remove it or use kind {' or '.join(users)}")
    a = per_joint(accel, nv, "time_model.accel", UNITS["accel"], scale=180.0 / np.pi)
    if kind == "paper":
        return PaperTimeModel(a)
    if velocity is None:
        raise TaskError(f"time_model kind {kind} needs velocity; give time_model.velocity (deg/s)")
    v = per_joint(velocity, nv, "time_model.velocity", UNITS["velocity"], scale=180.0 / np.pi)
    if kind == "trapezoid":
        return TrapezoidTimeModel(a, v)
    if kind == "fanuc":
        T = per_joint(FANUC_FILTER_S if filter_s is None else filter_s, nv, "time_model.filter_s", "s", positive=False)
        t_acc = per_joint(0.0 if min_accel_time_s is None else min_accel_time_s, nv, "time_model.min_accel_time_s",
                          "s", positive=False)  # fmt: skip
        return FanucTimeModel(a, v, T, t_acc)
    if jerk is None:
        raise TaskError("time_model kind ruckig needs jerk; give time_model.jerk (deg/s^3)")
    return RuckigTimeModel(a, v, per_joint(jerk, nv, "time_model.jerk", UNITS["jerk"], scale=180.0 / np.pi))
