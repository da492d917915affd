"""Branch and wrap selection against a brute force over every combination (issue 15, part 1).

Arms whose joints span more than 360 deg (every UR joint +-360; the KUKA KR 6 R900 sixx's J6
+-350 deg and the FANUC M-10iA's J4/J6) have several in-limit representations of each IK
solution, and a cycle can wind a joint so that the per-move least motions cannot all be had at
once. The reference here is written in the test: every solution of every pose (the solver's,
each checked by Pinocchio's FK of the robot), every in-limit 2-pi wrap of each (enumerated
here from the URDF limits), and the task time of every combination of one candidate per pose,
with the time model's own joint times (eq. 1-2), minimized by exhaustion.
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robot_placement.objective import Evaluator, targets_in_base
from robot_placement.task import task_from_dict

VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"
ARMS = {
    "ur5": ("ur5", [120, 120, 150, 200, 200, 200], None),
    "kuka_kr6r900sixx": (str(VENDOR / "kuka_kr6r900sixx.urdf"), [300, 300, 300, 400, 400, 500], None),
    "fanuc_m10ia": (str(VENDOR / "fanuc_m10ia.urdf"), [200, 200, 200, 300, 300, 400], {"j2_j3_interaction": True}),
}


def _task(arm: str, poses, cycle: bool, branch: str):
    robot, accel, controller = ARMS[arm]
    spec = {
        "robot": robot,
        "poses": poses,
        "cycle": cycle,
        "branch": branch,
        "time_model": {"kind": "paper", "accel": accel},
        "base": {"initial": {"xyz": [0, 0, 0], "wpr": [0, 0, 0]}, "free": ["x", "y", "r"]},
    }
    if controller:
        spec["controller"] = controller
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # mesh-free copies
        return task_from_dict(spec)


def _random_poses(robot, n: int, rng) -> list[dict]:
    """Tip poses (mm, deg) of random in-limit configurations, J1-J3 kept in a useful part of the range."""
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    poses = []
    for _ in range(n):
        u = rng.uniform(lo, hi)
        T = robot.tip_pose(u)
        poses.append(
            {"xyz": (T.translation * 1000).tolist(), "wpr": np.degrees(pin.rpy.matrixToRpy(T.rotation)).tolist()}
        )
    return poses


def _wraps(robot, u: np.ndarray) -> np.ndarray:
    """Every 2-pi representation of u inside the URDF limits, enumerated joint by joint."""
    per_joint = []
    for j in range(robot.nv):
        lo, hi = robot.urdf_lower[j] - 1e-9, robot.urdf_upper[j] + 1e-9
        if not robot.revolute[j]:
            per_joint.append([u[j]] if lo <= u[j] <= hi else [])
            continue
        x = np.arctan2(np.sin(u[j]), np.cos(u[j]))
        per_joint.append([x + 2 * np.pi * k for k in range(-4, 5) if lo <= x + 2 * np.pi * k <= hi])
    return np.array(list(itertools.product(*per_joint))).reshape(-1, robot.nv)


def _brute_force(task, evaluator, x_b: np.ndarray, branch: str) -> float:
    """The least task time over every solution (of the branch) and wrap of every pose [s]; inf if none."""
    robot, tm = task.robot, task.time_model
    R, p = targets_in_base(task, x_b[None])
    sols = evaluator.solver.solve_many(R[0], p[0])
    cands = []
    for k, target in enumerate(evaluator.targets(x_b)):
        rows = []
        for s in np.nonzero(sols.valid[k])[0]:
            u = sols.u[k, s]
            if branch != "mixed" and robot.branch_names[sols.branch[k, s]] != branch:
                continue
            err = pin.log6(target.actInv(robot.tip_pose(u))).vector  # independent FK check of the solution
            assert np.linalg.norm(err[:3]) < 1e-8 and np.linalg.norm(err[3:]) < 1e-8
            rows.append(_wraps(robot, u))
        rows = [r for r in rows if len(r)]
        if not rows:
            return np.inf
        cands.append(robot.to_controller(np.vstack(rows)))
    T = [tm.joint_times(cands[b][None, :, :] - cands[a][:, None, :]).max(axis=2) for a, b in task.moves]
    n, best = len(cands), np.inf
    for i0 in range(len(cands[0])):  # every combination, one start candidate at a time
        acc = T[0][i0]
        for m in range(1, n - 1):
            acc = acc[..., None] + T[m].reshape((1,) * (acc.ndim - 1) + T[m].shape)
        if task.cycle:
            acc = acc + T[-1][:, i0].reshape((1,) * (acc.ndim - 1) + (-1,))
        best = min(best, float(acc.min()))
    return best + len(task.moves) * tm.move_overhead_s


CASES = [
    ("ur5", 3, True, "mixed", 0),
    ("ur5", 3, False, "mixed", 1),
    ("ur5", 3, True, "named", 2),
    ("kuka_kr6r900sixx", 4, True, "mixed", 3),
    ("kuka_kr6r900sixx", 3, False, "named", 4),
    ("fanuc_m10ia", 3, True, "mixed", 5),
]


@pytest.mark.parametrize(("arm", "n_poses", "cycle", "mode", "seed"), CASES)
def test_selection_equals_brute_force(arm, n_poses, cycle, mode, seed):
    rng = np.random.default_rng(seed)
    robot = _task(arm, [{"xyz": [500, 0, 500], "wpr": [180, 0, 0]}] * 2, cycle, "mixed").robot
    checked = 0
    for _ in range(3):  # random tasks
        poses = _random_poses(robot, n_poses, rng)
        X = np.zeros((8, 6))
        X[:, :2] = rng.uniform(-0.05, 0.05, (8, 2))
        X[:, 5] = rng.uniform(-np.pi, np.pi, 8)
        branch = "mixed"
        if mode == "named":  # a branch that reaches every pose from the first base, so the check has cells
            auto = Evaluator(_task(arm, poses, cycle, "auto")).evaluate_many(X[:1])
            branch = auto.branch[0] or robot.branch_names[0]
        task = _task(arm, poses, cycle, branch)
        ev = Evaluator(task)
        got = ev.evaluate_many(X, branch=branch).time
        for m in range(len(X)):
            want = _brute_force(task, ev, X[m], branch)
            if np.isinf(want):
                assert np.isinf(got[m])
                continue
            checked += 1
            assert got[m] == pytest.approx(want, rel=1e-12), f"{arm} {branch} base {X[m]}"
            one = ev.evaluate(X[m], branch=branch)  # the single-base path agrees
            assert one.time == pytest.approx(want, rel=1e-12)
    assert checked >= 6  # the random tasks must exercise reachable bases


def test_winding_cycle_is_found():
    """A UR5 cycle where the bound's slots wind a joint: the exact choice is faster than those slots."""
    rng = np.random.default_rng(0)
    robot = _task("ur5", [{"xyz": [500, 0, 500], "wpr": [180, 0, 0]}] * 2, True, "mixed").robot
    lowered = 0
    for _ in range(4):
        task = _task("ur5", _random_poses(robot, 3, rng), True, "mixed")
        X = np.zeros((30, 6))
        X[:, :2] = rng.uniform(-0.2, 0.2, (30, 2))
        X[:, 5] = rng.uniform(-np.pi, np.pi, 30)
        exact = Evaluator(task).evaluate_many(X).time
        from robot_placement.evaluation import evaluator

        keep = evaluator.exact_mixed
        evaluator.exact_mixed = lambda c, tm, moves, mask, labels, costs, sel: sel
        try:
            bound_slots = Evaluator(task).evaluate_many(X).time
        finally:
            evaluator.exact_mixed = keep
        ok = np.isfinite(exact)
        assert np.all(exact[ok] <= bound_slots[ok] * (1 + 1e-12))
        lowered += int(np.sum(exact[ok] < bound_slots[ok] * (1 - 1e-9)))
    assert lowered > 0  # the case of the issue occurs on these tasks, so the tests above cover it
