"""Kinematics of many configurations at once: joint frames, tip poses, Jacobians, branch tests.

Pinocchio computes one configuration per call; the batched evaluation needs
forward kinematics of thousands of IK solutions (to label their branches and
to verify them). :class:`Chain` holds the serial chain of a Pinocchio model as
arrays and evaluates

    oMj(u) = oMj-1(u) * jMj(placement) * exp(axis_j u_j)

for a stack of configurations with numpy. It is checked against Pinocchio in
the tests (1e-12 m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


def joint_axis(joint) -> np.ndarray:
    """Unit axis of a 1-DOF joint in its own frame."""
    kind = joint.shortname().removeprefix("JointModel")
    if kind[-1] in "XYZ" and len(kind) <= 4:  # RX, PY, RUBZ, ...
        return np.eye(3)["XYZ".index(kind[-1])]
    return np.asarray(joint.extract().axis, dtype=float)


def is_revolute(joint) -> bool:
    """True for a revolute joint (bounded or not), False for a prismatic one."""
    return joint.shortname().removeprefix("JointModel").startswith("R")


def rotations_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation matrices about a unit axis, shape (..., 3, 3) for angles [rad] of shape (...)."""
    K = pin.skew(np.asarray(axis, float))
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


@dataclass(frozen=True, eq=False)
class Frames:
    """Joint frames of a stack of configurations, in the base frame.

    Attributes:
        R: joint frame rotations, shape (..., nv, 3, 3).
        p: joint frame origins [m], shape (..., nv, 3).
        z: joint axes in the base frame, shape (..., nv, 3).
        tip_R: tip rotation, shape (..., 3, 3).
        tip_p: tip position [m], shape (..., 3).
    """

    R: np.ndarray
    p: np.ndarray
    z: np.ndarray
    tip_R: np.ndarray
    tip_p: np.ndarray


