"""Inverse kinematics: one interface, a solver chosen per robot.

Every solver answers :meth:`IKSolver.solve_many`: N tip poses in the base
frame in, every solution of every branch out (URDF joint values, branch
labels from the robot's branch tests, a validity mask). Implementations, one
module each:

* :mod:`.planar2r`: closed form of a planar 2R arm;
* :mod:`.opw`: closed form of 6R arms with an ortho-parallel basis and a spherical
  wrist (Brandstötter, Angerer, Hofbaur 2014): FANUC, KUKA, ABB, Staubli, ...;
* :mod:`.ur`: closed form of the Universal Robots family (Hawkins 2013);
* :mod:`.srs`: closed form of 7R SRS arms with the arm angle as parameter (Shimizu et al. 2008): KUKA LBR
  iiwa, Motoman SIA, ...; the evaluation optimizes the arm angle per pose
  (:mod:`robot_placement.evaluation.redundancy`);
* :mod:`.panda`: closed form of the Franka Emika Panda and arms of its shape (axes 1-3 and 5-6 meeting), with
  q7 as parameter (He & Liu 2021); the evaluation optimizes q7 per pose like the SRS arm angle;
* :mod:`.damped`: damped least squares with a branch search, for every other arm.

:func:`select_solver` detects a family from the Pinocchio model and accepts it
only after forward kinematics of its solutions reproduces random targets to
1e-9 m / 1e-9 rad and every random configuration is among its solutions, up to
the directions a singularity makes the tip insensitive to (:func:`same_configuration`);
otherwise the robot falls back to the damped IK and the reason is kept
(``robot.ik_name``, ``robot.ik_note``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import TaskError
from ..kinematics import sample_configurations
from .damped import (
    POSITION_TOL,
    ROTATION_TOL,
    IKResult,
    flip_seeds,
    pose_errors,
    residual,
    seeds,
    solve_branches,
    solve_branches_many,
    solve_ik,
)
from .opw import detect_opw, solve_opw
from .panda import make_panda_solver
from .planar2r import detect_planar2r, solve_planar2r
from .solutions import IKSolutions, manipulability_of_frames
from .srs import make_srs_solver
from .ur import detect_ur, solve_ur

IK_NAMES = ("planar2r", "opw", "ur", "srs", "panda", "damped")
VERIFY_SAMPLES = 200
JOINT_TOL = 1e-7  # [rad] a solution within this of a configuration, in every direction, is that configuration


class IKSolver:
    """Interface of an IK solver bound to one robot (cached state).

    Attributes:
        name: one of ``IK_NAMES``.
        note: why it was chosen.
        batched: True when one call over many targets is faster than one call per target.
    """

    name = "damped"
    batched = False

    def __init__(self, robot, note: str = ""):
        self.robot = robot
        self.note = note

    def solve_many(self, R: np.ndarray, p: np.ndarray, warm=None, wanted=None) -> IKSolutions:
        """Solve N tip poses given in the base frame.

        Args:
            R: tip rotations, shape (N, 3, 3).
            p: tip positions [m], shape (N, 3).
            warm: damped only: per target, previous solutions by branch name (warm starts), or None.
            wanted: damped only: branch names needed (None: all); closed forms return all anyway.
        """
        raise NotImplementedError


class DampedSolver(IKSolver):
    """The damped least-squares IK: :func:`.damped.solve_branches` for many targets.

    Slot s holds the solution of branch ``robot.branch_names[s]``. A target farther from
    joint 1 than the arm's reach is rejected without any IK. A redundant one-branch arm
    (:attr:`batched`) has all its targets solved together by the compiled LM
    (:func:`.damped.solve_branches_many`), whatever their number, so that a target's
    solution never depends on the call; other arms run the Pinocchio search target by
    target, with the warm starts of the per-base calls.
    """

    name = "damped"

    @property
    def batched(self) -> bool:
        """True for a redundant arm with one branch: the evaluation then passes all its bases' targets at once.

        The evaluation's batched call carries neither warm starts nor ``wanted``: a redundant arm is solved
        from the fixed seeds anyway (no warm starts), and with one branch ``wanted`` does not change the
        search. Other arms keep the per-base calls (warm starts from the previous base).
        """
        robot = self.robot
        return robot.nv > robot.task_dim and len(robot.branch_names) == 1

    def solve_many(self, R, p, warm=None, wanted=None, checked: bool = True) -> IKSolutions:
        """See :meth:`IKSolver.solve_many`; ``checked`` is accepted for the batched call (always checked)."""
        robot = self.robot
        names = robot.branch_names
        R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
        n, S = len(p), len(names)
        u = np.zeros((n, S, robot.nv))
        valid = np.zeros((n, S), dtype=bool)
        near = np.nonzero(~_beyond_reach(robot, p))[0]
        if self.batched:
            w = None if warm is None else [warm[i] for i in near]
            found = solve_branches_many(robot, R[near], p[near], w, wanted)
        else:
            found = [
                solve_branches(robot, pin.SE3(R[i], p[i]), None if warm is None else warm[i], wanted) for i in near
            ]
        for i, sols in zip(near.tolist(), found, strict=True):
            for b, sol in sols.items():
                s = names.index(b)
                u[i, s], valid[i, s] = sol, True
        branch = np.where(valid, np.arange(S)[None, :], -1)
        # the evaluation's batched path reads the manipulability from the solutions (its per-base path computes it)
        w = manipulability_of_frames(robot, robot.chain.frames(u)) if self.batched else None
        return IKSolutions(u, valid, branch, w)


class ClosedFormSolver(IKSolver):
    """A closed form ``solve(params, R, p) -> (u (N, S, nv), valid (N, S))`` with FK verification.

    Every solution is checked by forward kinematics (1e-9 m / 1e-9 rad) and labelled
    with the robot's branch tests; one that misses by rounding only (within 1e-6 of the
    reach) is polished by the damped IK from it.
    """

    batched = True

    def __init__(self, robot, name: str, params, solve, note: str = ""):
        super().__init__(robot, note)
        self.name = name
        self.params = params
        self._solve = solve
        self.label_map: np.ndarray | None = None  # branch index of each slot, where it is constant

    def solve_many(self, R, p, warm=None, wanted=None, checked: bool = True) -> IKSolutions:
        """See :meth:`IKSolver.solve_many`; ``checked=False`` skips the FK check and labels slots by the map."""
        robot = self.robot
        R, p = np.asarray(R, float), np.asarray(p, float)
        u, valid = self._solve(self.params, R, p)
        u = np.where(valid[..., None], u, 0.0)  # closed forms may leave NaN in solutions that do not exist
        if not checked and self.label_map is not None:
            return IKSolutions(u, valid, np.where(valid, self.label_map, -1), None, checked=False)
        f = robot.chain.frames(u)
        dp, dR = robot.space.errors(f.tip_R, f.tip_p, R[:, None], p[:, None])
        ok = valid & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL)
        near = valid & ~ok & (dp <= 1e-6 * robot.chain.reach) & (dR <= 1e-6)
        if near.any():
            u = u.copy()
            for i, s in zip(*np.nonzero(near), strict=True):
                res = solve_ik(robot, pin.SE3(R[i], p[i]), u[i, s], max_iterations=5)
                if res.converged:
                    u[i, s], ok[i, s] = res.u, True
            f = robot.chain.frames(u)
        branch = np.where(ok, robot.branch_index(u, f), -1)
        if self.label_map is not None:
            # two solutions with one label: a branch test is 0 there (a singularity, e.g. J5 = 0 gives both
            # wrist solutions sin(u5) = +-0); both lie on the boundary of the two families, so each takes
            # its slot's branch, as a damped search from either side would label it
            dup = _duplicated(branch)
            branch = np.where(dup, np.where(ok, self.label_map, -1), branch)
        return IKSolutions(u, ok, branch, manipulability_of_frames(robot, f))


def _duplicated(branch: np.ndarray) -> np.ndarray:
    """True where a valid slot's label (>= 0) appears again in its row, shape (N, S)."""
    same = (branch[:, :, None] == branch[:, None, :]) & (branch[:, :, None] >= 0)
    return (same.sum(axis=2) > 1) & (branch >= 0)


