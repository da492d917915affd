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

* :func:`solve_ik` / :func:`solve_branches`: one target at a time, Pinocchio's kinematics and SE(3) log;
* :func:`solve_ik_many` / :func:`solve_branches_many`: many targets at once. Each LM run is a slot of a
  :class:`_Pool`, advanced one iteration per step for all slots in numpy; a target whose run ends
  without the branch it needs takes its next seed into a free slot (and the next ``SPECULATION`` seeds
  of its search run ahead, more when few searches are left), a target whose search is over leaves the pool.

The batched arithmetic is the scalar one, operation for operation: forward kinematics and frame Jacobian
as Pinocchio's ``computeJointJacobians`` / ``getFrameJacobian``, ``log6`` and ``Jlog6`` as
``pinocchio/src/spatial/log.hxx`` (Eigen's summation orders, the C library's ``sin``, ``cos``, ``acos``),
and the loop's numpy calls (``-Jlog6 @ J``, ``J.T @ J``, ``J.T @ r``, ``np.linalg.solve``) stacked, which
is the same BLAS / LAPACK call per target. A target's iterates are therefore bitwise those of
:func:`solve_ik` whatever else is in the batch, and the batched driver can hand its last few runs (or a
call with a few targets) to the scalar loop. Bitwise matters: the redundant arm's solution is one point of
a continuum, and a rounding-level change of the linear solve alone moves converged panda solutions by up
to 2e-10 rad.
"""

from __future__ import annotations

import math
from collections.abc import Generator, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.stats import qmc

from ..robots import Robot

POSITION_TOL = 1e-9  # [m]
ROTATION_TOL = 1e-9  # [rad]
SEEDS_PER_BRANCH = 6
MAX_SEED_POINTS = 2048
MAX_ITERATIONS = 60
DAMPING = 1e-3
# batched driver: runs of one target's search in flight at once (the next seeds of its order run ahead;
# a result is used only when the search reaches it, so this changes the work, never the outcome)
SPECULATION = 2
# below this many runs in flight one numpy step costs more than the scalar loop on each of them
SCALAR_BELOW = 16
# when few searches are left, each runs up to this many of its next seeds at once so that a step still
# carries about POOL_FILL runs (a numpy step has a fixed cost of a few hundred runs)
MAX_SPECULATION = 8
POOL_FILL = 256

_EPS = float(np.finfo(float).eps)
_PREC2 = _EPS ** (1.0 / 3.0)  # Pinocchio's TaylorSeriesExpansion<double>::precision<2>()
_PREC3 = _EPS ** (1.0 / 4.0)  # precision<3>()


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


@dataclass
class _RunState:
    """An LM run between two iterations: what :func:`_iterate` needs to go on with it."""

    u: np.ndarray  # accepted iterate [rad], (nv,)
    g: np.ndarray  # J^T r at u, (nv,)
    H: np.ndarray  # J^T J at u, (nv, nv)
    M: pin.SE3  # tip pose at u
    cost: float  # |r|^2 at u
    lam: float  # damping lambda
    iterations: int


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
    return _iterate(robot, target, _RunState(u, J.T @ r, J.T @ J, M, r @ r, damping, 0), max_iterations)


def _iterate(robot: Robot, target: pin.SE3, s: _RunState, max_iterations: int) -> IKResult:
    """The LM loop of :func:`solve_ik` from state s (a fresh start, or a run handed over by the batched driver)."""
    bounded = robot.nv > robot.task_dim
    lo, hi = robot.urdf_lower, robot.urdf_upper
    u, g, H, M, cost, lam, iterations = s.u, s.g, s.H, s.M, s.cost, s.lam, s.iterations
    eye = np.eye(robot.nv)
    while iterations < max_iterations and cost >= 1e-26:
        iterations += 1
        step = -np.linalg.solve(H + (lam * (1.0 + cost) + 1e-14) * eye, g)
        u_new = np.clip(u + step, lo, hi) if bounded else u + step
        r_new, J_new, M_new = residual(robot, u_new, target)
        cost_new = r_new @ r_new
        if cost_new < cost:
            # quadratic convergence near a solution never decreases the cost this little
            stalled = cost - cost_new < 1e-3 * cost and cost_new > 1e-18
            u, M, cost = u_new, M_new, cost_new
            g, H = J_new.T @ r_new, J_new.T @ J_new  # the next iteration's normal equations
            lam = max(lam / 5.0, 1e-12)
            if stalled:  # a non-zero local minimum of |r|: the pose is out of reach from here
                break
        else:
            lam *= 8.0
            if lam > 1e8:
                break
    dp, dR = pose_errors(robot, M, target)
    return IKResult(u, dp <= POSITION_TOL and dR <= ROTATION_TOL, dp, dR, iterations)


# -- seeds and the branch search ----------------------------------------------------------------------------------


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


@dataclass(frozen=True)
class _Outcome:
    """A finished run as the search sees it: last iterate, converged, branch name (None unless converged)."""

    u: np.ndarray
    converged: bool
    branch: str | None


# yields (seed, the seeds it will ask for next if nothing new is found), receives the seed's outcome
_Search = Generator[tuple[np.ndarray, tuple[np.ndarray, ...]], _Outcome, dict[str, np.ndarray]]


def _search(robot: Robot, warm: dict[str, np.ndarray] | None, wanted: tuple[str, ...] | None) -> _Search:
    """The seed order of :func:`solve_branches` as a generator, driven by the scalar and by the batched solver.

    Each yield is one run: its seed and the seeds the search will run next unless that run (or one before
    them) finds a missing branch (what the batched driver may start ahead). Returns branch -> solution.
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
    for i, (name, u0) in enumerate(zip(names, starts, strict=True)):
        res = yield u0, tuple(starts[i + 1 :])
        if res.converged and res.branch == name:
            found[name] = res.u
    if not missing():
        return found
    by_branch = seeds(robot)
    ran = set()
    for bi, b in enumerate(wanted):
        if b in found:
            continue
        ran.add(b)
        group = by_branch[b]
        later = tuple(u for c in wanted[bi + 1 :] if c not in found for u in by_branch[c])
        for i, u0 in enumerate(group):
            res = yield u0, tuple(group[i + 1 :]) + later
            record(res)
            if b in found:
                break
    for _ in range(2):
        if not missing() or not found:
            break
        todo = [u0 for u in list(found.values()) for u0 in flip_seeds(robot, u)]
        for i, u0 in enumerate(todo):
            record((yield u0, tuple(todo[i + 1 :])))
    if missing() and len(wanted) == 1:
        others = [group for b, group in by_branch.items() if b not in ran]
        for gi, group in enumerate(others):
            later = tuple(u for g in others[gi + 1 :] for u in g)
            for i, u0 in enumerate(group):
                record((yield u0, tuple(group[i + 1 :]) + later))
            if not missing():
                return found
        # the other seeds may have found neighbours of the missing branch
        todo = [u0 for u in list(found.values()) for u0 in flip_seeds(robot, u)]
        for i, u0 in enumerate(todo):
            record((yield u0, tuple(todo[i + 1 :])))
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
        u0, _ = next(search)
        while True:
            res = solve_ik(robot, target, u0)
            u0, _ = search.send(_Outcome(res.u, res.converged, robot.branch_of(res.u) if res.converged else None))
    except StopIteration as stop:
        return stop.value


