"""Tasks of many poses for the scaling tests and benchmarks/bench_scale.py (S-800 and UR10, 100 to 1000 poses).

The poses are the tip poses of random joint configurations (a seeded generator) with the base at a
reference pose, kept only where every base of a check set spread over the base bounds (the box's
corners, its face centres and its centre) reaches them within the joint limits on the task's
branch. So every pose is reachable from the whole region around the reference (not only from the
reference), and a dense grid of the base over the bounds has reachable cells everywhere.

``single``: every configuration on one branch and the task on that branch; ``mixed``: the
configurations on any branch and ``branch: mixed`` (each pose on the branch that makes the task
fastest).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

import robot_placement as rp
from robot_placement.evaluation import Evaluator, targets_in_base
from robot_placement.ik import manipulability_of_frames
from robot_placement.poses import BASE_DOFS, vector_from_pose

DEG = np.pi / 180.0
MIN_MANIPULABILITY = 0.05  # configurations drawn keep this fraction of the arm's reference manipulability


@dataclass(frozen=True)
class ScaleSpec:
    """How the poses of one robot are drawn.

    Attributes:
        robot: robot name (:func:`robot_placement.load_robot`).
        base_xyz_m, base_wpr_deg: the reference base in the world frame.
        free: the free base DOFs.
        bounds: DOF -> (lower, upper) around the reference [m, rad], in the world frame.
        q_lo_deg, q_hi_deg: the URDF joint ranges the configurations are drawn from [deg].
        branch: the branch of a ``single`` task.
        accel_deg: joint accelerations of the paper time model [deg/s^2].
    """

    robot: str
    base_xyz_m: tuple[float, float, float]
    base_wpr_deg: tuple[float, float, float]
    free: tuple[str, ...]
    bounds: dict
    q_lo_deg: tuple[float, ...]
    q_hi_deg: tuple[float, ...]
    branch: str
    accel_deg: tuple[float, ...]


SPECS = {
    "s800": ScaleSpec(
        "s800",
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        ("x", "y", "z"),
        {"x": (-0.1, 0.1), "y": (-0.1, 0.1), "z": (-0.1, 0.1)},
        (-120, -30, -60, -150, -110, -150),
        (120, 50, 60, 150, 110, 150),
        "front-up-noflip",
        (80, 80, 80, 80, 80, 80),
    ),
    "ur10": ScaleSpec(
        "ur10",
        (0.0, 0.0, 2.0),
        (180.0, 0.0, 0.0),
        ("x", "y", "r"),
        {"x": (-0.1, 0.1), "y": (-0.1, 0.1), "r": (-15 * DEG, 15 * DEG)},
        (-150, -150, 30, -170, -150, -170),
        (150, -30, 150, -10, -30, 170),
        "sn-ep-wn",
        (90, 90, 120, 180, 180, 180),
    ),
}


def _check_bases(spec: ScaleSpec, x_ref: np.ndarray) -> np.ndarray:
    """The box's corners, face centres and centre as base vectors, shape (M, 6)."""
    free = [BASE_DOFS.index(d) for d in spec.free]
    axes = [(spec.bounds[d][0], 0.0, spec.bounds[d][1]) for d in spec.free]
    X = []
    for offset in itertools.product(*axes):
        if sum(o != 0.0 for o in offset) in (0, 1, len(offset)):
            x = x_ref.copy()
            x[free] += offset
            X.append(x)
    return np.array(X)


def _in_limits(robot, u: np.ndarray) -> np.ndarray:
    """Configurations u [rad], shape (..., nv), inside the URDF and controller limits once every revolute
    joint is brought into (-pi, pi] (a sufficient test: another 2-pi wrap may fit where this one does not)."""
    u = np.where(robot.revolute, np.mod(u + np.pi, 2 * np.pi) - np.pi, u)
    q_c = robot.to_controller(u)
    return (
        np.all(u >= robot.urdf_lower, axis=-1)
        & np.all(u <= robot.urdf_upper, axis=-1)
        & np.all(q_c >= robot.lower, axis=-1)
        & np.all(q_c <= robot.upper, axis=-1)
    )


