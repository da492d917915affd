"""Inverse kinematics: damped least squares (Levenberg-Marquardt) with branch selection.

The solver works on URDF joint values ``u`` [rad] and the tip pose expressed
in the robot's base frame (eq. 4-5 give it from the world poses). It is
unconstrained in joint space; joint limits are applied afterwards by choosing,
among the 2-pi-equivalent representations of a solution, one inside the URDF
and controller limits (:meth:`Robot.wrap_candidates`). A solution that does
not reach the pose within 1e-9 m and 1e-9 rad is never returned as one.

Branches are the discrete IK families (:meth:`Robot.branch_of`). For each
pose the solver keeps one solution per branch; a warm start from the previous
solution of the same branch is tried first (the descent moves the base a
little per step), and a deterministic multi-start from quasi-random seeds is
the fallback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.stats import qmc

from ..robots import Robot

POSITION_TOL = 1e-9  # [m]
ROTATION_TOL = 1e-9  # [rad]
SEEDS_PER_BRANCH = 6
MAX_SEED_POINTS = 2048


@dataclass(frozen=True)
class IKResult:
    """Outcome of one damped IK run.

    Attributes:
        u: URDF joint values [rad], shape (nv,) (the last iterate if not converged).
        converged: True when both errors are below 1e-9 m / 1e-9 rad.
        position_error: tip position error [m].
        rotation_error: tip rotation error [rad] (0 for planar tasks).
        iterations: LM iterations used.
    """

    u: np.ndarray
    converged: bool
    position_error: float
    rotation_error: float
    iterations: int


def residual(robot: Robot, u: np.ndarray, target: pin.SE3) -> tuple[np.ndarray, np.ndarray, pin.SE3]:
    """Task residual r(u) and its Jacobian dr/du.

    Pose tasks: ``r = log6(M(u)^-1 T*)`` in the tip frame, with
    ``dr/du = -Jlog6(T*^-1 M(u)) J_local(u)``. Planar tasks:
    ``r = (p* - p(u))_xy`` with ``dr/du = -J_xy(u)`` (base-aligned Jacobian).

    Args:
        u: URDF joint values [rad], shape (nv,).
        target: tip pose in the base frame [m].

    Returns:
        r shape (m,), dr/du shape (m, nv), tip pose M(u).
    """
    model, data = robot.model, robot.data
    # computeFrameJacobian (pinocchio 4.1) refreshes neither oMi nor oMf of
    # `data`; computeJointJacobians runs the forward kinematics it needs.
    pin.computeJointJacobians(model, data, u)
    M = pin.updateFramePlacement(model, data, robot.tip_id).copy()  # data is reused by the next call
    if robot.task_space == "planar":
        J = pin.getFrameJacobian(model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)
        r = (target.translation - M.translation)[:2]
        return r, -J[:2], M
    J = pin.getFrameJacobian(model, data, robot.tip_id, pin.LOCAL)
    err = M.actInv(target)
    r = pin.log6(err).vector
    return r, -pin.Jlog6(err.inverse()) @ J, M


def pose_errors(robot: Robot, M: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    """Position [m] and rotation [rad] error between reached M and target."""
    if robot.task_space == "planar":
        return float(np.linalg.norm((target.translation - M.translation)[:2])), 0.0
    dp = float(np.linalg.norm(target.translation - M.translation))
    dR = float(np.linalg.norm(pin.log3(M.rotation.T @ target.rotation)))
    return dp, dR


def solve_ik(
    robot: Robot,
    target: pin.SE3,
    u0: np.ndarray,
    *,
    max_iterations: int = 60,
    damping: float = 1e-3,
) -> IKResult:
    """Levenberg-Marquardt IK from u0.

    Minimizes ``|r(u)|^2`` with steps ``du = -(J^T J + lambda I)^-1 J^T r``
    (projected onto the URDF limits for redundant arms);
    lambda shrinks after an accepted step and grows after a rejected one,
    which gives Gauss-Newton's quadratic convergence near a solution and
    gradient-descent robustness far from it.

    Args:
        target: tip pose in the base frame [m, rad].
        u0: start [rad], shape (nv,).
        max_iterations: LM iteration cap.
        damping: initial lambda (the step uses lambda (1 + |r|^2)).
    """
    # A redundant arm has a continuum of solutions: keep its iterates inside the
    # URDF limits so that one inside them is found. A non-redundant arm has
    # isolated solutions, which are solved unconstrained and checked afterwards,
    # so that "reachable only outside the limits" can be told apart.
    bounded = robot.nv > robot.task_dim
    lo, hi = robot.urdf_lower, robot.urdf_upper
    u = np.array(u0, dtype=float)
    if bounded:
        u = np.clip(u, lo, hi)
    r, J, M = residual(robot, u, target)
    cost = r @ r
    lam = damping
    eye = np.eye(robot.nv)
    iterations = 0
    while iterations < max_iterations and cost >= 1e-26:
        iterations += 1
        g = J.T @ r
        H = J.T @ J
        step = -np.linalg.solve(H + (lam * (1.0 + cost) + 1e-14) * eye, g)
        u_new = np.clip(u + step, lo, hi) if bounded else u + step
        r_new, J_new, M_new = residual(robot, u_new, target)
        cost_new = r_new @ r_new
        if cost_new < cost:
            # quadratic convergence near a solution never decreases the cost this little
            stalled = cost - cost_new < 1e-3 * cost and cost_new > 1e-18
            u, r, J, M, cost = u_new, r_new, J_new, M_new, cost_new
            lam = max(lam / 5.0, 1e-12)
            if stalled:  # a non-zero local minimum of |r|: the pose is out of reach from here
                break
        else:
            lam *= 8.0
            if lam > 1e8:
                break
    dp, dR = pose_errors(robot, M, target)
    return IKResult(u, dp <= POSITION_TOL and dR <= ROTATION_TOL, dp, dR, iterations)


def seeds(robot: Robot) -> dict[str, np.ndarray]:
    """The robot's multi-start seeds (cached on the robot, see :func:`make_seeds`)."""
    return robot.seeds