class Chain:
    """A serial chain (joint ids 1..nv, each the child of the one before) as arrays (cached state).

    Args:
        model: a Pinocchio model whose joints form one chain of 1-DOF joints.
        tip_id: the frame id of the tip.
    """

    def __init__(self, model: pin.Model, tip_id: int):
        nv = model.njoints - 1
        if any(model.parents[j] != j - 1 for j in range(1, model.njoints)):
            raise ValueError("the joints do not form one serial chain")
        self.nv = nv
        self.axes = np.array([joint_axis(model.joints[j]) for j in range(1, model.njoints)])
        self.revolute = np.array([is_revolute(model.joints[j]) for j in range(1, model.njoints)])
        K = np.array([pin.skew(a) for a in self.axes])
        self._K, self._K2 = K, K @ K
        self.place_R = np.array([model.jointPlacements[j].rotation for j in range(1, model.njoints)])
        self.place_p = np.array([model.jointPlacements[j].translation for j in range(1, model.njoints)])
        frame = model.frames[tip_id]
        self.tip_joint = int(frame.parentJoint)
        self.tip_R = frame.placement.rotation.copy()
        self.tip_p = frame.placement.translation.copy()
        # the largest distance the tip can be from joint 1's origin (which no joint moves)
        links = np.linalg.norm(self.place_p[1:], axis=1).sum() + np.linalg.norm(self.tip_p)
        stroke = np.zeros(nv)
        stroke[~self.revolute] = np.maximum(np.abs(model.lowerPositionLimit), np.abs(model.upperPositionLimit))[
            ~self.revolute
        ]
        self.reach = float(links + stroke.sum())

    def frames(self, u: np.ndarray) -> Frames:
        """Forward kinematics of configurations u [rad or m], shape (..., nv).

        Products with the constant placements and axes are written as one matrix
        product over the whole stack (``(K*3, 3) @ (3, 3)``), and a joint's own
        rotation as ``R Rot(u) = R + sin(u) R K + (1 - cos(u)) R K^2`` (Rodrigues),
        so that no per-configuration 3x3 product is needed.
        """
        u = np.asarray(u, dtype=float)
        lead = u.shape[:-1]
        n = int(np.prod(lead, dtype=int))
        U = u.reshape(n, self.nv)
        R = np.broadcast_to(np.eye(3), (n, 3, 3))
        p = np.zeros((n, 3))
        Rs = np.empty((n, self.nv, 3, 3))
        ps = np.empty((n, self.nv, 3))
        zs = np.empty((n, self.nv, 3))
        for j in range(self.nv):
            # placement in the parent joint frame, then the joint's own motion
            R2 = R.reshape(-1, 3)
            p = p + (R2 @ self.place_p[j]).reshape(n, 3)
            R = (R2 @ self.place_R[j]).reshape(n, 3, 3)
            z = (R.reshape(-1, 3) @ self.axes[j]).reshape(n, 3)
            if self.revolute[j]:
                RK = (R.reshape(-1, 3) @ self._K[j]).reshape(n, 3, 3)
                RK2 = (R.reshape(-1, 3) @ self._K2[j]).reshape(n, 3, 3)
                sj, cj = np.sin(U[:, j])[:, None, None], np.cos(U[:, j])[:, None, None]
                R = R + sj * RK + (1.0 - cj) * RK2
            else:
                p = p + z * U[:, j, None]
            Rs[:, j], ps[:, j], zs[:, j] = R, p, z
        Rt, pt = Rs[:, self.tip_joint - 1], ps[:, self.tip_joint - 1]
        tip_R = (Rt.reshape(-1, 3) @ self.tip_R).reshape(n, 3, 3)
        tip_p = pt + (Rt.reshape(-1, 3) @ self.tip_p).reshape(n, 3)
        return Frames(
            Rs.reshape(*lead, self.nv, 3, 3),
            ps.reshape(*lead, self.nv, 3),
            zs.reshape(*lead, self.nv, 3),
            tip_R.reshape(*lead, 3, 3),
            tip_p.reshape(*lead, 3),
        )

    def jacobians(self, f: Frames) -> np.ndarray:
        """Base-aligned tip Jacobians (Pinocchio's LOCAL_WORLD_ALIGNED), shape (..., 6, nv).

        Column j is ``[z_j x (p_tip - o_j); z_j]`` for a revolute joint, ``[z_j; 0]`` for a prismatic one.
        """
        lin = cross(f.z, f.tip_p[..., None, :] - f.p)
        lin = np.where(self.revolute[:, None], lin, f.z)
        ang = np.where(self.revolute[:, None], f.z, 0.0)
        J = np.concatenate([lin, ang], axis=-1)  # (..., nv, 6)
        J[..., self.tip_joint :, :] = 0.0  # joints after the tip's parent do not move it
        return np.swapaxes(J, -1, -2)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (3), written out: np.cross's generality costs more than the product here."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def pose_errors(tip_R: np.ndarray, tip_p: np.ndarray, R: np.ndarray, p: np.ndarray, planar: bool):
    """Position [m] and rotation [rad] errors between reached and target poses, shapes (...).

    The rotation error is the angle of ``tip_R^T R`` (0 for a planar task, whose orientation is free).
    """
    if planar:
        return np.linalg.norm((tip_p - p)[..., :2], axis=-1), np.zeros(tip_p.shape[:-1])
    dp = np.linalg.norm(tip_p - p, axis=-1)
    cos = (np.einsum("...ij,...ij->...", tip_R, R) - 1.0) / 2.0
    # acos loses precision near 0: the skew part gives sin of the angle
    E = np.swapaxes(tip_R, -1, -2) @ R
    s = (
        np.linalg.norm(
            np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0], E[..., 1, 0] - E[..., 0, 1]], -1),
            axis=-1,
        )
        / 2
    )
    return dp, np.arctan2(s, np.clip(cos, -1.0, 1.0))
