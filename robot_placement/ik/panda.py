"""Closed-form inverse kinematics of the Franka Emika Panda and its kin, with q7 as the redundancy parameter.

Reference: Y. He, S. Liu, "Analytical Inverse Kinematics for Franka Emika Panda - a Geometric Solver for
7-DOF Manipulators with Unconventional Design", ICCMA 2021 (below: He & Liu). The Panda is not an SRS
arm (:mod:`.srs`): joint 4 sits 82.5 mm off the shoulder-wrist plane and axis 7 misses the wrist point by
88 mm, so no arm angle splits its IK. He & Liu take the last joint's value q7 as the parameter: with q7
fixed, the pose of link 6 follows from the tip pose, and the remaining six joints have a closed form
because axes 1, 2, 3 meet in a shoulder point ``S`` and axes 5, 6 meet in a wrist point ``W``.

Geometry (product of exponentials at u = 0 in the robot's base frame, axes ``z_j`` through points ``P_j``,
``R_j = exp(z_j^ u_j)``, tip pose ``(R_0, p_0)`` at u = 0; the Panda's URDF values are these angles):

1. **Link 6** (fixed q7): ``g = T T_0^-1 exp(-xi_7 q7)`` equals ``exp(xi_1 u_1) ... exp(xi_6 u_6)``; its
   rotation is ``G = R R_0^T R_7^T`` and it moves the wrist point to ``W_t = g W``
   (= ``R R_0^T (R_7^T (W - P_7) + P_7 - p_0) + p``), which joints 5, 6 leave where it is.
2. **Elbow** (He & Liu's q4 from the triangle S, O4, W): ``W_t - S = R_1 R_2 R_3 x(u_4)`` with
   ``x(u_4) = P_4 - S + R_4 (W - P_4)``, so ``|W_t - S|^2 = K + 2 rho cos(u_4 - phi)`` (``K``, ``rho``,
   ``phi`` from the geometry): ``u_4 = phi +- acos((D^2 - K) / (2 rho))``, two roots.
3. **Wrist** (q5, q6): from ``R_1 ... R_6 = G``, ``R_5 R_6 c = R_4^T x(u_4)`` with ``c = G^T (W_t - S)``,
   Paden-Kahan subproblem 2 on axes 5, 6 (two roots).
4. **Shoulder** (q1, q2, q3): ``R_1 R_2 R_3 = M = G R_6^T R_5^T R_4^T``: subproblem 2 on axes 1, 2 for
   ``R_1 R_2 z_3 = M z_3`` (two roots), then u_3 by subproblem 1.

So every q7 gives up to 8 solutions, slot ``4 i_shoulder + 2 i_elbow + i_wrist`` (i = 0 for the + root),
the slot layout of :mod:`.srs`, so that the redundancy's grid and polish
(:mod:`robot_placement.evaluation.redundancy`) treat q7 as the SRS arm's arm angle. The branch tests
(:func:`panda_branch_tests`) are the signs whose zeros are the roots' meeting points: ``sin(u_2)``
(axes 1 and 3 aligned), ``((S - O_4) x (W - S)) . z_4`` (the arm stretched or folded about axis 4) and
``(S - W) . (z_5 x z_6)`` (the shoulder in the plane of axes 5 and 6), so that each slot is one branch.

He & Liu keep only the Panda's in-limit q4 root and its "case-consistent" solution; here all 8 are
returned (the folded elbow of the Panda has both q4 roots in its limits) and the evaluation keeps those in
the limits. Joint values are in (-pi, pi], shifted by a turn where only that value is inside the joint's
limits (the Panda's joint 6 runs to 215 deg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..kinematics import joint_axis, sample_configurations, wrap_angles
from .solutions import IKSolutions, branch_test_table, manipulability_of_frames, same_at_parameter
from .srs import ParameterSolver, _angle_between, _nearest_point, _rot, _sp1, _sp2, arm_angle_grid

__all__ = [
    "PandaParameters",
    "PandaSolver",
    "detect_panda",
    "make_panda_solver",
    "panda_branch_tests",
    "panda_geometry_arrays",
    "solve_panda_at",
]

LENGTH_TOL = 1e-9  # [-] axes meet to this, relative to the arm's size (the closed form is exact on such arms)
PARAMETER_SAMPLES = 72  # q7 samples of solve_many (slots: 8 per sample); 24 (the SRS count) missed a 1.2 % better
# basin of a 3-pose task that 72 finds: q7 turns the whole arm, its in-limit windows are narrower than an arm angle's
SOLVE_BATCH = 4096  # solutions per batch of solve_many


@dataclass(frozen=True)
class PandaParameters:
    """Geometry of a Panda-like arm at u = 0, in the robot's base frame.

    Attributes:
        z: unit joint axes, shape (7, 3); P: a point of each axis (the joint origins) [m], shape (7, 3).
        S: shoulder point (axes 1, 2, 3) [m]; W: wrist point (axes 5, 6) [m]; shape (3,) each.
        R0, p0: tip rotation (3, 3) and position (3,) [m] at u = 0.
        K, rho, phi: ``|W_t - S|^2 = K + 2 rho cos(u_4 - phi)`` [m^2, m^2, rad].
        e3: a unit vector perpendicular to axis 3, shape (3,) (subproblem 1 of u_3).
        lower, upper: URDF joint limits [rad], shape (7,) (the turn of each returned value).
    """

    z: np.ndarray
    P: np.ndarray
    S: np.ndarray
    W: np.ndarray
    R0: np.ndarray
    p0: np.ndarray
    K: float
    rho: float
    phi: float
    e3: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def _geometry(model: pin.Model, tip_id: int):
    """Axes, origins at u = 0, the tip pose and the size of a 7R serial chain; ValueError for another shape."""
    n = model.njoints - 1
    if model.nq != 7 or model.nv != 7 or n != 7:
        raise ValueError(f"the model has {n} joints (nq = {model.nq}); a Panda-like arm has exactly 7 revolute joints")
    for j in range(1, 8):
        joint = model.joints[j]
        if joint.nq != 1 or not joint.shortname().removeprefix("JointModel").startswith("R"):
            raise ValueError(f"joint {j} ({model.names[j]!r}) is not a revolute joint ({joint.shortname()})")
        if model.parents[j] != j - 1:
            raise ValueError(f"the joints are not one serial chain: joint {j}'s parent is joint {model.parents[j]}")
    if model.frames[tip_id].parentJoint != 7:
        raise ValueError(f"the tip frame moves with joint {model.frames[tip_id].parentJoint}, not after joint 7")
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(7))
    T_tip = pin.updateFramePlacement(model, data, tip_id)
    P = np.array([data.oMi[j].translation for j in range(1, 8)])
    Z = np.array([data.oMi[j].rotation @ joint_axis(model.joints[j]) for j in range(1, 8)])
    Z /= np.linalg.norm(Z, axis=1)[:, None]
    pts = [*P, T_tip.translation]
    size = max(sum(float(np.linalg.norm(b - a)) for a, b in zip(pts[:-1], pts[1:], strict=True)), 1e-300)
    return Z, P, T_tip, size


def detect_panda(model: pin.Model, tip_id: int) -> PandaParameters:
    """Parameters of a 7R arm whose axes 1, 2, 3 meet in a point and axes 5, 6 in another (He & Liu's shape).

    Conditions (lengths relative to the arm's size, the polyline through the joint origins and the tip, to
    ``LENGTH_TOL``): seven revolute joints in one chain with the tip after joint 7; axes 1, 2, 3 meet in S;
    axes 5, 6 meet in W; axes 1 and 2, 2 and 3, 5 and 6 not parallel; the elbow angle u_4 changes the
    shoulder-wrist distance (``rho > 0``: axis 4 passes through neither S nor W).

    Raises:
        ValueError: the arm is not of this family; the message names the failed condition.
    """
    Z, P, T_tip, size = _geometry(model, tip_id)
    S, miss_s = _nearest_point(list(P[0:3]), list(Z[0:3]))
    W, miss_w = _nearest_point(list(P[4:6]), list(Z[4:6]))
    if miss_s > LENGTH_TOL * size:
        raise ValueError(f"axes 1, 2, 3 (shoulder) do not meet in one point (miss {1e3 * miss_s:.4g} mm)")
    for i, j in ((0, 1), (1, 2), (4, 5)):
        if min(_angle_between(Z[i], Z[j]), np.pi - _angle_between(Z[i], Z[j])) < 1e-6:
            raise ValueError(f"axes {i + 1} and {j + 1} are parallel")
    if miss_w > LENGTH_TOL * size:
        raise ValueError(f"axes 5 and 6 (wrist) do not meet in one point (miss {1e3 * miss_w:.4g} mm)")
    z4, a, v = Z[3], P[3] - S, W - P[3]
    v_par = (v @ z4) * z4
    v_perp = v - v_par
    A, B = float(a @ v_perp), float(a @ np.cross(z4, v_perp))
    rho = float(np.hypot(A, B))
    if rho <= 1e-6 * size * size:
        raise ValueError("joint 4 does not change the shoulder-wrist distance (axis 4 passes through S or W)")
    z3 = Z[2]
    e3 = np.eye(3)[int(np.argmin(np.abs(z3)))]
    e3 = e3 - (e3 @ z3) * z3
    return PandaParameters(
        z=Z,
        P=P,
        S=S,
        W=W,
        R0=T_tip.rotation.copy(),
        p0=T_tip.translation.copy(),
        K=float(a @ a + v @ v + 2.0 * (a @ v_par)),
        rho=rho,
        phi=float(np.arctan2(B, A)),
        e3=e3 / np.linalg.norm(e3),
        lower=np.array(model.lowerPositionLimit, dtype=float),
        upper=np.array(model.upperPositionLimit, dtype=float),
    )


def panda_branch_tests(model: pin.Model, tip_id: int) -> tuple:
    """The three branch tests of a Panda-like arm (module docstring), or () where its joint origins do not fit.

    The tests read joint origins: joint 2's must be S, joint 5's W, and axis 3 must lie along axis 1 at u = 0
    (then ``sin(u_2)`` is the shoulder roots' sign); otherwise no test is given (one branch, ``any``).
    """
    from ..robot.branches import BranchTest  # the robot package imports the IK: imported here, at use

    try:
        params = detect_panda(model, tip_id)
    except ValueError:
        return ()
    _, P, _, size = _geometry(model, tip_id)
    z = params.z
    fits = (
        np.linalg.norm(P[1] - params.S) <= LENGTH_TOL * size
        and np.linalg.norm(P[4] - params.W) <= LENGTH_TOL * size
        and np.linalg.norm(np.cross(z[0], z[2])) <= 1e-9
        and abs(float(z[0] @ z[1])) <= 1e-9
    )
    if not fits:
        return ()
    return (
        BranchTest("shoulder", "joint_sign", (2,), None, "sp", "sn"),
        BranchTest("elbow", "elbow", (4, 2), 5, "ep", "en"),
        BranchTest("wrist", "shoulder", (5, 6), 2, "wp", "wn"),
    )


def _in_limits_turn(params: PandaParameters, u: np.ndarray) -> np.ndarray:
    """u (..., 7) in (-pi, pi], each joint turned by +-2 pi where only the turned value is inside its limits."""
    u = wrap_angles(u)
    lo, hi = params.lower, params.upper
    up = (u < lo) & (u + 2.0 * np.pi <= hi)
    down = (u > hi) & (u - 2.0 * np.pi >= lo)
    return u + 2.0 * np.pi * up - 2.0 * np.pi * down


def solve_panda_at(params: PandaParameters, R: np.ndarray, p: np.ndarray, q7: np.ndarray, family=None):
    """Solutions of tip poses at given values of joint 7 (He & Liu's closed form; no loop over the poses).

    Args:
        params: from :func:`detect_panda`.
        R, p: tip rotations (..., 3, 3) and positions (..., 3) [m] in the robot's base frame.
        q7: joint 7's values [rad], broadcastable with the poses' leading shape.
        family: None for all 8 solutions, else the solution index (0-7) of each pose, broadcastable.

    Returns:
        u: URDF joint values [rad], shape (..., 8, 7) (family None; slot ``4 i_shoulder + 2 i_elbow + i_wrist``)
            or (..., 7); NaN where no solution exists.
        valid: shape (..., 8) or (...), the geometry admits the solution (the caller checks it by FK).
    """
    R, p, q7 = np.asarray(R, float), np.asarray(p, float), np.asarray(q7, float)
    if family is None:
        return solve_panda_at(params, R[..., None, :, :], p[..., None, :], q7[..., None], np.arange(8))
    fam = np.asarray(family)
    shape = np.broadcast_shapes(p.shape[:-1], q7.shape, fam.shape)
    R, p = np.broadcast_to(R, shape + (3, 3)), np.broadcast_to(p, shape + (3,))
    q7, fam = np.broadcast_to(q7, shape), np.broadcast_to(fam, shape)
    ss, se, sw = (np.where(fam & bit, -1.0, 1.0) for bit in (4, 2, 1))
    z, S = params.z, params.S
    with np.errstate(invalid="ignore", divide="ignore"):
        # 1. link 6: G = R R0^T R7^T, and the wrist point it carries
        RR0 = R @ params.R0.T
        R7t = np.swapaxes(_rot(z[6], q7), -1, -2)
        G = RR0 @ R7t
        w7 = np.einsum("...ij,j->...i", R7t, params.W - params.P[6]) + params.P[6] - params.p0
        Wt = np.einsum("...ij,...j->...i", RR0, w7) + p
        d = Wt - S
        D2 = np.einsum("...i,...i->...", d, d)
        # 2. elbow: D^2 = K + 2 rho cos(u4 - phi)
        cos4 = (D2 - params.K) / (2.0 * params.rho)
        tol = 8 * np.finfo(float).eps * (1.0 + abs(params.K) / params.rho)
        ok = (np.abs(cos4) <= 1.0 + tol) & np.isfinite(cos4) & np.isfinite(R).all(axis=(-1, -2))
        u4 = params.phi + se * np.arccos(np.clip(cos4, -1.0, 1.0))
        R4 = _rot(z[3], u4)
        # 3. wrist: R5 R6 c = R4^T x(u4) = R4^T (P4 - S) + (W - P4), c = G^T (W_t - S)
        c = np.einsum("...ji,...j->...i", G, d)
        y = np.einsum("...ji,j->...i", R4, params.P[3] - S) + (params.W - params.P[3])
        u5, u6, ok_w = _sp2(z[4], z[5], c, y, sw)
        # 4. shoulder: R1 R2 R3 = M = G R6^T R5^T R4^T
        M = G @ np.swapaxes(R4 @ _rot(z[4], u5) @ _rot(z[5], u6), -1, -2)
        u1, u2, ok_s = _sp2(z[0], z[1], np.broadcast_to(z[2], shape + (3,)), M @ z[2], ss)
        R12 = _rot(z[0], u1) @ _rot(z[1], u2)
        target = np.einsum("...ji,...j->...i", R12, M @ params.e3)
        u3 = _sp1(z[2], np.broadcast_to(params.e3, target.shape), target)
    u = _in_limits_turn(params, np.stack([u1, u2, u3, u4, u5, u6, q7], axis=-1))
    valid = ok & ok_w & ok_s & np.isfinite(u).all(axis=-1)
    return np.where(valid[..., None], u, np.nan), valid


class PandaSolver(ParameterSolver):
    """He & Liu's closed form as an :class:`~robot_placement.ik.IKSolver`: 8 solutions at each sampled q7.

    The redundancy parameter is joint 7's value (the SRS solver's arm angle, here ``psi = u_7``): the
    evaluation optimizes it per pose like the arm angle (:mod:`robot_placement.evaluation.redundancy`, compiled:
    ``srs_kernel.panda_solve`` is this closed form per scalar). ``solve_many`` returns ``S = 8 n_psi`` slots per
    target (slot ``8 i + k``: solution k at ``arm_angle_grid(n_psi)[i]``), each checked by FK (1e-9 m /
    1e-9 rad) and labelled by the robot's branch tests.
    """

    name = "panda"

    def __init__(self, robot, params: PandaParameters, note: str = "", n_psi: int = PARAMETER_SAMPLES):
        self.robot = robot
        self.params = params
        self.note = note
        self.n_psi = n_psi

    def solve_parameter(self, R, p, psi, family, exact: bool = True):
        """Unchecked solutions at q7 = psi (:func:`solve_panda_at`; ``exact`` is the SRS interface's, always exact)."""
        return solve_panda_at(self.params, R, p, psi, family)

    def solve_at(self, R: np.ndarray, p: np.ndarray, psi: np.ndarray, family=None):
        """Solutions at q7 = psi [rad] (:func:`solve_panda_at`), FK checked: u, ok, frames."""
        u, valid = solve_panda_at(self.params, R, p, psi, family)
        R, p = np.asarray(R), np.asarray(p)
        if family is None:
            R, p = R[..., None, :, :], p[..., None, :]
        return self._check(u, valid, R, p)

    def solve_many(self, R, p, warm=None, wanted=None, checked: bool = True) -> IKSolutions:
        """See :meth:`robot_placement.ik.IKSolver.solve_many`; ``checked=False``: no FK check, no manipulability."""
        robot = self.robot
        R, p = np.asarray(R, float), np.asarray(p, float)
        n, S = len(p), 8 * self.n_psi
        psi = arm_angle_grid(self.n_psi)
        u, ok = np.zeros((n, S, 7)), np.zeros((n, S), dtype=bool)
        branch, w = np.full((n, S), -1), np.zeros((n, S))
        table = _test_table(robot)
        if not checked and table is not None:  # compiled (srs_kernel.panda_solve), the arithmetic of solve_panda_at
            from . import srs_kernel  # numba: compiled on first use

            c = robot.chain
            chain = tuple(np.ascontiguousarray(x, float) for x in (c.place_R, c.place_p, c.axes, c.tip_R, c.tip_p))
            geo = panda_geometry_arrays(self.params)
            srs_kernel.grid_solutions(geo, np.ascontiguousarray(R), np.ascontiguousarray(p), self.n_psi, u, ok)
            srs_kernel.grid_labels(u, ok, table, chain, branch)
            return IKSolutions(u, ok, branch, None, False)
        step = max(1, SOLVE_BATCH // S)
        for a in range(0, n, step):
            sl = slice(a, a + step)
            uc, valid = solve_panda_at(self.params, R[sl, None], p[sl, None], psi[None, :])  # (n, n_psi, 8, 7)
            m = len(uc)
            uc, valid = uc.reshape(m, S, 7), valid.reshape(m, S)
            if not checked:
                u[sl], ok[sl] = np.where(valid[..., None], uc, 0.0), valid
                continue
            u[sl], ok[sl], f = self._check(uc, valid, R[sl, None], p[sl, None])
            branch[sl] = np.where(ok[sl], robot.branch_index(u[sl], f), -1)
            w[sl] = manipulability_of_frames(robot, f)
        if not checked:
            return IKSolutions(u, ok, np.where(ok, robot.branch_index(u), -1), None, False)
        return IKSolutions(u, ok, branch, w)

    def arm_angles(self, u: np.ndarray) -> np.ndarray:
        """The redundancy parameter of configurations u (..., 7): joint 7's value [rad]."""
        return np.asarray(u, float)[..., 6].copy()

    def verify(self, n: int = 200, seed: int = 0) -> str:
        """ "" when the FK of n random in-limit configurations are found again at their own q7, else why.

        A configuration counts as found when a solution reaches its pose and equals it to what the FK
        tolerance explains (:func:`~robot_placement.ik.solutions.same_at_parameter`, the row of q7 added to
        the task Jacobian); configurations near a singularity (manipulability below 1e-4 of the samples'
        largest) are left out.
        """
        robot = self.robot
        U = sample_configurations(robot.urdf_lower, robot.urdf_upper, n, seed)
        f = robot.chain.frames(U)
        w = manipulability_of_frames(robot, f)
        regular = w > 1e-4 * w.max()
        u, ok, _ = self.solve_at(f.tip_R, f.tip_p, U[:, 6])
        row = np.zeros((n, 1, 7))
        row[:, 0, 6] = 1.0
        found = (same_at_parameter(robot, f, U, u, row) & ok).any(axis=1)
        missed = regular & ~found
        if missed.any():
            i = int(np.argmax(missed))
            return (
                f"{int(missed.sum())} of {int(regular.sum())} random configurations were not found at their q7 "
                f"(e.g. u = {np.round(np.rad2deg(U[i]), 3).tolist()} deg)"
            )
        return ""


def _test_table(robot):
    """The robot's branch tests as the compiled kernels' table, or None (a kind they do not evaluate)."""
    return branch_test_table(robot.branch_tests)


def panda_geometry_arrays(params: PandaParameters) -> tuple:
    """A Panda-like arm's geometry as the compiled kernels' arguments (``robot_placement.ik.srs_kernel.panda_solve``):
    (Z (7, 3), P (11, 3): the axis points, S, W, p0, e3; R0 (3, 3); sc (9,): five zeros, PANDA, K, rho, phi)."""
    P = np.concatenate([params.P, [params.S, params.W, params.p0, params.e3]])
    sc = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0, params.K, params.rho, params.phi])
    return tuple(np.ascontiguousarray(x, dtype=float) for x in (params.z, P, params.R0, sc))


def make_panda_solver(robot) -> tuple[PandaSolver | None, str]:
    """The verified Panda solver of a robot, or (None, why not)."""
    try:
        params = detect_panda(robot.model, robot.tip_id)
    except ValueError as e:
        return None, f"panda: {e}"
    solver = PandaSolver(robot, params, note="panda closed form (He & Liu 2021), q7 as parameter, verified by FK")
    problem = solver.verify()
    if problem:
        return None, f"panda: detected but FK verification failed: {problem}"
    return solver, ""
