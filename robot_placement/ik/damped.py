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

Two drivers run the same search (:func:`_search`) and the same iteration:

* :func:`solve_ik` / :func:`solve_branches`: one target at a time, on Pinocchio's kinematics and SE(3) log
  (the reference, and the per-base path with warm starts);
* :func:`solve_ik_many` / :func:`solve_branches_many`: many targets at once, each round running the next
  seed of every unfinished search in one call of the compiled LM (:mod:`.lm_kernel`, numba). Its
  arithmetic is the same but for the damped linear solve (Cholesky instead of LU), so its iterates agree
  with the reference's to rounding, not bit for bit: one robot always takes one of the two
  (:class:`robot_placement.ik.DampedSolver`), so that an evaluation never depends on how many bases it
  was called with.

Above 500 lines on purpose: the damped search (seeds, the LM loop, branches, flips) is one solver;
its compiled loop is :mod:`.lm_kernel`.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import RobotPlacementError
from .lm_rules import (
    COST_DONE,
    LAMBDA_DOWN,
    LAMBDA_MAX,
    LAMBDA_MIN,
    LAMBDA_UP,
    MU_FLOOR,
    POSITION_TOL,
    ROTATION_TOL,
    STALL_FLOOR,
    STALL_FRACTION,
)

if TYPE_CHECKING:
    from ..robot.model import RobotModel as Robot  # the model is what the solver reads; Robot adds the seeds

SEEDS_PER_BRANCH = 6
MAX_SEED_POINTS = 2048
MAX_ITERATIONS = 60
DAMPING = 1e-3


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


# -- the scalar iteration (Pinocchio) ---------------------------------------------------------------------------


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
        return r, np.ascontiguousarray(-J[:2]), M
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
    max_iterations: int = MAX_ITERATIONS,
    damping: float = DAMPING,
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
    u = np.array(u0, dtype=float)
    if robot.nv > robot.task_dim:
        u = np.clip(u, robot.urdf_lower, robot.urdf_upper)
    r, J, M = residual(robot, u, target)
    g, H, cost, lam, iterations = J.T @ r, J.T @ J, r @ r, damping, 0
    bounded = robot.nv > robot.task_dim
    lo, hi = robot.urdf_lower, robot.urdf_upper
    eye = np.eye(robot.nv)
    while iterations < max_iterations and cost >= COST_DONE:
        iterations += 1
        step = -np.linalg.solve(H + (lam * (1.0 + cost) + MU_FLOOR) * eye, g)
        u_new = np.clip(u + step, lo, hi) if bounded else u + step
        r_new, J_new, M_new = residual(robot, u_new, target)
        cost_new = r_new @ r_new
        if cost_new < cost:
            # quadratic convergence near a solution never decreases the cost this little
            stalled = cost - cost_new < STALL_FRACTION * cost and cost_new > STALL_FLOOR
            u, M, cost = u_new, M_new, cost_new
            g, H = J_new.T @ r_new, J_new.T @ J_new  # the next iteration's normal equations
            lam = max(lam / LAMBDA_DOWN, LAMBDA_MIN)
            if stalled:  # a non-zero local minimum of |r|: the pose is out of reach from here
                break
        else:
            lam *= LAMBDA_UP
            if lam > LAMBDA_MAX:
                break
    dp, dR = pose_errors(robot, M, target)
    return IKResult(u, dp <= POSITION_TOL and dR <= ROTATION_TOL, dp, dR, iterations)


# -- seeds and the branch search ----------------------------------------------------------------------------------


def seeds(robot: Robot) -> dict[str, np.ndarray]:
    """The robot's multi-start seeds (cached on the robot, see :func:`make_seeds`)."""
    return robot.seeds


def halton_points(d: int, n: int) -> np.ndarray:
    """The first ``n`` points (n, d) of the unscrambled Halton sequence in [0, 1)^d.

    Coordinate j is the van der Corput radical inverse of the index i in the
    j-th prime base b: ``sum_k digit_k(i) b^-(k+1)``, accumulated digit by digit
    in the same order as ``scipy.stats.qmc.Halton(d, scramble=False)`` (so the
    points are equal bit for bit) without importing ``scipy.stats`` (about 1 s).
    """
    bases: list[int] = []
    k = 2
    while len(bases) < d:
        if all(k % p for p in bases):
            bases.append(k)
        k += 1
    out = np.zeros((n, d))
    for j, b in enumerate(bases):
        q = np.arange(n)
        b2r = 1.0 / b
        while q.any():
            # A zero digit adds 0.0, so finished indices stay exactly as they are.
            out[:, j] += (q % b) * b2r
            b2r /= b
            q //= b
    return out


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
    pts = halton_points(robot.nv, MAX_SEED_POINTS + 1)[1:]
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