def _beyond_reach(robot, p: np.ndarray) -> np.ndarray:
    """True where a target is farther from joint 1's origin than the arm reaches, shape (N,)."""
    return robot.space.distance(p - robot.chain.place_p[0]) > robot.chain.reach * (1.0 + 1e-9)


def _families(robot):
    """(name, detect, solve) of the closed forms that could fit this robot's shape."""
    if robot.task_space == "planar":
        return [("planar2r", detect_planar2r, solve_planar2r)]
    if robot.nv != 6:
        return []
    return [("opw", detect_opw, solve_opw), ("ur", detect_ur, solve_ur)]


def same_configuration(robot, frames, u: np.ndarray, sols: np.ndarray) -> np.ndarray:
    """True where a solution is the configuration u again, up to what its FK tolerance allows, shape (N, S).

    The difference ``d = sols - u`` (modulo 2 pi for revolute joints) is split along the right
    singular vectors ``v_k`` of the task Jacobian at u, its position rows divided by the reach
    (so that ``J d`` is a pose change relative to the arm's size). A solution counts as u when
    every component satisfies ``|v_k . d| <= JOINT_TOL + TASK_TOL / sigma_k``: 1e-7 rad in every
    direction, and more only along a direction that moves the tip so little that the IK's own
    acceptance tolerance (1e-9 m / 1e-9 rad, ``TASK_TOL`` relative) explains it. Near a wrist or
    elbow singularity a correct solution polished to the target differs from u by up to
    ``TASK_TOL / sigma_min`` (5e-7 rad seen on ur_description's UR5e, whose pi/2 is 1.570796327),
    while another solution of the target differs along directions that move the tip.

    Args:
        robot: the robot.
        frames: ``robot.chain.frames(u)``.
        u: configurations [URDF joint values], shape (N, nv).
        sols: candidate solutions, shape (N, S, nv).
    """
    d = sols - u[:, None, :]
    d = np.where(robot.revolute, np.angle(np.exp(1j * d)), d)
    J = robot.chain.jacobians(frames)[..., robot.space.rows, :]
    position = np.arange(6)[robot.space.rows] < 3
    J = np.where(position[:, None], J / robot.chain.reach, J)
    _, sigma, Vt = np.linalg.svd(J)  # Vt (N, nv, nv), sigma (N, min(rows, nv))
    sigma = np.concatenate([sigma, np.zeros((len(u), robot.nv - sigma.shape[1]))], axis=1)
    task_tol = np.hypot(POSITION_TOL / robot.chain.reach, ROTATION_TOL)
    with np.errstate(divide="ignore"):
        tol = JOINT_TOL + task_tol / sigma  # (N, nv); inf along an exact null direction
    c = np.einsum("nkj,nsj->nsk", Vt, d)
    return np.all(np.abs(c) <= tol[:, None, :], axis=2)