# -- batched SE(3) log and Pinocchio-order products (component axes first, batch axes last) ------------------------
#
# A 3x3 matrix is an array (3, 3, ...), a vector (3, ...). Eigen (SSE2, no FMA, as the pip wheels are built)
# sums the rows 0, 1 of a fixed-size product R v or A B as ((t0 + t1) + t2) (one packet of two rows) and row 2 as
# t0 + (t1 + t2) (its unrolled reduction); products with a transposed left operand, dot products and squared
# norms left to right, a trace as d0 + (d1 + d2). Following these orders makes every result below bitwise
# Pinocchio's (tested on rotations near 0 and pi).


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B`` for 3x3 matrices (3, 3, ...) in Eigen's order."""
    t = [A[:, k, None] * B[None, k] for k in range(3)]
    return _sum3(t, np.empty(np.broadcast_shapes(*(x.shape for x in t))))


def _mv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A v`` for a 3x3 matrix (3, 3, ...) and a vector (3, ...) in Eigen's order."""
    t = [A[:, k] * v[k] for k in range(3)]
    return _sum3(t, np.empty(np.broadcast_shapes(*(x.shape for x in t))))


def _mtm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^T B`` for 3x3 matrices (3, 3, ...), sums left to right."""
    out = A[0, :, None] * B[0, None]
    out += A[1, :, None] * B[1, None]
    out += A[2, :, None] * B[2, None]
    return out


def _mtv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A^T v`` for a 3x3 matrix (3, 3, ...) and vectors (3, ...), sums left to right."""
    out = A[0] * v[0]
    out += A[1] * v[1]
    out += A[2] * v[2]
    return out


def _fmul(a, b):
    """``a * b`` for floats and arrays, with exact 0 and +-1 factors folded (x * 1 = x, x * 0 = 0 up to its sign)."""
    if isinstance(a, float):
        a, b = b, a
    if isinstance(b, float):
        if b == 0.0:
            return 0.0
        if isinstance(a, float):
            return a * b
        return a if b == 1.0 else -a if b == -1.0 else a * b
    return a * b


def _fadd(a, b):
    """``a + b`` for floats and arrays, adding an exact zero folded."""
    if isinstance(a, float) and a == 0.0:
        return b
    if isinstance(b, float) and b == 0.0:
        return a
    return a + b


def _fsub(a, b):
    """``a - b`` for floats and arrays, an exact zero folded."""
    if isinstance(b, float) and b == 0.0:
        return a
    if isinstance(a, float) and a == 0.0:
        return -b
    return a - b


def _sum3(terms: list, out: np.ndarray) -> np.ndarray:
    """Eigen's order for one column of a 3x3 product, ``terms[l]`` = ``A[:, l] * B[l, k]`` (3, n) or None (zero).

    Rows 0, 1: ((t0 + t1) + t2), row 2: t0 + (t1 + t2); with a zero term a sum of two is exact in any order.
    """
    t = [x for x in terms if x is not None]
    if not t:
        out[...] = 0.0
    elif len(t) == 1:
        out[...] = t[0]
    elif len(t) == 2:
        np.add(t[0], t[1], out=out)
    else:
        np.add(t[0][:2], t[1][:2], out=out[:2])
        out[:2] += t[2][:2]
        np.add(t[1][2], t[2][2], out=out[2])
        out[2] += t[0][2]
    return out


