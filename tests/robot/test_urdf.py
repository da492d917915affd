"""The URDF models: generated from their tables, and Pinocchio's kinematics matches the DH table."""

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.robots import data_dir

from ..conftest import ROOT


def dh(theta, d, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


def s800_fk_dh(q_deg):
    """Forward kinematics straight from the issue's DH table (mm, controller angles)."""
    q = np.deg2rad(q_deg)
    rows = [
        (q[0], 0, 250, -90),
        (q[1] - np.pi / 2, 0, 720, 0),
        (-(q[1] + q[2]), 0, 270, -90),
        (-q[3], 900, 0, 90),
        (q[4], 0, 0, -90),
        (-q[5], 200, 0, 0),
    ]
    T = np.eye(4)
    for theta, d, a, alpha in rows:
        T = T @ dh(theta, d, a, np.deg2rad(alpha))
    return T


def test_checked_in_urdfs_match_generator(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "scripts" / "generate_urdf.py"), str(tmp_path)], check=True)
    for name in ("fanuc_s800.urdf", "planar_2link.urdf"):
        assert (tmp_path / name).read_text() == (ROOT / "urdf" / name).read_text(), name


def test_s800_zero_pose(s800):
    M = s800.tip_pose(np.zeros(6))
    np.testing.assert_allclose(M.translation * 1000, [1350, 0, 990], atol=1e-9)
    xyz, wpr = rp.pose_to_mm_deg(M)
    R_expected = pin.rpy.rpyToMatrix(*np.deg2rad([180, -90, 0]))
    np.testing.assert_allclose(M.rotation, R_expected, atol=1e-12)


def test_s800_fk_matches_dh_table(s800):
    rng = np.random.default_rng(1)
    for _ in range(200):
        q_c = rng.uniform(np.rad2deg(s800.lower), np.rad2deg(s800.upper))
        M = s800.tip_pose(s800.from_controller(np.deg2rad(q_c)))
        T = s800_fk_dh(q_c)
        np.testing.assert_allclose(M.translation * 1000, T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(M.rotation, T[:3, :3], atol=1e-12)


def test_s800_controller_map(s800):
    u = np.deg2rad([10, 20, 50, 1, 2, 3])
    np.testing.assert_allclose(np.rad2deg(s800.to_controller(u)), [10, 20, 30, 1, 2, 3])
    np.testing.assert_allclose(s800.from_controller(s800.to_controller(u)), u)
    np.testing.assert_allclose(np.rad2deg(s800.lower), [-180, -60, -132, -360, -125, -360])
    np.testing.assert_allclose(np.rad2deg(s800.upper), [180, 75, 180, 360, 125, 360])


def test_planar_fk_closed_form(planar2):
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 2)
        p = planar2.tip_pose(q).translation
        expected = [0.1 * np.cos(q[0]) + 0.1 * np.cos(q[0] + q[1]), 0.1 * np.sin(q[0]) + 0.1 * np.sin(q[0] + q[1]), 0]
        np.testing.assert_allclose(p, expected, atol=1e-15)
    np.testing.assert_allclose(np.rad2deg(planar2.lower), [-180, -180])


@pytest.mark.parametrize("name", ["fanuc_s800", "planar_2link"])
def test_data_files_beside_urdf(name):
    assert (data_dir() / f"{name}.urdf").is_file()
    assert (data_dir() / f"{name}.yaml").is_file()