def verify(robot, solver: IKSolver, n: int = VERIFY_SAMPLES, seed: int = 0) -> str:
    """Check a solver on the FK of n random configurations; "" when it passes, else the reason.

    Passing means: every valid solution reaches its target (the solver checks this
    itself), and each sampled configuration (modulo 2 pi) is among the solutions
    (:func:`same_configuration`: to 1e-7 rad, more only along directions the tip does not
    feel to the IK's tolerance), except near a singularity (manipulability below 1e-4 of
    the samples' largest).
    """
    u = sample_configurations(robot.urdf_lower, robot.urdf_upper, n, seed)
    f = robot.chain.frames(u)
    w = manipulability_of_frames(robot, f)
    regular = w > 1e-4 * w.max()
    sols = solver.solve_many(f.tip_R, f.tip_p)
    found = (same_configuration(robot, f, u, sols.u) & sols.valid).any(axis=1)
    missed = regular & ~found
    if missed.any():
        i = int(np.argmax(missed))
        return (
            f"{int(missed.sum())} of {int(regular.sum())} random configurations were not among its solutions "
            f"(e.g. u = {np.round(np.rad2deg(u[i]), 3).tolist()} deg)"
        )
    return ""


def learn_label_map(robot, solver: ClosedFormSolver, n: int = VERIFY_SAMPLES, seed: int = 1) -> np.ndarray | None:
    """The branch of each solution slot, when the branch tests give every slot one branch on n random targets.

    Slots and branches are the same families away from singularities (where a branch test's
    value crosses 0); the caller still checks the solutions it uses (label, FK, singularity).
    """
    f = robot.chain.frames(sample_configurations(robot.urdf_lower, robot.urdf_upper, n, seed))
    sols = solver.solve_many(f.tip_R, f.tip_p)
    regular = sols.valid & (sols.manipulability > 1e-4 * sols.manipulability.max())
    out = np.full(sols.valid.shape[1], -1)
    for s in range(len(out)):
        labels = sols.branch[regular[:, s], s]
        # one label or none; a comparison, not np.unique (whose first call imports numpy.ma, 0.1 s)
        if labels.size == 0 or np.any(labels != labels[0]):
            return None
        out[s] = labels[0]
    return out


def select_solver(robot) -> IKSolver:
    """The fastest solver that fits the robot: a verified closed form, else the damped IK."""
    reasons = []
    if robot.nv == 7 and robot.task_space == "pose":
        srs, why = make_srs_solver(robot)
        if srs is not None:
            return srs
        reasons.append(why)
        panda, why = make_panda_solver(robot)
        if panda is not None:
            return panda
        reasons.append(why)
    for name, detect, solve in _families(robot):
        try:
            params = detect(robot.model, robot.tip_id)
        except ValueError as e:
            reasons.append(f"{name}: {e}")
            continue
        solver = ClosedFormSolver(robot, name, params, solve, note=f"{name} closed form, verified by FK")
        problem = verify(robot, solver)
        if not problem:
            solver.label_map = learn_label_map(robot, solver)
            return solver
        reasons.append(f"{name}: detected but FK verification failed: {problem}")
    note = "no closed form fits" + (": " + "; ".join(reasons) if reasons else f" a {robot.nv}-joint arm")
    return DampedSolver(robot, note)


def solver_named(robot, name: str | None) -> IKSolver:
    """The robot's own solver for None, or a damped one for ``"damped"`` (to compare the paths)."""
    if name is None or name == robot.ik.name:
        return robot.ik
    if name == "damped":
        return DampedSolver(robot, "forced by ik='damped'")
    raise TaskError(
        f"ik {name!r} is not available for robot {robot.name!r} (it uses {robot.ik.name}); use 'damped' or leave it out"
    )


__all__ = [
    "IK_NAMES",
    "ClosedFormSolver",
    "DampedSolver",
    "IKResult",
    "IKSolutions",
    "IKSolver",
    "flip_seeds",
    "pose_errors",
    "residual",
    "seeds",
    "same_configuration",
    "select_solver",
    "solve_branches",
    "solve_ik",
    "solver_named",
    "verify",
]
