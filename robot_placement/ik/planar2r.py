"""Closed-form IK of a planar 2R arm (the paper's 2-DOF example and any arm of that shape).

With link vectors of lengths l1, l2 in the base's x-y plane and both joint axes
along the base z axis, the tip at ``d`` from joint 1 satisfies the law of cosines

    cos(beta) = (|d|^2 - l1^2 - l2^2) / (2 l1 l2),

with beta the angle of link 2 relative to link 1 (two solutions, +-acos), and
link 1's angle ``alpha = atan2(d) - atan2(l2 sin beta, l1 + l2 cos beta)``.
The joint values follow from the zero-pose angles of the links and the axis signs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..kinematics import joint_axis, wrap_angles


@dataclass(frozen=True)
class Planar2RParameters:
    """Geometry of a planar 2R arm at u = 0, in the base frame.

    Attributes:
        origin: joint 1's position, x y [m], shape (2,).
        l1, l2: link lengths in the plane [m] (joint 1 -> joint 2, joint 2 -> tip).
        phi1, phi2: directions of the two links at u = 0 [rad].
        signs: +1 where the joint turns about +z, -1 about -z, shape (2,).
    """

    origin: np.ndarray
    l1: float
    l2: float
    phi1: float
    phi2: float
    signs: np.ndarray


def detect_planar2r(model: pin.Model, tip_id: int) -> Planar2RParameters:
    """The planar 2R parameters of a model; ValueError(reason) when it is not one."""
    if model.nv != 2 or model.njoints != 3:
        raise ValueError(f"a planar 2R arm has 2 joints, this one {model.nv}")
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    signs = []
    for j in (1, 2):
        if not model.joints[j].shortname().removeprefix("JointModel").startswith("R"):
            raise ValueError(f"joint {j} is not revolute")
        z = data.oMi[j].rotation @ joint_axis(model.joints[j])
        if abs(abs(z[2]) - 1.0) > 1e-9:
            raise ValueError(f"joint {j}'s axis is not the base z axis")
        signs.append(np.sign(z[2]))
    o1, o2 = data.oMi[1].translation, data.oMi[2].translation
    tip = data.oMf[tip_id].translation
    d1, d2 = (o2 - o1)[:2], (tip - o2)[:2]
    l1, l2 = float(np.linalg.norm(d1)), float(np.linalg.norm(d2))
    scale = max(l1 + l2, 1e-300)
    if min(l1, l2) < 1e-9 * scale:
        raise ValueError("a link of the planar arm has zero length in the plane")
    return Planar2RParameters(
        o1[:2].copy(), l1, l2, float(np.arctan2(d1[1], d1[0])), float(np.arctan2(d2[1], d2[0])), np.array(signs)
    )


def solve_planar2r(params: Planar2RParameters, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both solutions for tip positions p [m], shape (N, 3) (x, y used; R ignored: orientation is free).

    Returns:
        u: URDF joint values [rad] wrapped into (-pi, pi], shape (N, 2, 2); solution 0 has
        beta = +acos(.), solution 1 beta = -acos(.).
        valid: shape (N, 2), False where |d| is outside [|l1 - l2|, l1 + l2] (beyond rounding).
    """
    l1, l2 = params.l1, params.l2
    dx, dy = p[:, 0] - params.origin[0], p[:, 1] - params.origin[1]  # the tip from joint 1
    r2 = dx * dx + dy * dy
    c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    valid = np.abs(c) <= 1.0 + 1e-12
    beta = np.arccos(np.clip(c, -1.0, 1.0))
    # the angle of the tip seen from link 1 for +beta; for -beta it is -gamma (sin and atan2 are odd)
    gamma = np.arctan2(l2 * np.sin(beta), l1 + l2 * np.cos(beta))
    phi = np.arctan2(dy, dx)
    theta1 = np.stack([phi - gamma, phi + gamma], axis=1) - params.phi1  # (N, 2): link 1, both solutions
    theta2 = np.stack([beta, -beta], axis=1) - (params.phi2 - params.phi1)
    # each joint wrapped on its own: link 2's angles are mostly in range already (wrap_angles skips those)
    u = np.stack([wrap_angles(theta1 * params.signs[0]), wrap_angles(theta2 * params.signs[1])], axis=-1)
    return u, np.repeat(valid[:, None], 2, axis=1)