def _reachable(ev: Evaluator, X: np.ndarray, branch: str | None) -> np.ndarray:
    """Which poses every base in X reaches within the joint limits (on ``branch`` when given), shape (N,)."""
    robot = ev.task.robot
    R, p = targets_in_base(ev.task, X)
    ok = np.ones(len(ev.task.poses), dtype=bool)
    for m in range(len(X)):
        sols = ev.solver.solve_many(R[m], p[m])
        good = sols.valid & _in_limits(robot, sols.u)
        if branch is not None:
            good &= sols.branch == robot.branch_names.index(branch)
        ok &= good.any(axis=1)
    return ok


def scale_task(robot_name: str, n_poses: int, cycle: bool, kind: str, seed: int = 0) -> rp.Task:
    """A task of ``n_poses`` poses reachable from every base of the bounds (see the module docstring).

    Args:
        robot_name: ``s800`` or ``ur10``.
        kind: ``single`` (one named branch) or ``mixed``.
        seed: the generator's seed (the same arguments give the same task).
    """
    spec = SPECS[robot_name]
    robot = rp.load_robot(spec.robot)
    rng = np.random.default_rng(seed)
    base = pin.SE3(pin.rpy.rpyToMatrix(*np.deg2rad(spec.base_wpr_deg)), np.array(spec.base_xyz_m))
    x_ref = vector_from_pose(base)
    lo, hi = np.deg2rad(spec.q_lo_deg), np.deg2rad(spec.q_hi_deg)
    branch = spec.branch if kind == "single" else None
    w_min = MIN_MANIPULABILITY * robot.reference_manipulability
    poses: list[pin.SE3] = []
    while len(poses) < n_poses:
        U = rng.uniform(lo, hi, size=(8 * n_poses, robot.nv))
        keep = _in_limits(robot, U) & (manipulability_of_frames(robot, robot.chain.frames(U)) >= w_min)
        if branch is not None:
            keep &= robot.branch_index(U) == robot.branch_names.index(branch)
        drawn = [base * robot.tip_pose(u) for u in U[keep][: 2 * (n_poses - len(poses))]]
        trial = rp.Task(robot=robot, poses=tuple(drawn), time_model=rp.PaperTimeModel(np.ones(robot.nv)))
        ok = _reachable(Evaluator(trial), _check_bases(spec, x_ref), branch)
        poses.extend(P for P, good in zip(drawn, ok, strict=True) if good)
    bounds = {d: (x_ref[BASE_DOFS.index(d)] + a, x_ref[BASE_DOFS.index(d)] + b) for d, (a, b) in spec.bounds.items()}
    return rp.Task(
        robot=robot,
        poses=tuple(poses[:n_poses]),
        time_model=rp.PaperTimeModel(np.deg2rad(spec.accel_deg)),
        cycle=cycle,
        branch=spec.branch if kind == "single" else "mixed",
        base=base,
        free=spec.free,
        bounds=bounds,
        name=f"{robot_name} {n_poses} poses {'cycle' if cycle else 'open'} {kind}",
    )


def dense_grid(task: rp.Task, n: int, chunk: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """The task time on an n^k grid over the bounds of its free DOFs (:meth:`Evaluator.evaluate_many`).

    Returns:
        base vectors (n^k, 6) [m, rad] and their times [s] (inf where unreachable), shape (n^k,).
    """
    x0 = vector_from_pose(task.base)
    free = [BASE_DOFS.index(d) for d in task.free]
    axes = [np.linspace(*task.bounds[d], n) for d in task.free]
    X = np.tile(x0, (n ** len(free), 1))
    X[:, free] = np.array(list(itertools.product(*axes)))
    ev = Evaluator(task)
    T = np.concatenate([ev.evaluate_many(X[a : a + chunk]).time for a in range(0, len(X), chunk)])
    return X, T
