"""Kinematics of many configurations at once: joint frames, tip poses, Jacobians, branch tests.

Pinocchio computes one configuration per call; the batched evaluation needs
forward kinematics of thousands of IK solutions (to label their branches and
to verify them). :class:`Chain` holds the serial chain of a Pinocchio model as
arrays and evaluates

    oMj(u) = oMj-1(u) * jMj(placement) * exp(axis_j u_j)

for a stack of configurations with numpy; a chain whose axes are all parallel to the
base z axis (a planar arm) with one angle per joint instead. It is checked against
Pinocchio in the tests (1e-12 m).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def wrap_angles(u) -> np.ndarray:
    """``pi - mod(pi - u, 2 pi)``: angles [rad] into (-pi, pi], bit for bit that expression.

    Like it, it gives exactly -pi for an angle a rounding above pi + 2 pi k (mod rounds up to 2 pi).

    np.mod costs 10 ns a value. For ``x = pi - u`` in [-2 pi, 4 pi) (angles up to one turn
    out, what solvers produce) it is ``x + 2 pi`` below 0, ``x - 2 pi`` from 2 pi on (exact:
    fmod is exact, and so is that difference) and x itself in between (NaN stays NaN); np.mod
    is called only for angles farther out.
    """
    two_pi = 2.0 * np.pi
    x = np.pi - np.asarray(u, dtype=float)
    below, above = x < 0.0, x >= two_pi
    if below.any() or above.any():
        far = (x < -two_pi) | (x >= 2.0 * two_pi)
        y = np.where(below, x + two_pi, np.where(above, x - two_pi, x))
        if far.any():
            y[far] = np.mod(x[far], two_pi)
        x = y
    return np.pi - x


def joint_axis(joint, normalized: bool = False) -> np.ndarray:
    """Axis of a 1-DOF joint in its own frame (the one lookup of the package).

    Args:
        normalized: divide an unaligned joint's axis by its norm (the closed forms' detection
            compares directions); the axes of RX/RY/RZ-type joints are unit vectors as they are.
    """
    kind = joint.shortname().removeprefix("JointModel")
    if kind[-1] in "XYZ" and len(kind) <= 4:  # RX, PY, RUBZ, ...
        return np.eye(3)["XYZ".index(kind[-1])]
    axis = np.asarray(joint.extract().axis, dtype=float)
    return axis / np.linalg.norm(axis) if normalized else axis


def sample_configurations(lower: np.ndarray, upper: np.ndarray, n: int, seed: int) -> np.ndarray:
    """n random joint configurations [rad], uniform in the limits clipped to one turn, shape (n, nv).

    ``lower + (upper - lower) * U`` with U from ``np.random.default_rng(seed).random``, the limits
    clipped to [-pi, pi] (beyond one turn a joint repeats itself); the one sampler of the package
    (family verification, slot labels, degenerate branch tests).

    Args:
        lower, upper: joint limits [rad], shape (nv,).
    """
    lo, hi = np.maximum(lower, -np.pi), np.minimum(upper, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (n, len(lo)))


def is_revolute(joint) -> bool:
    """True for a revolute joint (bounded or not), False for a prismatic one."""
    return joint.shortname().removeprefix("JointModel").startswith("R")


def rotations_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation matrices about a unit axis, shape (..., 3, 3) for angles [rad] of shape (...)."""
    K = pin.skew(np.asarray(axis, float))
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


class Frames:
    """Joint frames of a stack of configurations, in the base frame.

    The rotations are computed on first use: most callers (Jacobians, branch tests,
    planar checks) need only origins and axes, and a planar chain's rotation stacks
    cost more than the rest of its kinematics.

    Attributes:
        R: joint frame rotations, shape (..., nv, 3, 3).
        p: joint frame origins [m], shape (..., nv, 3).
        z: joint axes in the base frame, shape (..., nv, 3) (may be a read-only broadcast view).
        tip_R: tip rotation, shape (..., 3, 3).
        tip_p: tip position [m], shape (..., 3).
    """

    def __init__(self, p: np.ndarray, z: np.ndarray, tip_p: np.ndarray, rotations):
        """Args: p, z, tip_p as the attributes; rotations: () -> (R, tip_R), called at most once."""
        self.p, self.z, self.tip_p = p, z, tip_p
        self._rotations = rotations
        self._R = self._tip_R = None

    def _rotate(self) -> None:
        if self._R is None:
            self._R, self._tip_R = self._rotations()

    @property
    def R(self) -> np.ndarray:
        """Joint frame rotations, shape (..., nv, 3, 3)."""
        self._rotate()
        return self._R

    @property
    def tip_R(self) -> np.ndarray:
        """Tip rotation, shape (..., 3, 3)."""
        self._rotate()
        return self._tip_R