def _mv_const(A: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """``A v`` in Eigen's order for a constant vector v (3,), its zero entries folded; None when v = 0."""
    terms = [None if x == 0.0 else A[:, k] if x == 1.0 else A[:, k] * x for k, x in enumerate(v.tolist())]
    if all(t is None for t in terms):
        return None
    return _sum3(terms, np.empty(A.shape[:1] + A.shape[2:]))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for vectors (3, ...)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _sqnorm(v: np.ndarray) -> np.ndarray:
    """``|v|^2`` for vectors (3, ...), summed left to right."""
    return (v[0] * v[0] + v[1] * v[1]) + v[2] * v[2]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a . b`` for vectors (3, ...), summed left to right."""
    return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]


def _unskew(R: np.ndarray) -> np.ndarray:
    """The axial vector of ``(R - R^T) / 2``, (3, ...)."""
    return np.stack([0.5 * (R[2, 1] - R[1, 2]), 0.5 * (R[0, 2] - R[2, 0]), 0.5 * (R[1, 0] - R[0, 1])])


def _glibc_acos(x: np.ndarray) -> np.ndarray:
    """``acos`` of a 1-D array with the C library's (correctly rounded) acos, as Pinocchio calls it.

    numpy's SIMD arccos differs from it in the last bit for about 1 argument in 10.
    """
    return np.fromiter(map(math.acos, x.tolist()), dtype=float, count=len(x))


def _log3(R: np.ndarray, known: tuple[np.ndarray, np.ndarray] | None = None):
    """Rotation angle theta [rad] (n,) and ``log3(R)`` (3, n) of rotations (3, 3, n), as Pinocchio's ``log3``.

    ``R`` is re-orthonormalized (columns 0, 1 normalized, 2 and 0 rebuilt by cross products); then
    ``theta = acos((tr R - 1) / 2)`` with the expansions ``sqrt(2 (1 - cos))`` near 0 and
    ``pi - sqrt(2 (1 - cos))`` near pi, and ``w = theta / sin(theta) * unskew(R)`` (a series near 0).
    Within ``cos theta < -1 + eps^(1/3)`` (about 3.5e-3 rad from pi) the axis comes from the largest
    diagonal entry instead, and ``theta = 2 atan2(|axis|, w)``.

    Args:
        known: the ``acos`` memo of other rotations (see Returns): rows with the same cosine reuse its
            angle instead of calling acos again (a third of the cost).

    Returns:
        theta (n,), w (3, n), and the memo ``(cos, acos(cos))`` (n,) (cos NaN where acos was not used).
    """
    c0 = R[:, 0] / np.sqrt(_sqnorm(R[:, 0]))
    c1 = R[:, 1] / np.sqrt(_sqnorm(R[:, 1]))
    c2 = _cross(c0, c1)
    c0 = _cross(c1, c2)
    Rn = np.stack([c0, c1, c2], axis=1)
    tr = Rn[0, 0] + (Rn[1, 1] + Rn[2, 2])
    cos = (tr - 1.0) / 2.0
    theta = np.sqrt(2.0 * (1.0 - cos) + _EPS * _EPS)  # the expansion near 0
    big = tr <= 3.0 - _PREC2
    mid = big & (tr >= -1.0 + _PREC2)
    near_pi = big & ~mid
    todo = mid
    if known is not None:
        same = mid & (cos == known[0])  # acos is a function of its argument: the same bits
        theta[same] = known[1][same]
        todo = mid & ~same
    if todo.any():
        theta[todo] = _glibc_acos(cos[todo])
    theta[near_pi] = np.pi - theta[near_pi]
    memo = (np.where(mid, cos, np.nan), theta.copy())
    a = _unskew(Rn)
    a2 = _sqnorm(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(theta >= _PREC2, theta / np.sin(theta), 1.0 + a2 / 6.0 + a2 * a2 * 3.0 / 40.0)
    w = t * a
    singular = ~(cos >= -1.0 + _PREC2)
    if singular.any():
        i = np.nonzero(singular)[0]
        theta[i], w[:, i] = _log3_near_pi(Rn[:, :, i], tr[i])
    return theta, w, memo


def _log3_near_pi(R: np.ndarray, tr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's ``log3`` within 3.5e-3 rad of pi: the axis from the largest of ``2 R_ii - tr R + 1``."""
    val = 2.0 * np.stack([R[0, 0], R[1, 1], R[2, 2]]) - tr + 1.0
    thetas, axes = [], []
    for i0 in range(3):
        i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
        s = np.sqrt(val[i0] + _EPS + _EPS * _EPS) * np.where(R[i2, i1] >= R[i1, i2], 1.0, -1.0)
        inv = 1.0 / (2.0 * s)
        axis = np.empty((3, len(tr)))
        axis[i0] = s / 2.0
        axis[i1] = inv * (R[i1, i0] + R[i0, i1])
        axis[i2] = inv * (R[i2, i0] + R[i0, i2])
        w = inv * (R[i2, i1] - R[i1, i2])
        norm = np.sqrt(_sqnorm(axis))
        thetas.append(2.0 * np.arctan2(norm, w))
        axes.append(axis / norm)
    pick0, pick1 = val[0] >= val[1], np.where(val[0] >= val[1], val[0] >= val[2], val[1] >= val[2])
    k = np.where(pick0, np.where(pick1, 0, 2), np.where(pick1, 1, 2))
    theta = np.choose(k, thetas)
    axis = np.choose(k, axes)
    return theta, theta * axis


def _log6_soa(R: np.ndarray, p: np.ndarray, theta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``log6`` (6, n) = (v, w) of poses (R (3, 3, n), p (3, n)) whose ``log3`` is (theta, w).

    ``v = alpha p - w x p / 2 + beta (w . p) w`` with ``alpha = theta sin(theta) / (2 (1 - cos theta))`` and
    ``beta = 1 / theta^2 - sin(theta) / (2 theta (1 - cos theta))`` (series when ``tr R >= 3 - eps^(1/3)``).
    """
    t2 = _sqnorm(_unskew(R))
    small = R[0, 0] + (R[1, 1] + R[2, 2]) >= 3.0 - _PREC2
    st, ct = np.sin(theta), np.cos(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = np.where(small, 1.0 - t2 / 12.0 - t2 * t2 / 720.0, theta * st / (2.0 * (1.0 - ct)))
        beta = np.where(small, 1.0 / 12.0 + t2 / 720.0, 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct)))
    v = (alpha * p - 0.5 * _cross(w, p)) + (beta * _dot(w, p)) * w
    return np.concatenate([v, w])


def _add_skew(v: np.ndarray, M: np.ndarray) -> None:
    """``M += [v]x`` in place, as Pinocchio's ``addSkew``."""
    M[0, 1] -= v[2]
    M[0, 2] += v[1]
    M[1, 0] += v[2]
    M[1, 2] -= v[0]
    M[2, 0] -= v[1]
    M[2, 1] += v[0]


def _jlog6_soa(p: np.ndarray, theta: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Blocks A, B (3, 3, n) of ``Jlog6 = [[A, B], [0, A]]`` at poses with translation p and ``log3`` (theta, w).

    ``A = Jlog3 = alpha w w^T + d I + [w]x / 2`` with ``alpha = 1 / theta^2 - sin / (2 theta (1 - cos))``,
    ``d = theta sin / (2 (1 - cos))``; ``B = C A`` with
    ``C = (beta' (w . p) w - (theta^2 beta' + 2 beta) p) w^T + beta w p^T + (w . p) beta I + [p]x / 2``,
    ``beta = 1 / theta^2 - sin / (2 theta (1 - cos))``, ``beta' = -2 / theta^4 + (1 + sin / theta) /
    (2 theta^2 (1 - cos))`` (series below ``theta = eps^(1/4)``).
    """
    st, ct = np.sin(theta), np.cos(theta)
    small = theta < _PREC3
    with np.errstate(divide="ignore", invalid="ignore"):
        st_1mct = st / (1.0 - ct)
        alpha = np.where(small, 1.0 / 12.0 + theta * theta / 720.0, 1.0 / (theta * theta) - st_1mct / (2.0 * theta))
        diag = np.where(small, 0.5 * (2.0 - theta * theta / 6.0), 0.5 * (theta * st_1mct))
        t2 = theta * theta
        tinv = 1.0 / theta
        t2inv = tinv * tinv
        inv_2_2ct = 1.0 / (2.0 * (1.0 - ct))
        beta = np.where(small, 1.0 / 12.0 + t2 / 720.0, t2inv - st * tinv * inv_2_2ct)
        beta_dot = np.where(small, 1.0 / 360.0, -2.0 * t2inv * t2inv + (1.0 + st * tinv) * t2inv * inv_2_2ct)
    A = (alpha * w)[:, None] * w[None, :]
    for k in range(3):
        A[k, k] += diag
    _add_skew(0.5 * w, A)
    wp = _dot(w, p)
    v3 = (beta_dot * wp) * w - (t2 * beta_dot + 2.0 * beta) * p
    C = v3[:, None] * w[None, :]
    C += (beta * w)[:, None] * p[None, :]
    for k in range(3):
        C[k, k] += wp * beta
    _add_skew(0.5 * p, C)
    return A, _mm(C, A)


def _as_soa(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    lead = p.shape[:-1]
    n = int(np.prod(lead, dtype=int))
    return np.moveaxis(R.reshape(n, 3, 3), 0, -1), np.ascontiguousarray(p.reshape(n, 3).T), lead


def log6_batch(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Pinocchio's ``log6`` of many poses: ``pin.log6(pin.SE3(R, p)).vector``, bitwise.

    Args:
        R: rotations, shape (..., 3, 3).
        p: translations [m], shape (..., 3).

    Returns:
        (v [m], w [rad]) = (linear, angular) twists, shape (..., 6).
    """
    Rs, ps, lead = _as_soa(R, p)
    theta, w, _ = _log3(Rs)
    return _log6_soa(Rs, ps, theta, w).T.reshape(*lead, 6)


def jlog6_batch(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Pinocchio's ``Jlog6`` of many poses: ``pin.Jlog6(pin.SE3(R, p))``, bitwise.

    Args:
        R: rotations, shape (..., 3, 3).
        p: translations [m], shape (..., 3).

    Returns:
        d log6(M exp(xi)) / d xi at xi = 0, shape (..., 6, 6).
    """
    Rs, ps, lead = _as_soa(R, p)
    theta, w, _ = _log3(Rs)
    A, B = _jlog6_soa(ps, theta, w)
    out = np.zeros((len(theta), 6, 6))
    At, Bt = np.moveaxis(A, -1, 0), np.moveaxis(B, -1, 0)
    out[:, :3, :3] = At
    out[:, 3:, 3:] = At
    out[:, :3, 3:] = Bt
    return out.reshape(*lead, 6, 6)


# -- batched kinematics and residual -------------------------------------------------------------------------------


class _Kinematics:
    """The chain of a robot for many configurations at once, in Pinocchio's operation order (cached state).

    Joint placement ``P_j``, joint motion ``exp(a_j u_j)``: ``oMj = oMj-1 (P_j exp(a_j u_j))``, the tip
    ``oMf = oMt F``; the world Jacobian column of a revolute joint is ``(o_j x z_j, z_j)``, moved to the tip
    frame as ``R_f^T (v - o_f x z_j)`` (LOCAL) or ``v - o_f x z_j`` (LOCAL_WORLD_ALIGNED). Each product is
    the one Pinocchio's joint model computes (``TransformRevolute``, ``toRotationMatrix``, ...).

    Raises:
        ValueError: a joint type without a batched model (the scalar solver handles every robot).
    """

    def __init__(self, robot: Robot):
        model = robot.model
        self.nv = robot.nv
        self.planar = robot.task_space == "planar"
        self.m = 2 if self.planar else 6
        self.bounded = robot.nv > robot.task_dim
        self.lo, self.hi = robot.urdf_lower[:, None], robot.urdf_upper[:, None]
        self.joints = []
        for j in range(1, model.njoints):
            if model.parents[j] != j - 1:
                raise ValueError("the joints do not form one serial chain")
            kind = model.joints[j].shortname().removeprefix("JointModel")
            if kind in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
                axis = "XYZ".index(kind[1])
            elif kind in ("RevoluteUnaligned", "PrismaticUnaligned"):
                axis = np.asarray(model.joints[j].extract().axis, dtype=float)
            else:
                raise ValueError(f"joint {j} is a {kind}: no batched kinematics for it")
            P = model.jointPlacements[j]
            self.joints.append((kind[0], axis, P.rotation.copy(), P.translation.copy()))
        frame = model.frames[robot.tip_id]
        self.tip_joint = int(frame.parentJoint)
        if self.tip_joint == 0:
            raise ValueError("the tip is not moved by any joint")
        self.F_R, self.F_p = frame.placement.rotation.copy(), frame.placement.translation.copy()

    @staticmethod
    def _turn(R: np.ndarray | None, axis: int, PR: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``R (P exp(e_axis q))`` (3, 3, n) for an axis-aligned revolute joint (R None: the first joint, ``R = I``).

        Pinocchio's ``TransformRevolute`` builds ``P exp``: one column ``c P_i1 + s P_i2``, one column of P
        kept, the third their cross product; here its entries are formed with P's exact zeros and ones folded
        (``x * 0``, ``x * 1`` and sums of two are exact in any order), and so are the products with R.
        """
        n = len(q)
        c, s = np.cos(q), np.sin(q)
        P = PR.tolist()
        # (turning column, its two source columns, kept column, crossed column): cross = kept x turning
        turning, (i1, i2), keep, crossed = {2: (0, (0, 1), 2, 1), 0: (1, (1, 2), 0, 2), 1: (2, (2, 0), 1, 0)}[axis]
        t = [_fadd(_fmul(c, P[i][i1]), _fmul(s, P[i][i2])) for i in range(3)]
        k = [P[i][keep] for i in range(3)]
        x = [
            _fsub(_fmul(k[1], t[2]), _fmul(k[2], t[1])),
            _fsub(_fmul(k[2], t[0]), _fmul(k[0], t[2])),
            _fsub(_fmul(k[0], t[1]), _fmul(k[1], t[0])),
        ]
        L = [[None] * 3 for _ in range(3)]
        for i in range(3):
            L[i][turning], L[i][keep], L[i][crossed] = t[i], k[i], x[i]
        out = np.empty((3, 3, n))
        if R is None:
            for i in range(3):
                for col in range(3):
                    out[i, col] = L[i][col]
            return out
        for col in range(3):
            terms = []
            for row in range(3):
                e = L[row][col]
                if isinstance(e, float):
                    terms.append(None if e == 0.0 else R[:, row] if e == 1.0 else R[:, row] * e)
                else:
                    terms.append(R[:, row] * e)
            _sum3(terms, out[:, col])
        return out

    @staticmethod
    def _local(kind: str, axis, PR: np.ndarray, Pp: np.ndarray, q: np.ndarray):
        """``P exp(a q)`` of an unaligned revolute or a prismatic joint: rotation (3, 3, n or 1), translation (3, n).

        Axis-aligned revolute joints take :meth:`_turn`.
        """
        c1 = (slice(None), None)  # a constant column broadcast over the batch
        if kind == "R":  # toRotationMatrix(axis, cos, sin), then the SE3 product P M (M has no translation)
            c, s = np.cos(q), np.sin(q)
            sa, ca = s * axis[c1], (1.0 - c) * axis[c1]
            M = np.empty((3, 3, len(q)))
            tmp = ca[0] * axis[1]
            M[0, 1], M[1, 0] = tmp - sa[2], tmp + sa[2]
            tmp = ca[0] * axis[2]
            M[0, 2], M[2, 0] = tmp + sa[1], tmp - sa[1]
            tmp = ca[1] * axis[2]
            M[1, 2], M[2, 1] = tmp - sa[0], tmp + sa[0]
            for k in range(3):
                M[k, k] = ca[k] * axis[k] + c
            return _mm(PR[:, :, None], M), Pp[c1] + _mv(PR[:, :, None], np.zeros((3, 1)))
        if isinstance(axis, int):  # TransformPrismatic: p + P_R[:, axis] q
            return PR[:, :, None], Pp[c1] + PR[:, axis][c1] * q
        return _mm(PR[:, :, None], np.eye(3)[:, :, None]), Pp[c1] + _mv(PR[:, :, None], axis[c1] * q)

    def residual(self, U: np.ndarray, TR: np.ndarray, Tp: np.ndarray):
        """The residual of :func:`residual` for many configurations (bitwise), and what :meth:`jacobian` needs.

        Args:
            U: configurations [rad], shape (nv, n).
            TR: target rotations, shape (3, 3, n); Tp: target positions [m], shape (3, n).

        Returns:
            r (n, m) C-ordered, the tip pose R_f (3, 3, n), p_f (3, n), and the intermediate arrays of
            :meth:`jacobian` (joint axes and origins, tip pose, ``M^-1 T*``), batch axis last.
        """
        n = U.shape[1]
        nj = self.tip_joint  # joints after the tip's parent move nothing
        axes, origins = np.empty((3, nj, n)), np.empty((3, nj, n))
        R = p = None
        for j, (kind, axis, PR, Pp) in enumerate(self.joints[:nj]):
            if kind == "R" and isinstance(axis, int):
                if R is None:
                    p = np.broadcast_to(Pp[:, None], (3, n))
                else:
                    Rp = _mv_const(R, Pp)  # oMj-1 * P_j: the translation uses the parent's rotation
                    p = p if Rp is None else p + Rp
                R = self._turn(R, axis, PR, U[j])
            else:
                LR, Lp = self._local(kind, axis, PR, Pp, U[j])
                if R is None:
                    R, p = np.broadcast_to(LR, (3, 3, n)), np.broadcast_to(Lp, (3, n))
                else:
                    R, p = _mm(R, LR), p + _mv(R, Lp)
            axes[:, j] = R[:, axis] if isinstance(axis, int) else _mv(R, axis[:, None])
            origins[:, j] = p
        R_f = _mm(R, self.F_R[:, :, None])
        p_f = p + _mv(R, self.F_p[:, None])
        if self.planar:
            return np.ascontiguousarray((Tp - p_f)[:2].T), R_f, p_f, (axes, origins, p_f)
        Re = _mtm(R_f, TR)
        pe = _mtv(R_f, Tp - p_f)
        theta, w, (cos, acos) = _log3(Re)
        r = _log6_soa(Re, pe, theta, w)
        return np.ascontiguousarray(r.T), R_f, p_f, (axes, origins, R_f, p_f, Re, pe, cos, acos)

    def jacobian(self, parts: tuple[np.ndarray, ...], idx: np.ndarray | None = None) -> np.ndarray:
        """dr/du of :func:`residual` (bitwise) for the rows idx (None: all) of :meth:`residual`'s ``parts``.

        Returns:
            shape (k, m, nv), C-ordered as the scalar residual's Jacobian.
        """
        if idx is not None:
            parts = tuple(a[..., idx] for a in parts)
        axes, origins = parts[0], parts[1]
        nj, n = axes.shape[1:]
        # world Jacobian columns (o_j x a_j, a_j) of revolute joints, (a_j, 0) of prismatic ones
        lin, ang = _cross(origins, axes), axes.copy()
        for j, (kind, *_) in enumerate(self.joints[:nj]):
            if kind == "P":
                lin[:, j], ang[:, j] = axes[:, j], 0.0
        p_f = parts[2] if self.planar else parts[3]
        v = lin - _cross(p_f[:, None], ang)
        J = np.zeros((n, self.m, self.nv))
        if self.planar:  # -J_xy of the base-aligned Jacobian
            J[:, :, :nj] = np.moveaxis(v[:2], -1, 0)
            return np.negative(J, out=J)
        R_f, Re, pe, memo = parts[2], parts[4], parts[5], parts[6:]
        J[:, :3, :nj] = np.moveaxis(_mtv(R_f[:, :, None], v), -1, 0)
        J[:, 3:, :nj] = np.moveaxis(_mtv(R_f[:, :, None], ang), -1, 0)
        # -Jlog6(err^-1) @ J_local, err^-1 = (Re^T, -Re^T pe)
        theta, w, _ = _log3(Re.transpose(1, 0, 2), memo)  # often the residual's angle, bit for bit
        A, B = _jlog6_soa(-_mtv(Re, pe), theta, w)
        Jl = np.zeros((n, 6, 6))
        At = np.moveaxis(A, -1, 0)
        Jl[:, :3, :3] = At
        Jl[:, 3:, 3:] = At
        Jl[:, :3, 3:] = np.moveaxis(B, -1, 0)
        return np.matmul(np.negative(Jl, out=Jl), J)


def _kinematics(robot: Robot) -> _Kinematics | None:
    """The robot's batched kinematics (cached on the robot), or None when a joint type has none."""
    cached = getattr(robot, "_damped_kinematics", False)
    if cached is False:
        try:
            cached = _Kinematics(robot)
        except ValueError:
            cached = None
        robot._damped_kinematics = cached
    return cached


def batch_residual(robot: Robot, U: np.ndarray, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`residual` of many configurations and targets (bitwise equal to it).

    Args:
        U: URDF joint values [rad], shape (n, nv).
        R: target rotations, shape (n, 3, 3); p: target positions [m], shape (n, 3).

    Returns:
        r shape (n, m), dr/du shape (n, m, nv).
    """
    kin = _kinematics(robot)
    if kin is None:
        raise ValueError(f"robot {robot.name!r} has a joint type without batched kinematics")
    TR, Tp, _ = _as_soa(R, p)
    r, _, _, parts = kin.residual(np.ascontiguousarray(np.asarray(U, dtype=float).T), TR, Tp)
    return r, kin.jacobian(parts)


# -- the batched LM runs ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Finished:
    """A run that left the pool: its tag, last accepted iterate [rad] (nv,), converged flag, iterations, errors."""

    tag: object
    u: np.ndarray
    converged: bool
    iterations: int
    position_error: float
    rotation_error: float


class _Pool:
    """LM runs of :func:`_iterate`, one per slot, all advanced by one iteration per :meth:`step` (numpy).

    A slot is idle, starting (its seed's residual is evaluated next step) or iterating. State of slot i: the
    accepted iterate ``U[:, i]``, its normal equations ``G[i]`` = J^T r, ``H[i]`` = J^T J, tip pose, cost,
    lambda and iteration count; the target ``TR[..., i]``, ``Tp[:, i]``. A step solves every damped system with
    the scalar loop's numpy call (stacked: the same LAPACK call per slot), evaluates the residual at every
    trial point (or seed) at once, applies the scalar accept / reject / stop rules elementwise, and forms the
    Jacobian and normal equations of the accepted points only.
    """

    _NAMES = ("U", "G", "H", "Rf", "pf", "cost", "lam", "it", "TR", "Tp", "mode")
    _FIRST = ("G", "H")  # slot axis first (as the stacked LAPACK call wants them); the others have it last

    def __init__(self, robot: Robot, kin: _Kinematics, max_iterations: int, damping: float):
        self.robot, self.kin = robot, kin
        self.max_iterations, self.damping = max_iterations, damping
        nv = robot.nv
        self.eye = np.eye(nv)
        self.cap = 0
        self.U = np.zeros((nv, 0))
        self.G, self.H = np.zeros((0, nv)), np.zeros((0, nv, nv))
        self.Rf, self.pf = np.zeros((3, 3, 0)), np.zeros((3, 0))
        self.cost, self.lam = np.zeros(0), np.zeros(0)
        self.it = np.zeros(0, dtype=np.int64)
        self.TR, self.Tp = np.zeros((3, 3, 0)), np.zeros((3, 0))
        self.mode = np.zeros(0, dtype=np.int8)  # 0 idle, 1 starting (U holds the clipped seed), 2 iterating
        self.tags: list = []
        self.where: dict = {}  # tag -> slot
        self.free: list[int] = []

    def _grow(self, cap: int) -> None:
        for name in self._NAMES:
            a = getattr(self, name)
            axis = 0 if name in self._FIRST else a.ndim - 1
            shape = list(a.shape)
            shape[axis] = cap
            b = np.zeros(shape, dtype=a.dtype)
            b[(slice(None),) * axis + (slice(0, a.shape[axis]),)] = a
            setattr(self, name, b)
        # idle slots solve mu I systems and evaluate the identity target: keep them regular
        self.lam[self.cap :] = self.damping
        self.TR[:, :, self.cap :] = np.eye(3)[:, :, None]
        self.tags += [None] * (cap - self.cap)
        self.free = list(range(cap - 1, self.cap - 1, -1))
        self.cap = cap

    @property
    def busy(self) -> int:
        return len(self.where)

    def add(self, tags: list, R: np.ndarray, p: np.ndarray, U0: np.ndarray) -> None:
        """Start runs from seeds U0 (k, nv) on targets (R (k, 3, 3), p (k, 3)), named ``tags`` in :meth:`step`."""
        k = len(tags)
        if len(self.free) < k:
            self._grow(max(2 * self.cap, self.cap + k, 64))
        idx = np.array([self.free.pop() for _ in range(k)], dtype=np.int64)
        U0 = np.asarray(U0, dtype=float).T
        self.U[:, idx] = np.clip(U0, self.kin.lo, self.kin.hi) if self.kin.bounded else U0
        self.TR[:, :, idx], self.Tp[:, idx] = np.moveaxis(R, 0, -1), p.T
        self.mode[idx] = 1
        for tag, i in zip(tags, idx.tolist(), strict=True):
            self.tags[i] = tag
            self.where[tag] = i

    def _release(self, i: int) -> None:
        del self.where[self.tags[i]]
        self.tags[i] = None
        self.mode[i] = 0
        self.lam[i], self.cost[i] = self.damping, 0.0
        self.free.append(i)

    def cancel(self, tag) -> None:
        self._release(self.where[tag])

    def compact(self) -> None:
        """Drop the idle slots (a step costs per slot, busy or not)."""
        keep = np.nonzero(self.mode != 0)[0]
        for name in self._NAMES:
            a = getattr(self, name)
            setattr(self, name, np.ascontiguousarray(a[keep] if name in self._FIRST else a[..., keep]))
        self.tags = [self.tags[i] for i in keep]
        self.where = {t: k for k, t in enumerate(self.tags)}
        self.cap, self.free = len(keep), []

    def state(self, tag) -> tuple[_RunState | None, np.ndarray]:
        """A run's state for :func:`_iterate` (None while it has not started) and its seed or iterate."""
        i = self.where[tag]
        u = self.U[:, i].copy()
        if self.mode[i] == 1:
            return None, u
        M = pin.SE3(self.Rf[:, :, i], self.pf[:, i])
        s = _RunState(u, self.G[i].copy(), self.H[i].copy(), M, self.cost[i], float(self.lam[i]), int(self.it[i]))
        return s, u

    def step(self) -> list[_Finished]:
        """One LM iteration of every iterating slot and the first residual of every starting one."""
        mode = self.mode
        start, running = mode == 1, mode == 2
        # starting and idle slots solve stale or mu I systems; their steps are discarded
        mu = self.lam * (1.0 + self.cost) + 1e-14
        x = np.linalg.solve(self.H + mu[:, None, None] * self.eye, self.G[:, :, None])[:, :, 0]
        trial = self.U - x.T  # u + (-x): the same rounding as the scalar u + step
        if self.kin.bounded:
            np.clip(trial, self.kin.lo, self.kin.hi, out=trial)
        np.copyto(trial, self.U, where=start)
        with np.errstate(all="ignore"):  # idle slots may hold NaN trial points
            r, Rf, pf, parts = self.kin.residual(trial, self.TR, self.Tp)
        cost = np.matmul(r[:, None, :], r[:, :, None])[:, 0, 0]  # r @ r
        it = np.where(start, 0, self.it + 1)
        acc = running & (cost < self.cost)
        with np.errstate(invalid="ignore"):
            stalled = acc & (self.cost - cost < 1e-3 * self.cost) & (cost > 1e-18)
        take = np.nonzero(start | acc)[0]
        if len(take):
            J = self.kin.jacobian(parts, None if len(take) == self.cap else take)
            rk = r[take]
            Jt = J.transpose(0, 2, 1)
            self.G[take] = np.matmul(Jt, rk[:, :, None])[:, :, 0]  # J.T @ r
            self.H[take] = np.matmul(Jt, J)  # J.T @ J
            self.U[:, take] = trial[:, take]
            self.Rf[:, :, take], self.pf[:, take] = Rf[:, :, take], pf[:, take]
            self.cost[take] = cost[take]
        lam = np.where(start, self.damping, np.where(acc, np.maximum(self.lam / 5.0, 1e-12), self.lam * 8.0))
        self.it = it
        cont = (it < self.max_iterations) & (self.cost >= 1e-26)
        done = (start | running) & (~cont | stalled | (running & ~acc & (lam > 1e8)))
        self.lam = np.where(mode == 0, self.damping, lam)
        self.mode = np.where(start & ~done, 2, mode).astype(np.int8)
        idx = np.nonzero(done)[0]
        if not len(idx):
            return []
        dp, dR = self._errors(idx)
        out = []
        for k, i in enumerate(idx.tolist()):
            conv = dp[k] <= POSITION_TOL and dR[k] <= ROTATION_TOL
            out.append(_Finished(self.tags[i], self.U[:, i].copy(), conv, int(it[i]), dp[k], dR[k]))
            self._release(i)
        return out

    def _errors(self, idx: np.ndarray) -> tuple[list[float], list[float]]:
        """:func:`pose_errors` of slots idx, with its numpy calls per slot (stacked, same memory layouts)."""
        d = (self.Tp[:, idx] - self.pf[:, idx]).T
        if self.kin.planar:
            d = np.ascontiguousarray(d[:, :2])
            dp = np.sqrt(np.matmul(d[:, None, :], d[:, :, None])[:, 0, 0])
            return dp.tolist(), [0.0] * len(idx)
        d = np.ascontiguousarray(d)
        dp = np.sqrt(np.matmul(d[:, None, :], d[:, :, None])[:, 0, 0])
        # M.rotation.T @ target.rotation: pin.SE3 rotations are column-major, so the transposed tip rotation is a
        # C-ordered matrix and the target a Fortran-ordered one
        RfT = np.ascontiguousarray(self.Rf[:, :, idx].transpose(2, 1, 0))
        TR = np.ascontiguousarray(self.TR[:, :, idx].transpose(2, 1, 0)).transpose(0, 2, 1)
        E = np.matmul(RfT, TR)
        _, w, _ = _log3(np.ascontiguousarray(E.transpose(1, 2, 0)))
        w = np.ascontiguousarray(w.T)
        dR = np.sqrt(np.matmul(w[:, None, :], w[:, :, None])[:, 0, 0])
        return dp.tolist(), dR.tolist()


def solve_ik_many(
    robot: Robot,
    R: np.ndarray,
    p: np.ndarray,
    U0: np.ndarray,
    *,
    max_iterations: int = MAX_ITERATIONS,
    damping: float = DAMPING,
) -> list[IKResult]:
    """:func:`solve_ik` of many (target, seed) pairs at once, bitwise equal to it run by run.

    Args:
        R: target rotations, shape (n, 3, 3); p: target positions [m], shape (n, 3).
        U0: seeds [rad], shape (n, nv).

    Returns:
        one :class:`IKResult` per pair, in order.
    """
    kin = _kinematics(robot)
    if kin is None:
        return [solve_ik(robot, pin.SE3(Ri, pi), u0, max_iterations=max_iterations, damping=damping)
                for Ri, pi, u0 in zip(R, p, U0, strict=True)]  # fmt: skip
    pool = _Pool(robot, kin, max_iterations, damping)
    pool.add(list(range(len(p))), np.asarray(R, dtype=float), np.asarray(p, dtype=float), U0)
    out: list[IKResult | None] = [None] * len(p)
    while pool.busy:
        for f in pool.step():
            out[f.tag] = IKResult(f.u, f.converged, f.position_error, f.rotation_error, f.iterations)
    return out


def solve_branches_many(
    robot: Robot,
    R: np.ndarray,
    p: np.ndarray,
    warm: Sequence[dict[str, np.ndarray] | None] | None = None,
    wanted: tuple[str, ...] | None = None,
    *,
    speculation: int = SPECULATION,
    scalar_below: int = SCALAR_BELOW,
) -> list[dict[str, np.ndarray]]:
    """:func:`solve_branches` of many targets at once; bitwise its result, target by target.

    Every target runs its own search (:func:`_search`): its current seed and the next ``speculation - 1``
    of its order are runs in one :class:`_Pool`; a finished run is handed to the search only when the search
    reaches it, so a target's runs and outcome are those of the scalar search whatever else is in the pool
    (a run started ahead and not needed is dropped). When fewer than ``scalar_below`` runs are left in the
    pool (a batch of a few targets, or the tail of a large one), the searches go on with the scalar loop,
    each run from its pool state; the arithmetic being the same, so are the results.

    Args:
        R: target rotations in the base frame, shape (n, 3, 3); p: positions [m], shape (n, 3).
        warm: per target, previous solutions by branch (warm starts), or None.
        wanted: branches needed; None means all.
        speculation: runs of one search in flight at once (>= 1); changes the work, not the results.
        scalar_below: pool size below which the scalar loop takes over.

    Returns:
        per target, branch name -> URDF joint values [rad] (nv,).
    """
    R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
    n = len(p)
    names = robot.branch_names
    kin = _kinematics(robot)
    results: list[dict[str, np.ndarray] | None] = [None] * n
    if kin is None or n == 0:
        return [solve_branches(robot, pin.SE3(R[i], p[i]), None if warm is None else warm[i], wanted) for i in range(n)]
    searches = [_search(robot, None if warm is None else warm[i], wanted) for i in range(n)]
    heads: list[tuple[bytes, np.ndarray] | None] = [None] * n
    ahead: list[tuple[np.ndarray, ...]] = [()] * n
    outcomes: list[dict[bytes, _Outcome]] = [{} for _ in range(n)]
    running: list[set[bytes]] = [set() for _ in range(n)]
    pool = _Pool(robot, kin, MAX_ITERATIONS, DAMPING)
    pending: list[tuple[tuple[int, bytes], int, np.ndarray]] = []  # runs to start before the next step

    def start_pending() -> None:
        if pending:
            tags, rows, seeds_ = zip(*pending, strict=True)
            pool.add(list(tags), R[list(rows)], p[list(rows)], np.array(seeds_))
            pending.clear()

    active = [n]  # searches not over

    def close(i: int, found: dict[str, np.ndarray]) -> None:
        results[i], heads[i] = found, None
        active[0] -= 1
        for key in running[i]:
            pool.cancel((i, key))
        running[i].clear()

    def advance(i: int, res: _Outcome | None) -> bool:
        """Feed the search of target i (None: start it); False when it is over."""
        try:
            u0, later = next(searches[i]) if res is None else searches[i].send(res)
        except StopIteration as stop:
            close(i, stop.value)
            return False
        heads[i], ahead[i] = (u0.tobytes(), u0), later
        return True

    def feed(i: int) -> None:
        """Hand target i's search the outcomes it has reached, then keep its next runs in the pool."""
        while heads[i] is not None and heads[i][0] in outcomes[i]:
            if not advance(i, outcomes[i][heads[i][0]]):
                return
        if heads[i] is None:
            return
        window = max(speculation, min(MAX_SPECULATION, -(-POOL_FILL // max(active[0], 1))))
        for key, u0 in [heads[i], *((u.tobytes(), u) for u in ahead[i][: window - 1])]:
            if key not in outcomes[i] and key not in running[i]:
                running[i].add(key)
                pending.append(((i, key), i, u0))

    for i in range(n):
        if advance(i, None):
            feed(i)
    start_pending()
    while pool.busy and pool.busy >= scalar_below:
        done = pool.step()
        conv = [f for f in done if f.converged]
        labels = robot.branch_index(np.array([f.u for f in conv])).tolist() if conv else []
        label = {id(f): names[b] for f, b in zip(conv, labels, strict=True)}
        touched = set()
        for f in done:
            i, key = f.tag
            running[i].discard(key)
            outcomes[i][key] = _Outcome(f.u, f.converged, label.get(id(f)))
            touched.add(i)
        for i in sorted(touched):
            if results[i] is None:
                feed(i)
        start_pending()
        if pool.cap > 64 and pool.busy < 0.9 * pool.cap:
            pool.compact()
    for i in range(n):  # the tail: the scalar loop, from each run's pool state
        if results[i] is None:
            T = pin.SE3(R[i], p[i])
            while heads[i] is not None:
                key, u0 = heads[i]
                res = outcomes[i].get(key)
                if res is None:
                    state = None
                    if key in running[i]:
                        state, _ = pool.state((i, key))
                        pool.cancel((i, key))
                        running[i].discard(key)
                    r = solve_ik(robot, T, u0) if state is None else _iterate(robot, T, state, MAX_ITERATIONS)
                    res = _Outcome(r.u, r.converged, robot.branch_of(r.u) if r.converged else None)
                    outcomes[i][key] = res
                advance(i, res)
    return results
