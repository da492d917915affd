from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.paper import task_path
from robot_placement.poses import pose_to_mm_deg
from robot_placement.task import task_from_dict

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def s800():
    return rp.load_robot("s800")


@pytest.fixture(scope="session")
def planar2():
    return rp.load_robot("planar2")


@pytest.fixture(scope="session")
def ur5():
    return rp.load_robot("ur5")


@pytest.fixture
def s800_task():
    return rp.load_task(task_path("s800_paper"))


@pytest.fixture
def planar_task():
    return rp.load_task(task_path("planar2_paper"))


def ur5_task(robot, cycle=False):
    """A UR5 task whose poses are the tool0 poses of four documented configurations."""
    configs_deg = [(10, -70, 80, -100, -90, 20), (60, -100, 100, -90, -80, 0), (-30, -60, 70, -110, -95, 40)]
    if cycle:
        configs_deg.append((-60, -90, 110, -100, -90, -30))
    poses = tuple(robot.tip_pose(np.deg2rad(c)) for c in configs_deg)
    return rp.Task(
        robot=robot,
        poses=poses,
        time_model=rp.PaperTimeModel(np.deg2rad([120, 120, 150, 200, 200, 200])),
        cycle=cycle,
        name="ur5 documented poses",
    )


ACCEL_7R = [150, 150, 200, 200, 250, 250, 300]  # deg/s^2: the 7-axis test arms' accelerations


def task_through(robot, configurations, cycle: bool, accel=ACCEL_7R):
    """A task (paper time model) whose poses are the robot's tip poses at the configurations [rad], in file units.

    Args:
        robot: a robot loaded from a URDF (the task file names its path).
        configurations: URDF joint values [rad], one per pose.
        accel: joint accelerations [deg/s^2].
    """
    poses = []
    for q in configurations:
        xyz, wpr = pose_to_mm_deg(robot.tip_pose(q))
        poses.append({"xyz": [float(v) for v in xyz], "wpr": [float(v) for v in wpr]})
    spec = {
        "robot": str(robot.urdf_path),
        "poses": poses,
        "cycle": cycle,
        "time_model": {"kind": "paper", "accel": list(accel)},
    }
    return task_from_dict(spec)


def central_differences(f, x, h: float = 1e-6, relative: bool = False) -> np.ndarray:
    """The one finite-difference harness of the tests: ``(f(x + h e_k) - f(x - h e_k)) / 2h`` for every k.

    Args:
        f: x -> values (any shape, flattened); it may raise where a step is unusable (a kink, an
            unreachable pose): the caller decides what that means.
        x: the point, any shape.
        h: the step; with ``relative`` it is ``h * max(1, |x_k|)`` for each coordinate.

    Returns:
        the Jacobian, shape (f(x).size, x.size).
    """
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(x.size):
        step = h * max(1.0, abs(float(x.flat[k]))) if relative else h
        d = np.zeros(x.size)
        d[k] = step
        d = d.reshape(x.shape)
        cols.append((np.ravel(f(x + d)) - np.ravel(f(x - d))) / (2 * step))
    return np.array(cols).T


def assert_jacobian(f, J: np.ndarray, x: np.ndarray, step: float = 1e-6, rel: float = 1e-6) -> None:
    """Check an analytic Jacobian against :func:`central_differences` (steps relative to x).

    Args:
        f: x -> values, shape (n,) -> (m,).
        J: the analytic Jacobian at x, shape (m, n).
        x: the point, shape (n,).
        step: the difference step, relative to max(1, |x_i|) for each coordinate.
        rel: tolerance relative to the Jacobian's own scale (its largest entry, row by row at least).
    """
    J = np.asarray(J, dtype=float)
    fd = central_differences(f, x, step, relative=True)
    scale = np.maximum(np.abs(J).max(axis=1, keepdims=True), np.abs(J).max() * 1e-3) + 1e-300
    err = np.abs(fd - J) / scale
    worst = np.unravel_index(int(np.argmax(err)), err.shape)
    assert err.max() <= rel, f"Jacobian entry {worst}: analytic {J[worst]:.6g}, finite differences {fd[worst]:.6g}"


def sigint_default() -> None:
    """A child's ``preexec_fn``: SIGINT back to its default, so that the child's Python raises KeyboardInterrupt.

    A suite started with SIGINT ignored (a background job of a shell without job control) passes the ignore
    on to its children, and a Python started so never installs its handler: the Ctrl-C tests would test the
    runner, not the code.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
