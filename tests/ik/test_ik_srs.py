"""SRS closed form (Shimizu et al. 2008) and the optimized redundancy on the KUKA LBR iiwa 14 and Motoman SIA20D.

References are independent of the solver: Pinocchio's forward kinematics of random configurations, the arm
angle computed here from Pinocchio's joint placements, and brute force over dense arm-angle grids.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp

from ..conftest import task_through

VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"
ROBOTS = ("motoman_sia20d", "kuka_lbr_iiwa_14_r820")


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return rp.load_robot(VENDOR / f"{request.param}.urdf")


def _samples(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.urdf_lower, robot.urdf_upper, (n, robot.nv))


def _pin_arm_angle(robot, u):
    """psi from Pinocchio: elbow (joint 4 origin) about shoulder (joint 2 origin) -> wrist (joint 6 origin)."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, u)
    S, E, W = (data.oMi[j].translation for j in (2, 4, 6))
    z1 = data.oMi[1].rotation @ np.array([0.0, 0.0, 1.0])
    v = (W - S) / np.linalg.norm(W - S)
    r = z1 - (z1 @ v) * v
    r /= np.linalg.norm(r)
    return np.arctan2((E - S) @ np.cross(v, r), (E - S) @ r)


def test_detected_as_srs(robot):
    assert robot.ik_name == "srs", robot.ik_note
    assert len(robot.branch_names) == 8
    assert ("Newton" in robot.ik_note) == robot.name.startswith("kuka")


def test_round_trip_at_own_arm_angle(robot):
    U = _samples(robot, 300)
    f = robot.chain.frames(U)
    psi = robot.ik.arm_angles(U)
    u, ok, _ = robot.ik.solve_at(f.tip_R, f.tip_p, psi)
    d = np.abs(np.angle(np.exp(1j * (u - U[:, None, :]))))
    found = (np.all(d < 1e-7, axis=2) & ok).any(axis=1)
    # the iiwa URDF's 0.29 mm offsets: near the stretched elbow the solution may change elbow sign
    regular = np.abs(U[:, 3]) > np.deg2rad(5.0)
    assert found[regular].all(), np.nonzero(regular & ~found)[0]


def test_every_solution_reaches_its_target(robot):
    U = _samples(robot, 40, seed=1)
    f = robot.chain.frames(U)
    sols = robot.ik.solve_many(f.tip_R, f.tip_p)
    assert sols.u.shape == (40, 8 * robot.ik.n_psi, 7)
    assert sols.valid.mean() > 0.9
    for i, s in zip(*np.nonzero(sols.valid), strict=True):
        T = robot.tip_pose(sols.u[i, s])
        assert np.linalg.norm(T.translation - f.tip_p[i]) <= 1e-9 * robot.chain.reach
        assert np.linalg.norm(pin.log3(T.rotation.T @ f.tip_R[i])) <= 1e-9
        assert sols.branch[i, s] == robot.branch_index(sols.u[i, s])


def test_arm_angle_is_the_requested_one():
    robot = rp.load_robot(VENDOR / "motoman_sia20d.urdf")  # exact SRS: joints 2, 4, 6 sit at S, E, W
    U = _samples(robot, 30, seed=2)
    f = robot.chain.frames(U)
    psi = np.random.default_rng(3).uniform(-np.pi, np.pi, 30)
    u, ok, _ = robot.ik.solve_at(f.tip_R, f.tip_p, psi)
    assert ok.mean() > 0.9
    for i, s in zip(*np.nonzero(ok), strict=True):
        assert abs(np.angle(np.exp(1j * (_pin_arm_angle(robot, u[i, s]) - psi[i])))) < 1e-9
    assert np.allclose([_pin_arm_angle(robot, x) for x in U[:5]], robot.ik.arm_angles(U[:5]), atol=1e-12)


def _task(robot, qs_deg, cycle):
    return task_through(robot, np.deg2rad(qs_deg), cycle)


def test_optimized_redundancy_beats_damped_and_matches_brute_force(robot):
    task = _task(robot, [[0, 40, 0, -70, 0, 50, 0], [50, 30, 10, -90, 20, 40, 30]], cycle=False)
    ev = rp.evaluate(task)
    assert ev.arm_angles is not None and ev.arm_angles.shape == (2,)
    assert ev.time <= rp.evaluate(task, ik="damped").time + 1e-12
    # brute force: each family (one branch for both poses) over a 0.5 deg grid of both arm angles
    grid = np.deg2rad(np.arange(-180.0, 180.0, 0.5))
    targets = [pin.SE3(P.rotation, P.translation) for P in task.poses]  # base at the origin
    best = np.inf
    for fam in range(8):
        Q, OK = [], []
        for T in targets:
            R = np.broadcast_to(T.rotation, (len(grid), 3, 3))
            p = np.broadcast_to(T.translation, (len(grid), 3))
            u, ok, _ = robot.ik.solve_at(R, p, grid, np.full(len(grid), fam))
            ok &= np.array([robot.within_limits(x) for x in u])
            ok &= robot.branch_index(u) == robot.branch_index(u[np.argmax(ok)])
            Q.append(u @ robot.C.T)
            OK.append(ok)
        t = task.time_model.joint_times(Q[1][None, :, :] - Q[0][:, None, :]).max(axis=-1)
        t = np.where(OK[0][:, None] & OK[1][None, :], t, np.inf)
        best = min(best, float(t.min()))
    assert ev.time <= best * (1 + 1e-9)
    assert ev.time >= best * (1 - 2e-3)
