"""The in-limit windows of q7 narrower than the grid's step (srs_kernel.window_probes) against a dense scan of q7."""

from __future__ import annotations

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation import targets_in_base
from robot_placement.evaluation.redundancy import _compiled_arrays, _with_probes
from robot_placement.ik.panda import solve_panda_at
from robot_placement.ik.solutions import IKSolutions

ACCEL = np.deg2rad([150.0, 75.0, 100.0, 125.0, 150.0, 200.0, 200.0])  # [rad/s^2]


def _narrow_base() -> np.ndarray:
    """The base of test_redundancy_panda.py's narrow-window case (its ``_bases()[4]``), shape (6,)."""
    rng = np.random.default_rng(0)
    X = np.zeros((6, 6))
    X[1:, 0], X[1:, 1], X[1:, 5] = rng.uniform(-0.1, 0.1, 5), rng.uniform(-0.1, 0.1, 5), rng.uniform(-0.5, 0.5, 5)
    return X[4]


@pytest.fixture(scope="module")
def task():
    robot = rp.load_robot("panda")
    q = np.deg2rad([[0, -30, 0, -120, 0, 90, 45], [40, 0, 0, -100, 0, 100, 45], [-40, 10, 0, -90, 0, 100, 45]])
    poses = tuple(robot.tip_pose(u) for u in q)
    return rp.Task(robot=robot, poses=poses, time_model=rp.PaperTimeModel(ACCEL), name="panda3")


def _windows(robot, R, p, n: int = 36001):
    """In-limit intervals of q7 of every family of one pose from n samples over (-pi, pi]: [(family, a, b)] [rad]."""
    q7 = np.linspace(-np.pi, np.pi, n)
    u, ok = solve_panda_at(robot.ik.params, R, p, q7[:, None], np.arange(8)[None, :])
    inside = ok & np.all((u >= robot.urdf_lower) & (u <= robot.urdf_upper), axis=-1)
    out = []
    for f in range(8):
        m = np.concatenate([[0], inside[:, f].astype(int), [0]])
        starts, ends = np.nonzero(np.diff(m) == 1)[0], np.nonzero(np.diff(m) == -1)[0] - 1
        out += [(f, q7[a], q7[b]) for a, b in zip(starts, ends, strict=True)]
    return out


@pytest.mark.parametrize("seed", [None, 0, 1, 2])
def test_every_window_has_a_slot(task, seed):
    """Every in-limit window of the dense scan (wider than its resolution) holds a slot of its family: a grid
    sample or a probe, and every probe is in the limits and solves its pose at its own q7."""
    robot = task.robot
    x = _narrow_base()
    if seed is not None:
        rng = np.random.default_rng(seed)
        x[0], x[1], x[5] = rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.5, 0.5)
    R, p = targets_in_base(task, x[None])
    geo, _, lim, _ = _compiled_arrays(task, robot.ik)
    sols = robot.ik.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3), checked=False)
    G = sols.u.shape[1]
    s = IKSolutions(sols.u.reshape(1, 3, G, 7), sols.valid.reshape(1, 3, G), sols.branch.reshape(1, 3, G), None, False)
    U, OK, Psi, Fam = _with_probes(geo, lim, np.ascontiguousarray(R), np.ascontiguousarray(p), robot.ik.n_psi, s)
    step = 2 * np.pi / 36000
    narrow = 0
    for k in range(3):
        slots = np.nonzero(OK[0, k])[0]
        for f, a, b in _windows(robot, R[0, k], p[0, k]):
            if b - a < 2 * step:
                continue  # below the scan's resolution
            mine = slots[Fam[0, k, slots] == f]
            held = np.any((Psi[0, k, mine] >= a - step) & (Psi[0, k, mine] <= b + step))
            assert held, f"pose {k + 1}, family {f}: window [{np.rad2deg(a):.3f}, {np.rad2deg(b):.3f}] deg has no slot"
            narrow += b - a < 2 * np.pi / robot.ik.n_psi
        probes = slots[slots >= G]
        u, ok = solve_panda_at(robot.ik.params, R[0, k], p[0, k], Psi[0, k, probes], Fam[0, k, probes])
        assert ok.all()
        assert np.allclose(np.angle(np.exp(1j * (u - U[0, k, probes]))), 0.0, atol=1e-12)
        turned = np.where(u < robot.urdf_lower, u + 2 * np.pi, u)
        assert np.all((turned >= robot.urdf_lower - 1e-9) & (turned <= robot.urdf_upper + 1e-9))
    if seed is None:
        assert narrow >= 2  # the case's two windows narrower than a step (1.7 and 0.29 deg)
