"""Unit slips in a task file, and how far a pose is from the arm's shoulder (for an unreachable pose's message).

Task files are in mm and degrees. Two slips are common: angles written in radians
(``wpr: [3.14159, 0, 0]``) and positions in metres (``xyz: [0.6, -0.6, 0.3]``). Both parse and
evaluate; :func:`unit_slips` says when the numbers look like them, so that the user sees a warning
line instead of a silent wrong answer or a puzzling "out of reach".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

RADIAN_LIMIT = 3.2  # [file units]: every angle within +-pi (and a little) looks like radians


@dataclass(frozen=True)
class Shoulder:
    """Where the arm's reach is measured from, in the base frame.

    Attributes:
        position: the shoulder [m]: joint 2's origin at q = 0 projected onto joint 1's axis (joint 1's
            origin for an arm of fewer than 3 joints); no joint moves it.
        reach: an upper bound of the tip's distance from it [m] (the link lengths and strokes after it).
    """

    position: np.ndarray
    reach: float


def shoulder(robot) -> Shoulder:
    """The :class:`Shoulder` of a robot (forward kinematics at q = 0, the robot's chain constants)."""
    chain = robot.chain
    if robot.nv < 3 or not chain.revolute[0]:
        return Shoulder(np.array(chain.place_p[0], float), float(chain.reach))
    o1 = np.array(chain.place_p[0], float)
    axis = chain.place_R[0] @ chain.axes[0]
    o2 = o1 + chain.place_R[0] @ chain.place_p[1]
    centre = o1 + axis * float(np.dot(o2 - o1, axis))
    strokes = sum(
        max(abs(lo), abs(hi))
        for lo, hi, rev in zip(robot.urdf_lower, robot.urdf_upper, chain.revolute, strict=True)
        if not rev
    )
    rest = np.linalg.norm(chain.place_p[2:], axis=1).sum() + np.linalg.norm(chain.tip_p)
    return Shoulder(centre, float(np.linalg.norm(o2 - centre) + rest + strokes))


REACH_SAMPLES = 2048  # random configurations of the reach estimate in an unreachable pose's message


def sampled_reach(robot, centre: np.ndarray) -> float:
    """The largest distance [m] of the tip from ``centre`` (base frame) over random joint values within the limits.

    A lower estimate of the reach that is close for a 6-axis arm (the sum of the link lengths, the
    :class:`Shoulder`'s bound, counts every offset as if it were in line). Seeded: the same every run.
    """
    lo = np.maximum(robot.urdf_lower, -np.pi)
    hi = np.minimum(robot.urdf_upper, np.pi)
    U = np.random.default_rng(0).uniform(lo, hi, size=(REACH_SAMPLES, robot.nv))
    # the chain's batched forward kinematics: one call instead of 2048 (every unreachable base an
    # optimizer tries builds this message, so it must cost little)
    return float(np.max(np.linalg.norm(robot.chain.frames(U).tip_p - centre, axis=1)))


def distance_text(robot, pose_world: pin.SE3, base: pin.SE3) -> str:
    """``at (600.0, -600.0, 300.0) mm, 1849 mm from the shoulder; the arm reaches about 1300 mm``.

    Args:
        pose_world: the pose [m] in the world frame, as the task file gives it; base: the base pose.
    """
    s = shoulder(robot)
    p_base = (base.inverse() * pose_world).translation
    d = float(np.linalg.norm(p_base - s.position)) if robot.task_space != "planar" else None
    if d is None:  # the planar arm: in the plane
        d = float(np.linalg.norm((p_base - s.position)[:2]))
    xyz = ", ".join(f"{v * 1000:.1f}" for v in pose_world.translation)
    reach = sampled_reach(robot, s.position)
    return f"at ({xyz}) mm, {d * 1000:.0f} mm from the shoulder; the arm reaches about {reach * 1000:.0f} mm"


def _numbers(entries: Sequence, key: str) -> list[float]:
    out: list[float] = []
    for e in entries:
        if isinstance(e, Mapping) and isinstance(e.get(key), Sequence):
            out += [float(v) for v in e[key] if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return out


def unit_slips(raw_poses: Sequence, robot) -> list[str]:
    """Warnings for poses whose numbers look like radians or metres (the task file's own values, mm and deg).

    Radians: every angle of ``wpr`` within +-``RADIAN_LIMIT`` and some not a whole number (degrees
    given as 0, 90, -180 are whole). Metres: every coordinate of ``xyz`` (``xy``) smaller in size than
    the robot's reach in metres (a reach of 1.3 m: every |value| < 1.3 "mm") and some not zero.
    """
    notes = []
    angles = _numbers(raw_poses, "wpr") + _numbers(raw_poses, "r")
    if angles and all(abs(a) <= RADIAN_LIMIT for a in angles) and any(a != round(a) for a in angles):
        notes.append(
            f"every pose angle lies within +-{RADIAN_LIMIT} and some are not whole numbers: they look like "
            "radians, but wpr is in degrees (multiply by 180/pi, e.g. 3.14159 -> 180)"
        )
    xyz = _numbers(raw_poses, "xy" if robot.task_space == "planar" else "xyz")
    reach_m = shoulder(robot).reach
    if xyz and any(v != 0 for v in xyz) and all(abs(v) < reach_m for v in xyz):
        notes.append(
            f"every pose coordinate is below {reach_m:.2f} in size, the reach of {robot.name} in metres: "
            "they look like metres, but xyz is in mm (multiply by 1000)"
        )
    return notes