@dataclass(frozen=True)
class _Outcome:
    """A finished run as the search sees it: last iterate, converged, branch name (None unless converged)."""

    u: np.ndarray
    converged: bool
    branch: str | None


# yields a seed, receives its run's outcome, returns branch -> solution
_Search = Generator[np.ndarray, _Outcome, dict[str, np.ndarray]]


def _search(robot: Robot, warm: dict[str, np.ndarray] | None, wanted: tuple[str, ...] | None) -> _Search:
    """The seed order of :func:`solve_branches` as a generator, driven by the scalar and by the batched solver.

    Each yield is one run's seed; the run's outcome is sent back. Returns branch -> solution.
    """
    wanted = robot.branch_names if wanted is None else wanted
    found: dict[str, np.ndarray] = {}

    def missing() -> bool:
        return any(b not in found for b in wanted)

    def record(res: _Outcome) -> None:
        if res.converged:
            found.setdefault(res.branch, res.u)

    starts = [np.asarray(u0, dtype=float) for name, u0 in (warm or {}).items() if name in wanted]
    names = [name for name in (warm or {}) if name in wanted]
    for name, u0 in zip(names, starts, strict=True):
        res = yield u0
        if res.converged and res.branch == name:
            found[name] = res.u
    if not missing():
        return found
    by_branch = seeds(robot)
    ran = set()
    for b in wanted:
        if b in found:
            continue
        ran.add(b)
        group = by_branch[b]
        for u0 in group:
            res = yield u0
            record(res)
            if b in found:
                break
    for _ in range(2):
        if not missing() or not found:
            break
        todo = [u0 for u in list(found.values()) for u0 in flip_seeds(robot, u)]
        for u0 in todo:
            record((yield u0))
    if missing() and len(wanted) == 1:
        others = [group for b, group in by_branch.items() if b not in ran]
        for group in others:
            for u0 in group:
                record((yield u0))
            if not missing():
                return found
        # the other seeds may have found neighbours of the missing branch
        todo = [u0 for u in list(found.values()) for u0 in flip_seeds(robot, u)]
        for u0 in todo:
            record((yield u0))
    return found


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
    search = _search(robot, warm, wanted)
    try:
        u0 = next(search)
        while True:
            res = solve_ik(robot, target, u0)
            u0 = search.send(_Outcome(res.u, res.converged, robot.branch_of(res.u) if res.converged else None))
    except StopIteration as stop:
        return stop.value


# -- many runs at once: the compiled LM (ik/lm_kernel.py) -----------------------------------------------------------


def _kernel():
    """The compiled LM module (numba, a dependency; imported on first use, not with the package)."""
    try:
        from . import lm_kernel
    except ImportError as e:  # pragma: no cover - a dependency of the package
        raise RobotPlacementError(
            f"the damped IK of many targets needs numba ({e}); install it with: pip install numba"
        ) from None
    from ..jit import Noting

    return Noting(lm_kernel, "the damped IK's kernels")


def _chain_arrays(robot: Robot) -> tuple:
    """The robot's serial chain as the compiled LM's arguments (placements, axes, tip frame)."""
    c = robot.chain
    axes = np.ascontiguousarray(c.axes, dtype=float)
    aligned = np.full(len(axes), -1, dtype=np.int64)
    for j, a in enumerate(axes):
        hit = np.nonzero(np.abs(a) == 1.0)[0]
        if len(hit) == 1 and np.count_nonzero(a) == 1:
            aligned[j] = hit[0]
    return (
        np.ascontiguousarray(c.place_R, dtype=float),
        np.ascontiguousarray(c.place_p, dtype=float),
        axes,
        aligned,
        np.ascontiguousarray(c.revolute, dtype=np.bool_),
        int(c.tip_joint),
        np.ascontiguousarray(c.tip_R, dtype=float),
        np.ascontiguousarray(c.tip_p, dtype=float),
    )


