"""The Panda's q7 optimized per pose (evaluation/redundancy.py on ik/panda.py) against a brute force over q7."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.evaluation import targets_in_base
from robot_placement.ik.panda import solve_panda_at

ACCEL = np.deg2rad([150.0, 75.0, 100.0, 125.0, 150.0, 200.0, 200.0])  # [rad/s^2]


@pytest.fixture(scope="module")
def task():
    robot = rp.load_robot("panda")
    assert np.allclose(robot.C, np.eye(7))  # controller angles are the URDF ones: the brute force uses u
    q = np.deg2rad([[0, -30, 0, -120, 0, 90, 45], [40, 0, 0, -100, 0, 100, 45], [-40, 10, 0, -90, 0, 100, 45]])
    poses = tuple(robot.tip_pose(u) for u in q)
    return rp.Task(robot=robot, poses=poses, time_model=rp.PaperTimeModel(ACCEL), name="panda3")


def _time(qa, qb):
    """Paper move time (eq. 1-2) [s] between configurations (..., 7), written out."""
    return (2.0 * np.sqrt(np.abs(qb - qa) / ACCEL)).max(axis=-1)


def _states(robot, R, p, q7):
    """In-limit solutions of one pose at joint-7 values q7 (G,): configurations (K, 7), q7 index and family (K,)."""
    u, ok = solve_panda_at(robot.ik.params, R, p, q7[:, None], np.arange(8)[None, :])  # (G, 8, 7)
    ok &= np.all((u >= robot.urdf_lower) & (u <= robot.urdf_upper), axis=-1)
    g, f = np.nonzero(ok)
    return u[g, f], g, f


def _brute_force(robot, R, p, width: float = 0.1) -> float:
    """The least time of the open 3-pose task over every family and q7 [s]: a 1-degree grid of q7 per pose, then
    around the best sequences, product grids of 21 values per pose zoomed 10x four times."""
    lo, hi = robot.urdf_lower[6], robot.urdf_upper[6]
    grid = np.linspace(lo, hi, int(np.ceil(np.rad2deg(hi - lo))) + 1)
    S = [_states(robot, R[k], p[k], grid) for k in range(3)]
    C1, C2 = _time(S[0][0][:, None], S[1][0][None]), _time(S[1][0][:, None], S[2][0][None])
    through = C1.min(axis=0) + C2.min(axis=1)  # best sequence through each state of pose 2
    best = np.inf
    for s2 in np.argsort(through)[:6]:
        s1, s3 = int(np.argmin(C1[:, s2])), int(np.argmin(C2[s2]))
        psi = np.array([grid[S[0][1][s1]], grid[S[1][1][s2]], grid[S[2][1][s3]]])
        fam = np.array([S[0][2][s1], S[1][2][s2], S[2][2][s3]])
        h = width
        for _ in range(5):
            trial = np.clip(psi[:, None] + np.linspace(-h, h, 21)[None, :], lo, hi)  # (3, 21)
            u, ok = solve_panda_at(robot.ik.params, R[:, None], p[:, None], trial, fam[:, None])  # (3, 21, 7)
            ok &= np.all((u >= robot.urdf_lower) & (u <= robot.urdf_upper), axis=-1)
            t = _time(u[0][:, None, None], u[1][None, :, None]) + _time(u[1][None, :, None], u[2][None, None, :])
            t = np.where(ok[0][:, None, None] & ok[1][None, :, None] & ok[2][None, None, :], t, np.inf)
            i, j, k = np.unravel_index(np.argmin(t), t.shape)
            psi = np.array([trial[0, i], trial[1, j], trial[2, k]])
            best = min(best, float(t[i, j, k]))
            h /= 10.0
    return best


def _bases() -> np.ndarray:
    """The task's base and 5 random ones (x, y in +-0.1 m, yaw in +-0.5 rad), shape (6, 6)."""
    rng = np.random.default_rng(0)
    X = np.zeros((6, 6))
    X[1:, 0], X[1:, 1], X[1:, 5] = rng.uniform(-0.1, 0.1, 5), rng.uniform(-0.1, 0.1, 5), rng.uniform(-0.5, 0.5, 5)
    return X


@pytest.fixture(scope="module")
def evaluated(task):
    ev = rp.Evaluator(task)
    return {i: ev.evaluate(_bases()[i], branch="mixed") for i in CASES}


CASES = (0, 1, 3, 4)


