"""Loading robots by name and from URDF files."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.robots import data_dir


@pytest.mark.parametrize("name, nv, tip", [("planar2", 2, "tool"), ("s800", 6, "tool0"), ("ur5", 6, "tool0")])
def test_builtin_and_erd(name, nv, tip):
    robot = rp.load_robot(name)
    assert robot.nv == nv and robot.tip == tip
    assert len(robot.branch_names) == (2 if nv == 2 else 8)


def test_panda_is_reduced_to_the_arm():
    robot = rp.load_robot("panda")
    assert robot.nv == 7  # the two finger joints are locked
    assert robot.tip == "panda_hand_tcp"
    u = np.zeros(7)
    u[3] = -1.5
    assert np.isfinite(robot.tip_pose(u).translation).all()


def test_panda_evaluates():
    robot = rp.load_robot("panda")
    u0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    poses = (robot.tip_pose(u0), robot.tip_pose(u0 + np.array([0.3, 0.2, 0.0, 0.3, 0.0, -0.1, 0.0])))
    task = rp.Task(robot=robot, poses=poses, time_model=rp.PaperTimeModel(np.full(7, 3.0)))
    ev = rp.evaluate(task)
    assert ev.ik == "panda" and ev.branch in robot.branch_names and ev.time > 0
    for u, target in zip(ev.q, poses, strict=True):
        assert np.linalg.norm(robot.tip_pose(u).translation - target.translation) < 1e-9


def test_unknown_robot_lists_valid_names():
    with pytest.raises(rp.RobotNotFoundError) as e:
        rp.load_robot("no_such_robot")
    msg = str(e.value)
    assert "planar2" in msg and "s800" in msg and "ur5" in msg and "panda" in msg and ".urdf" in msg


def test_unknown_frame_lists_valid_frames():
    with pytest.raises(rp.FrameNotFoundError) as e:
        rp.load_robot("s800", tip="flange")
    assert "tool0" in str(e.value) and "link3" in str(e.value)
    with pytest.raises(rp.FrameNotFoundError, match="tool0"):
        rp.load_robot("ur5", tip="nope")


def test_urdf_path_with_tip(tmp_path):
    shutil.copy(data_dir() / "planar_2link.urdf", tmp_path / "arm.urdf")
    robot = rp.load_robot(tmp_path / "arm.urdf", tip="link2")
    assert robot.nv == 2 and robot.tip == "link2"
    # without a data file: identity controller map, URDF limits, pose task space
    np.testing.assert_allclose(robot.C, np.eye(2))
    np.testing.assert_allclose(robot.upper, robot.urdf_upper)
    assert robot.task_space == "pose"


def test_missing_urdf_path():
    with pytest.raises(rp.RobotNotFoundError, match="does not exist"):
        rp.load_robot("/nonexistent/robot.urdf")


def test_import_does_not_start_meshcat():
    code = "import sys, robot_placement; assert 'meshcat' not in sys.modules; assert 'matplotlib' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_each_thread_has_its_own_pinocchio_data():
    """FK in one thread does not overwrite another's: each thread gets its own scratch data (and a pickle its own)."""
    import pickle
    import threading

    robot = rp.load_robot("s800")
    rng = np.random.default_rng(3)
    U = rng.uniform(-1.0, 1.0, (200, robot.nv))
    serial = [robot.tip_pose(u).homogeneous for u in U]
    results: dict[int, list] = {}
    barrier = threading.Barrier(2)

    def work(k):
        barrier.wait()
        results[k] = [robot.tip_pose(u).homogeneous for u in U[k::2]]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(2):
        np.testing.assert_array_equal(np.array(results[k]), np.array(serial[k::2]))
    other = []
    t = threading.Thread(target=lambda: other.append(robot.data))
    t.start()
    t.join()
    assert other[0] is not robot.data
    copy = pickle.loads(pickle.dumps(robot))
    np.testing.assert_array_equal(copy.tip_pose(U[0]).homogeneous, serial[0])
