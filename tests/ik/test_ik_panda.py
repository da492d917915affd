"""The Panda's closed form (ik/panda.py, He & Liu 2021) against FK and a multi-start damped IK."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.ik.panda import PandaSolver, detect_panda, solve_panda_at
from robot_placement.kinematics import sample_configurations


@pytest.fixture(scope="module")
def panda():
    return rp.load_robot("panda")


def _fk(robot, u):
    """Tip poses of configurations u (n, 7) by Pinocchio itself: rotations (n, 3, 3), positions (n, 3)."""
    data = robot.model.createData()
    R, p = [], []
    for q in u:
        pin.framesForwardKinematics(robot.model, data, q)
        T = data.oMf[robot.tip_id]
        R.append(T.rotation.copy())
        p.append(T.translation.copy())
    return np.array(R), np.array(p)


def test_the_panda_gets_the_closed_form(panda):
    assert panda.ik_name == "panda" and isinstance(panda.ik, PandaSolver)
    assert panda.ik.verify() == ""
    assert len(panda.branch_names) == 8  # shoulder, elbow and wrist roots
    # not SRS: the reason is the elbow offsets, and the SRS detection says so
    with pytest.raises(ValueError, match="elbow"):
        rp.ik.srs.detect_srs(panda.model, panda.tip_id)


def test_round_trip_every_solution_at_every_q7(panda):
    """FK of every returned solution is the target (1e-9 of the reach), its joint 7 is the requested q7."""
    U = sample_configurations(panda.urdf_lower, panda.urdf_upper, 40, 3)
    R, p = _fk(panda, U)
    q7 = np.linspace(-2.8, 2.8, 9)
    u, valid = solve_panda_at(panda.ik.params, R[:, None], p[:, None], q7[None, :])  # (40, 9, 8, 7)
    assert valid.sum() > 40 * 9 * 2
    Rs, ps = _fk(panda, u[valid])
    targets_R = np.broadcast_to(R[:, None, None], valid.shape + (3, 3))[valid]
    targets_p = np.broadcast_to(p[:, None, None], valid.shape + (3,))[valid]
    reach = panda.chain.reach
    assert np.abs(ps - targets_p).max() <= 1e-9 * reach
    rot = np.array([np.linalg.norm(pin.log3(a.T @ b)) for a, b in zip(Rs, targets_R, strict=True)])
    assert rot.max() <= 1e-9
    q7_of = np.broadcast_to(q7[None, :, None], valid.shape)[valid]
    assert np.abs(np.angle(np.exp(1j * (u[valid][:, 6] - q7_of)))).max() <= 1e-12
    # each sampled configuration is among the solutions at its own q7
    back, ok = solve_panda_at(panda.ik.params, R, p, U[:, 6])
    d = np.abs(np.angle(np.exp(1j * (back - U[:, None])))).max(axis=2)
    assert np.all(np.min(np.where(ok, d, np.inf), axis=1) <= 1e-8)


def _damped_at_q7(robot, T, q7: float, starts: np.ndarray) -> list[np.ndarray]:
    """Joints 1-6 solving pose T with joint 7 fixed at q7, from each start (damped least squares); the converged."""
    model, data, tip = robot.model, robot.model.createData(), robot.tip_id
    found = []
    for q in starts:
        q = q.copy()
        q[6] = q7
        for _ in range(200):
            pin.framesForwardKinematics(model, data, q)
            e = pin.log6(data.oMf[tip].inverse() * T).vector
            if np.linalg.norm(e) < 1e-13:
                break
            J = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL)[:, :6]
            lam = 1e-6 + 1e-3 * float(e @ e)
            q[:6] += J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), e)
        pin.framesForwardKinematics(model, data, q)
        if np.linalg.norm(pin.log6(data.oMf[tip].inverse() * T).vector) < 1e-11:
            found.append(q)
    return found


def test_every_damped_solution_at_a_q7_is_an_analytic_one(panda):
    """Completeness: a multi-start damped IK (no joint limits) at fixed q7 finds nothing the closed form lacks."""
    rng = np.random.default_rng(7)
    U = sample_configurations(panda.urdf_lower, panda.urdf_upper, 3, 11)
    R, p = _fk(panda, U)
    n_found = 0
    for k in range(len(U)):
        T = pin.SE3(R[k], p[k])
        q7 = U[k, 6] + 0.3
        starts = rng.uniform(-np.pi, np.pi, (40, 7))
        damped = _damped_at_q7(panda, T, q7, starts)
        assert len(damped) >= 10
        n_found += len(damped)
        sols, ok = solve_panda_at(panda.ik.params, R[k], p[k], q7)
        for q in damped:
            d = np.abs(np.angle(np.exp(1j * (sols[ok] - q)))).max(axis=1)
            assert d.min() <= 1e-6, f"a damped solution {np.round(q, 4)} is not among the analytic ones"
    assert n_found >= 30


def test_detection_rejects_other_shapes(panda):
    """An arm of another shape (the UR5: 6 joints) and a moved wrist are not Panda-like."""
    ur5 = rp.load_robot("ur5")
    with pytest.raises(ValueError, match="7 revolute"):
        detect_panda(ur5.model, ur5.tip_id)
    model = panda.model.copy()
    model.jointPlacements[6].translation += np.array([0.01, 0.0, 0.0])  # axis 6 off axis 5 by 10 mm
    with pytest.raises(ValueError, match="axes 5 and 6"):
        detect_panda(model, panda.tip_id)