def make_seeds(robot: Robot) -> dict[str, np.ndarray]:
    """Deterministic multi-start seeds [rad] by branch: ``SEEDS_PER_BRANCH`` Halton points each.

    Halton points over the joint ranges (revolute joints clipped to [-pi, pi])
    are sorted into the branches they belong to, so that a branch is searched
    from configurations of its own family first. The zero pose leads its branch.
    The arrays are read-only: they are shared by every search.
    """
    lo = robot.urdf_lower.copy()
    hi = robot.urdf_upper.copy()
    lo[robot.revolute] = np.maximum(lo[robot.revolute], -np.pi)
    hi[robot.revolute] = np.minimum(hi[robot.revolute], np.pi)
    pts = qmc.Halton(d=robot.nv, scramble=False).random(MAX_SEED_POINTS + 1)[1:]
    candidates = np.vstack([np.clip(np.zeros(robot.nv), lo, hi), lo + pts * (hi - lo)])
    by_branch: dict[str, list[np.ndarray]] = {b: [] for b in robot.branch_names}
    for u, b in zip(candidates, robot.branch_index(candidates), strict=True):
        group = by_branch[robot.branch_names[b]]
        if len(group) < SEEDS_PER_BRANCH:
            group.append(u)
        if all(len(g) == SEEDS_PER_BRANCH for g in by_branch.values()):
            break
    out = {b: np.array(g).reshape(-1, robot.nv) for b, g in by_branch.items()}
    for a in out.values():
        a.flags.writeable = False
    return out


def flip_seeds(robot: Robot, u: np.ndarray) -> list[np.ndarray]:
    """Seeds for the other branches next to a solution u: each branch test flipped once.

    A wrist flip (``joint_sign`` on joint j between two others) is exact for a
    spherical wrist: ``u_{j-1} + pi, -u_j, u_{j+1} + pi``. An elbow flip mirrors
    the elbow (``-u_b``, the shoulder turned by ``u_b``), a shoulder flip turns
    the first joint by pi and mirrors the next two; those are starting points
    for the solver, not solutions.
    """
    out = []
    n = robot.nv
    for t in robot.branch_tests:
        v = u.copy()
        if t.type == "joint_sign":
            j = t.joints[0] - 1
            v[j] = -v[j]
            if 0 < j < n - 1:
                v[j - 1] += np.pi
                v[j + 1] += np.pi
            elif j > 0:
                v[j - 1] += u[j]
        elif t.type == "elbow":
            a, b = t.joints[0] - 1, t.joints[1] - 1
            v[b] = -v[b]
            v[a] += u[b]
        else:  # shoulder
            a, b = t.joints[0] - 1, t.joints[1] - 1
            v[a] += np.pi
            v[b] = -v[b]
            if b + 1 < n:
                v[b + 1] = -v[b + 1]
        out.append(v)
    return out


def solve_branches(
    robot: Robot,
    target: pin.SE3,
    warm: dict[str, np.ndarray] | None = None,
    wanted: tuple[str, ...] | None = None,
) -> dict[str, np.ndarray]:
    """One converged (unconstrained) IK solution per branch for one pose.

    Order of search, each step only while a wanted branch is missing: warm
    starts (the previous solution of each wanted branch), the seeds of the
    missing branches, two rounds of :func:`flip_seeds` from every solution
    found; then, when one branch is wanted, the seeds of every other branch and
    a last round of flips (a search of every branch has run all seeds by then). From FK of 1000 random
    in-limit configurations, a cold search of all branches missed the
    configuration's own branch once (S-800) and twice (UR5, whose
    example-robot-data model is not exactly a UR and has up to 16 solutions).

    Args:
        target: tip pose in the base frame.
        warm: previous solutions by branch, tried first as warm starts.
        wanted: branches needed; None means all branches.

    Returns:
        branch name -> URDF joint values [rad], shape (nv,); branches with no
        solution (out of reach on that branch) are absent.
    """
    wanted = robot.branch_names if wanted is None else wanted
    found: dict[str, np.ndarray] = {}

    def missing() -> bool:
        return any(b not in found for b in wanted)

    def run(u0) -> None:
        res = solve_ik(robot, target, u0)
        if res.converged:
            found.setdefault(robot.branch_of(res.u), res.u)

    for name, u0 in (warm or {}).items():
        if name not in wanted:
            continue
        res = solve_ik(robot, target, u0)
        if res.converged and robot.branch_of(res.u) == name:
            found[name] = res.u
    if not missing():
        return found
    by_branch = seeds(robot)
    ran = set()
    for b in wanted:
        if b in found:
            continue
        ran.add(b)
        for u0 in by_branch[b]:
            run(u0)
            if b in found:
                break
    for _ in range(2):
        if not missing() or not found:
            break
        for u in list(found.values()):
            for u0 in flip_seeds(robot, u):
                run(u0)
    if missing() and len(wanted) == 1:
        for b, group in by_branch.items():
            if b in ran:
                continue
            for u0 in group:
                run(u0)
            if not missing():
                return found
        for u in list(found.values()):  # the other seeds may have found neighbours of the missing branch
            for u0 in flip_seeds(robot, u):
                run(u0)
    return found
