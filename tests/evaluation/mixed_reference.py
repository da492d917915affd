"""The independent reference of the exact ``mixed`` selection: every solution, every in-limit wrap, eq. 1-2.

Written without the package's selection code (solutions from the robot's solver, FK-checked here; wraps
enumerated; min-plus products over the chain), so the numpy path and the compiled kernels are tested against it.
"""

import itertools

import numpy as np

from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.evaluation.wraps import TOL
from robot_placement.poses import pose_from_vector


def mixed_brute_force(task, x: np.ndarray) -> float:
    """Least task time [s] over every solution of every pose and every in-limit wrap of every joint (eq. 1-2)."""
    robot = task.robot
    solver = Evaluator(task).solver
    T_b = pose_from_vector(x)
    per_pose = []
    for P in task.poses:
        target = T_b.actInv(P)
        s = solver.solve_many(target.rotation[None], target.translation[None])
        rows = []
        for u in s.u[0][s.valid[0]]:
            reached = robot.tip_pose(u)
            assert np.linalg.norm(reached.translation - target.translation) < 1e-9 * robot.chain.reach
            choices = [
                [v for v in (u[j] + 2 * np.pi * np.arange(-3, 4)) if robot.urdf_lower[j] - TOL <= v]
                for j in range(robot.nv)
            ]
            choices = [[v for v in c if v <= robot.urdf_upper[j] + TOL] for j, c in enumerate(choices)]
            for q in itertools.product(*choices):
                qc = robot.C @ np.array(q)
                if np.all(qc >= robot.lower - TOL) and np.all(qc <= robot.upper + TOL):
                    rows.append(qc)
        if not rows:
            return np.inf
        per_pose.append(np.array(rows))
    accel = task.time_model.accel * np.ones(robot.nv)

    def times(a, b):  # (Ka, Kb): eq. 2, the slowest joint of each move between every pair of candidates
        return (2.0 * np.sqrt(np.abs(b[None] - a[:, None]) / accel)).max(axis=2)

    if task.cycle:  # a loop: start it at the pose with the fewest candidates (the same least, fewer starts)
        first = int(np.argmin([len(c) for c in per_pose]))
        per_pose = per_pose[first:] + per_pose[:first]
        best = np.full((len(per_pose[0]), len(per_pose[0])), np.inf)
        np.fill_diagonal(best, 0.0)  # (start, current)
    else:
        best = np.zeros((1, len(per_pose[0])))
    for a, b in zip(per_pose[:-1], per_pose[1:], strict=True):
        t = times(a, b)
        nxt = np.full((len(best), len(b)), np.inf)
        for k in range(len(a)):
            nxt = np.minimum(nxt, best[:, k, None] + t[None, k, :])
        best = nxt
    if task.cycle:
        best = best + times(per_pose[-1], per_pose[0]).T
    return float(best.min()) + len(task.moves) * task.time_model.move_overhead_s


def numpy_evaluator(task, monkeypatch) -> Evaluator:
    """An evaluator on the pure numpy path: the compiled core's switch off (``ROBOT_PLACEMENT_COMPILED=0``) when it
    decides, so long mixed programs do not take the kernel's choice either."""
    with monkeypatch.context() as m:
        m.setenv("ROBOT_PLACEMENT_COMPILED", "0")
        ref = Evaluator(task)
        assert not ref._long_mixed().applies
    return ref