@dataclass(frozen=True)
class IKRuns:
    """Many LM runs (:func:`solve_ik_many`), arrays in the order of the pairs.

    Attributes:
        u: last accepted iterates [rad], shape (n, nv).
        converged: both errors below 1e-9 m / 1e-9 rad, shape (n,).
        position_error: [m], shape (n,); rotation_error: [rad], shape (n,) (0 for planar tasks).
        iterations: LM iterations of each run, shape (n,).
    """

    u: np.ndarray
    converged: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    iterations: np.ndarray


def solve_ik_many(
    robot: Robot,
    R: np.ndarray,
    p: np.ndarray,
    U0: np.ndarray,
    *,
    max_iterations: int = MAX_ITERATIONS,
    damping: float = DAMPING,
) -> IKRuns:
    """:func:`solve_ik` of many (target, seed) pairs at once, compiled (:mod:`.lm_kernel`).

    The same iteration and rules as :func:`solve_ik`; its damped system is solved by an L D L^T factorization
    instead of LAPACK's LU, so iterates agree with it to rounding (the tests compare them run by run).

    Args:
        R: target rotations in the base frame, shape (n, 3, 3); p: target positions [m], shape (n, 3).
        U0: seeds [rad], shape (n, nv).
    """
    R = np.ascontiguousarray(R, dtype=float).reshape(-1, 3, 3)
    p = np.ascontiguousarray(p, dtype=float).reshape(-1, 3)
    U0 = np.ascontiguousarray(U0, dtype=float).reshape(len(p), robot.nv)
    out = _kernel().lm_runs(
        *_chain_arrays(robot),
        np.ascontiguousarray(robot.urdf_lower, dtype=float),
        np.ascontiguousarray(robot.urdf_upper, dtype=float),
        robot.nv > robot.task_dim,
        robot.task_space == "planar",
        R,
        p,
        U0,
        int(max_iterations),
        float(damping),
    )
    return IKRuns(*out)


def residual_many(robot: Robot, U: np.ndarray, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The compiled LM's residual r (n, m) and dr/du (n, m, nv), as :func:`residual` computes them with Pinocchio.

    Args:
        U: URDF joint values [rad], shape (n, nv); R (n, 3, 3), p (n, 3) [m]: targets in the base frame.
    """
    return _kernel().residuals(
        *_chain_arrays(robot),
        robot.task_space == "planar",
        np.ascontiguousarray(R, dtype=float).reshape(-1, 3, 3),
        np.ascontiguousarray(p, dtype=float).reshape(-1, 3),
        np.ascontiguousarray(U, dtype=float).reshape(-1, robot.nv),
    )


def solve_branches_many(
    robot: Robot,
    R: np.ndarray,
    p: np.ndarray,
    warm: Sequence[dict[str, np.ndarray] | None] | None = None,
    wanted: tuple[str, ...] | None = None,
) -> list[dict[str, np.ndarray]]:
    """:func:`solve_branches` of many targets at once, its runs compiled.

    Every target runs its own search (:func:`_search`, the seed order of :func:`solve_branches`); each round
    takes the next seed of every search that is not over and runs them all in one :func:`solve_ik_many` call.
    A target's runs do not depend on the other targets of the call.

    Args:
        R: target rotations in the base frame, shape (n, 3, 3); p: positions [m], shape (n, 3).
        warm: per target, previous solutions by branch (warm starts), or None.
        wanted: branches needed; None means all.

    Returns:
        per target, branch name -> URDF joint values [rad] (nv,).
    """
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    n = len(p)
    names = robot.branch_names
    results: list[dict[str, np.ndarray] | None] = [None] * n
    searches = [_search(robot, None if warm is None else warm[i], wanted) for i in range(n)]
    heads: dict[int, np.ndarray] = {}

    def advance(i: int, res: _Outcome | None) -> None:
        try:
            heads[i] = next(searches[i]) if res is None else searches[i].send(res)
        except StopIteration as stop:
            results[i] = stop.value

    for i in range(n):
        advance(i, None)
    while heads:
        idx = np.fromiter(heads, dtype=np.int64, count=len(heads))
        runs = solve_ik_many(robot, R[idx], p[idx], np.array([heads[i] for i in idx.tolist()]))
        conv = np.nonzero(runs.converged)[0]
        label = np.full(len(idx), -1)
        if len(conv):
            label[conv] = robot.branch_index(runs.u[conv])
        heads = {}
        for k, i in enumerate(idx.tolist()):
            ok = bool(runs.converged[k])
            advance(i, _Outcome(runs.u[k], ok, names[label[k]] if ok else None))
    return results