class Chain:
    """A serial chain (joint ids 1..nv, each the child of the one before) as arrays (cached state).

    A chain whose joint axes are all parallel to the base z axis (a planar arm, a SCARA
    with a vertical prismatic joint) is detected at q = 0 and evaluated with one angle per
    joint instead of 3x3 rotations (its axes stay parallel to z in every configuration).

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
        self._planar_setup()

    def _planar_setup(self) -> None:
        """Constants of the planar form, or ``self.planar = False``.

        With every axis along +-z in the base frame at q = 0 (sign ``sigma_j``), the joint
        motions are rotations about parallel axes, so the frame of joint j is
        ``Rz(theta_j) R_j(0)`` with ``theta_j = sum_{i <= j, revolute} sigma_i u_i``, and its
        origin ``o_j = o_{j-1} + Rz(theta_{j-1}) R_{j-1}(0) placement_j`` (plus a prismatic
        joint's ``sigma_j u_j`` along z).
        """
        _, z0, _, rotations = self._frames_3d(np.zeros((1, self.nv)))
        z0 = z0[0]
        self.planar = bool(np.all(np.abs(z0[:, :2]) <= 1e-12) and np.all(np.abs(np.abs(z0[:, 2]) - 1.0) <= 1e-12))
        if not self.planar:
            return
        R0 = rotations()[0][0]  # (nv, 3, 3): each joint's frame at q = 0
        self._sigma = np.sign(z0[:, 2])
        self._z = self._sigma[:, None] * np.array([0.0, 0.0, 1.0])
        self._z.flags.writeable = False
        self._R0 = R0
        # each joint origin's offset from the previous one, in base-aligned axes at q = 0
        self._offsets = np.vstack([self.place_p[:1], np.einsum("jab,jb->ja", R0[:-1], self.place_p[1:])])
        self._tip_offset = R0[self.tip_joint - 1] @ self.tip_p
        self._tip_R0 = R0[self.tip_joint - 1] @ self.tip_R
        # the Jacobian's constant factors: rows vx, vy (times dy, dx), vz and wz of each column
        rev = self.revolute
        self._jac_x, self._jac_y = np.where(rev, -self._sigma, 0.0), np.where(rev, self._sigma, 0.0)
        self._jac_z, self._jac_w = np.where(rev, 0.0, self._sigma), np.where(rev, self._sigma, 0.0)

    def frames(self, u: np.ndarray) -> Frames:
        """Forward kinematics of configurations u [rad or m], shape (..., nv)."""
        u = np.asarray(u, dtype=float)
        lead = u.shape[:-1]
        U = u.reshape(-1, self.nv)
        p, z, tip_p, rotations = (self._frames_planar if self.planar else self._frames_3d)(U)

        def shaped():
            R, tip_R = rotations()
            return R.reshape(*lead, self.nv, 3, 3), tip_R.reshape(*lead, 3, 3)

        z = np.broadcast_to(z, (*lead, self.nv, 3)) if z.ndim == 2 else z.reshape(*lead, self.nv, 3)
        return Frames(p.reshape(*lead, self.nv, 3), z, tip_p.reshape(*lead, 3), shaped)

    def _frames_planar(self, U: np.ndarray):
        """The planar form (see :meth:`_planar_setup`) of configurations U, shape (n, nv).

        Returns:
            origins (n, nv, 3) [m], axes (nv, 3) (the same in every configuration), tip positions
            (n, 3) [m], and a callable giving the rotations (n, nv, 3, 3) and (n, 3, 3).
        """
        n, nv = U.shape
        sigma, off = self._sigma, self._offsets
        ps = np.empty((n, nv, 3))
        theta = np.zeros(n)  # the angle of the current joint's frame [rad]
        c, s = np.ones(n), np.zeros(n)  # its cosine and sine
        x, y = np.full(n, off[0, 0]), np.full(n, off[0, 1])
        zc = np.full(n, off[0, 2])
        thetas = np.empty((n, nv))
        for j in range(nv):
            if j:
                x = x + (c * off[j, 0] - s * off[j, 1])
                y = y + (s * off[j, 0] + c * off[j, 1])
                zc = zc + off[j, 2]
            if self.revolute[j]:
                theta = theta + sigma[j] * U[:, j]
                c, s = np.cos(theta), np.sin(theta)
            else:
                zc = zc + sigma[j] * U[:, j]
            ps[:, j, 0], ps[:, j, 1], ps[:, j, 2] = x, y, zc
            thetas[:, j] = theta
            if j == self.tip_joint - 1:
                ct, st = c, s
        t = self.tip_joint - 1
        w = self._tip_offset
        tip_p = np.empty((n, 3))
        tip_p[:, 0] = ps[:, t, 0] + (ct * w[0] - st * w[1])
        tip_p[:, 1] = ps[:, t, 1] + (st * w[0] + ct * w[1])
        tip_p[:, 2] = ps[:, t, 2] + w[2]

        def rotations():
            return _rotate_z(np.cos(thetas), np.sin(thetas), self._R0), _rotate_z(ct, st, self._tip_R0)

        return ps, self._z, tip_p, rotations

    def _frames_3d(self, U: np.ndarray):
        """Forward kinematics of configurations U, shape (n, nv), with 3x3 rotations.

        Returns the same tuple as :meth:`_frames_planar` (axes of shape (n, nv, 3)).

        Products with the constant placements and axes are written as one matrix
        product over the whole stack (``(K*3, 3) @ (3, 3)``), and a joint's own
        rotation as ``R Rot(u) = R + sin(u) R K + (1 - cos(u)) R K^2`` (Rodrigues),
        so that no per-configuration 3x3 product is needed.
        """
        n = U.shape[0]
        R = np.broadcast_to(np.eye(3), (n, 3, 3))
        p = np.zeros((n, 3))
        Rs = np.empty((n, self.nv, 3, 3))
        ps = np.empty((n, self.nv, 3))
        zs = np.empty((n, self.nv, 3))
        # every joint's sine and 1 - cosine in two calls (elementwise: the floats of per-joint calls)
        sin_u, vers_u = np.sin(U), 1.0 - np.cos(U)
        for j in range(self.nv):
            # placement in the parent joint frame, then the joint's own motion
            R2 = R.reshape(-1, 3)
            p = p + (R2 @ self.place_p[j]).reshape(n, 3)
            R = (R2 @ self.place_R[j]).reshape(n, 3, 3)
            z = (R.reshape(-1, 3) @ self.axes[j]).reshape(n, 3)
            if self.revolute[j]:
                RK = (R.reshape(-1, 3) @ self._K[j]).reshape(n, 3, 3)
                RK2 = (R.reshape(-1, 3) @ self._K2[j]).reshape(n, 3, 3)
                R = R + sin_u[:, j, None, None] * RK + vers_u[:, j, None, None] * RK2
            else:
                p = p + z * U[:, j, None]
            Rs[:, j], ps[:, j], zs[:, j] = R, p, z
        Rt, pt = Rs[:, self.tip_joint - 1], ps[:, self.tip_joint - 1]
        tip_R = (Rt.reshape(-1, 3) @ self.tip_R).reshape(n, 3, 3)
        tip_p = pt + (Rt.reshape(-1, 3) @ self.tip_p).reshape(n, 3)
        return ps, zs, tip_p, lambda: (Rs, tip_R)

    def jacobians(self, f: Frames) -> np.ndarray:
        """Base-aligned tip Jacobians (Pinocchio's LOCAL_WORLD_ALIGNED), shape (..., 6, nv).

        Column j is ``[z_j x (p_tip - o_j); z_j]`` for a revolute joint, ``[z_j; 0]`` for a prismatic one.
        """
        if self.planar:  # z_j = sigma_j e_z: z_j x (p_tip - o_j) = sigma_j (-dy, dx, 0)
            p, tip = f.p, f.tip_p[..., None, :]
            J = np.empty(p.shape[:-2] + (6, self.nv))
            np.multiply(tip[..., 1] - p[..., 1], self._jac_x, out=J[..., 0, :])
            np.multiply(tip[..., 0] - p[..., 0], self._jac_y, out=J[..., 1, :])
            J[..., 2, :] = self._jac_z
            J[..., 3:5, :] = 0.0
            J[..., 5, :] = self._jac_w
        else:
            lin = cross(f.z, f.tip_p[..., None, :] - f.p)
            lin = np.where(self.revolute[:, None], lin, f.z)
            ang = np.where(self.revolute[:, None], f.z, 0.0)
            J = np.swapaxes(np.concatenate([lin, ang], axis=-1), -1, -2)  # (..., 6, nv)
        J[..., :, self.tip_joint :] = 0.0  # joints after the tip's parent do not move it
        return J


def _rotate_z(c: np.ndarray, s: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``Rz(theta) B`` for cos, sin of theta, shape (n, ...), and constant rotations B, shape (..., 3, 3)."""
    c, s = c[..., None], s[..., None]
    out = np.empty(c.shape[:-1] + B.shape[-2:])
    out[..., 0, :] = c * B[..., 0, :] - s * B[..., 1, :]
    out[..., 1, :] = s * B[..., 0, :] + c * B[..., 1, :]
    out[..., 2, :] = B[..., 2, :]
    return out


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
    if planar:  # the norm of (dx, dy) written out (np.linalg.norm's reduction over 2 entries costs 5x more)
        dx, dy = tip_p[..., 0] - p[..., 0], tip_p[..., 1] - p[..., 1]
        return np.sqrt(dx * dx + dy * dy), np.zeros(tip_p.shape[:-1])
    # the norms as np.linalg.norm computes them (sqrt of add.reduce of the squares: the same floats, without
    # its Python overhead, which is most of this function's cost on a few poses)
    d = tip_p - p
    dp = np.sqrt(np.add.reduce(d * d, axis=-1))
    cos = (np.einsum("...ij,...ij->...", tip_R, R) - 1.0) / 2.0
    # acos loses precision near 0: the skew part gives sin of the angle
    E = np.swapaxes(tip_R, -1, -2) @ R
    w = np.empty(E.shape[:-1])  # the skew part's (x, y, z), as np.stack would place them
    w[..., 0] = E[..., 2, 1] - E[..., 1, 2]
    w[..., 1] = E[..., 0, 2] - E[..., 2, 0]
    w[..., 2] = E[..., 1, 0] - E[..., 0, 1]
    s = np.sqrt(np.add.reduce(w * w, axis=-1)) / 2
    return dp, np.arctan2(s, np.minimum(np.maximum(cos, -1.0), 1.0))  # np.clip's values