@pytest.mark.parametrize("i", CASES)
def test_evaluate_is_the_brute_force_over_q7(task, evaluated, i):
    """At fixed bases the evaluated time is the least over every pose's family and q7 (not above the brute force's
    grid optimum by more than 1e-6 of it, and not below by more than its resolution), reached by in-limit
    configurations that FK puts on the poses."""
    robot = task.robot
    x = _bases()[i]
    R, p = targets_in_base(task, x[None])
    ref = _brute_force(robot, R[0], p[0])
    time, q = evaluated[i].time, evaluated[i].q
    assert evaluated[i].ik == "panda"
    assert time <= ref * (1.0 + 1e-6)
    assert time >= ref * (1.0 - 1e-3)  # the brute force is a grid: an upper bound of the least time
    # the configurations: on the poses, in the limits, at the reported q7, and their time is the one reported
    for k in range(3):
        T = robot.tip_pose(q[k])
        assert np.linalg.norm(T.translation - p[0, k]) <= 1e-9 * robot.chain.reach
        assert np.linalg.norm(pin.log3(T.rotation.T @ R[0, k])) <= 1e-9
    assert np.all((q >= robot.urdf_lower - 1e-12) & (q <= robot.urdf_upper + 1e-12))
    assert np.allclose(evaluated[i].arm_angles, q[:, 6])
    assert time == pytest.approx(_time(q[0], q[1]) + _time(q[1], q[2]), rel=1e-12)


def test_branch_labels_name_the_families(task):
    """At one q7 the 8 solutions of a pose carry the 8 branch names; a named branch keeps its label at every pose."""
    robot = task.robot
    R, p = targets_in_base(task, np.zeros((1, 6)))
    u, ok, f = robot.ik.solve_at(R[0], p[0], np.full(3, 0.5))
    labels = robot.branch_index(u, f)
    for k in range(3):
        assert len(set(labels[k][ok[k]].tolist())) == int(ok[k].sum()) >= 2
    # a named branch: every pose on it, and not faster than mixed (mixed may take any branch per pose)
    name = rp.Evaluator(task).evaluate(np.zeros(6), branch="auto").branch
    ev = rp.Evaluator(task).evaluate(np.zeros(6), branch=name)
    assert np.all(robot.branch_index(ev.q) == robot.branch_names.index(name))
    assert ev.time >= rp.Evaluator(task).evaluate(np.zeros(6), branch="mixed").time * (1.0 - 1e-12)


def test_optimize_ends_at_the_brute_force_time_of_its_base(task):
    """minimax on a Panda task (x, y free, mixed): not slower than the start, and its time is the brute force over q7
    at the base it returns."""
    robot = task.robot
    two = rp.Task(
        robot=robot,
        poses=task.poses[:2],
        time_model=task.time_model,
        branch="mixed",
        free=("x", "y"),
        bounds={"x": (-0.05, 0.05), "y": (-0.05, 0.05)},
        name="panda2",
    )
    res = rp.optimize(two, method="minimax", max_iterations=1)
    assert res.optimal.ik == "panda"
    assert res.optimal.time <= res.initial.time
    x = res.optimal.base_vector
    R, p = targets_in_base(two, x[None])
    lo, hi = robot.urdf_lower[6], robot.urdf_upper[6]
    grid = np.linspace(lo, hi, int(np.ceil(np.rad2deg(hi - lo))) + 1)
    (u1, *_), (u2, *_) = (_states(robot, R[0, k], p[0, k], grid) for k in range(2))
    coarse = _time(u1[:, None], u2[None]).min()  # 1-degree grid of both poses' q7: an upper bound
    assert res.optimal.time <= coarse * (1.0 + 1e-6)
    assert res.optimal.time >= coarse * (1.0 - 2e-2)  # the grid's resolution: 1 degree of q7, ~1 %


def _random_base(i: int) -> np.ndarray:
    """Base i of 16 random ones (x, y in +-0.1 m, yaw in +-0.5 rad; seed 7)."""
    rng = np.random.default_rng(7)
    x, y, r = rng.uniform(-0.1, 0.1, 16), rng.uniform(-0.1, 0.1, 16), rng.uniform(-0.5, 0.5, 16)
    return np.array([x[i], y[i], 0.0, 0.0, 0.0, r[i]])


# bases 5 and 8: the pattern search alone ended 1.2 % above the brute force (the finish everywhere closes it);
# base 15: 0.16 % above with one finish of 8 SLSQP iterations (active_set.RESTARTS); base 7: 0.84 % above, the finish
# stopped where pose 2's families 2 and 3 meet at the end of their q7 interval (a double root, joint 5 at pi/2) and the
# descent goes on back in q7 on family 3 (active_set.switch_families)


@pytest.mark.parametrize("i", [5, 8, 7, 15])
def test_evaluate_is_not_above_the_brute_force_at_random_bases(task, i):
    """Away from the fixture's bases too, the evaluated time is within 1e-3 of the brute force's grid optimum."""
    x = _random_base(i)
    R, p = targets_in_base(task, x[None])
    ref = _brute_force(task.robot, R[0], p[0])
    assert rp.Evaluator(task).evaluate(x, branch="mixed").time <= ref * (1.0 + 1e-3)
