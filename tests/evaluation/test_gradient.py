"""The analytic base gradient (eq. 9-14) against central finite differences of the evaluated time."""

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.objective import Evaluator

from ..conftest import central_differences, ur5_task


class _Kink(ArithmeticError):
    """A step crosses a kink of the max in eq. 2 (the limiting joint changes): no derivative there."""


def fd_gradient(ev: Evaluator, x, branch, h=1e-6):
    """Central differences of the task time (:func:`central_differences`); None across a kink or out of reach."""
    lim = [m.limiting_joint for m in ev.evaluate(x, branch=branch).moves]

    def time(y):
        e = ev.evaluate(y, branch=branch)
        if [m.limiting_joint for m in e.moves] != lim:
            raise _Kink
        return e.time

    try:
        return central_differences(time, x, h)[0]
    except (_Kink, rp.UnreachableError):
        return None


def check_gradient(task, lo, hi, n=50, seed=0):
    ev = Evaluator(task)
    rng = np.random.default_rng(seed)
    errors = []
    tries = 0
    while len(errors) < n:
        tries += 1
        assert tries < 10 * n, "too few reachable base poses: widen or move the sampling box"
        x = lo + rng.random(6) * (hi - lo)
        try:
            e = ev.evaluate(x, gradient=True)
        except rp.UnreachableError:
            continue
        g = fd_gradient(ev, x, e.branch)
        if g is None:
            continue
        assert np.all(np.isfinite(e.gradient))
        errors.append(np.linalg.norm(e.gradient - g) / np.linalg.norm(g))
    return np.array(errors)


def test_planar_gradient(planar_task):
    lo = np.array([-0.05, -0.05, 0, 0, 0, -np.pi])
    hi = np.array([0.10, 0.10, 0, 0, 0, np.pi])
    err = check_gradient(planar_task, lo, hi)
    assert err.max() <= 1e-5, err.max()


def test_s800_gradient(s800_task):
    lo = np.array([-0.5, -0.5, -0.5, -0.3, -0.3, -np.pi])
    err = check_gradient(s800_task, lo, -lo)
    assert err.max() <= 1e-5, err.max()


def test_ur5_gradient(ur5):
    task = ur5_task(ur5, cycle=True)
    lo = np.array([-0.15, -0.15, -0.15, -0.2, -0.2, -0.5])
    err = check_gradient(task, lo, -lo)
    assert err.max() <= 1e-5, err.max()


def test_gradient_units_in_report(s800_task):
    from robot_placement.report import evaluation_to_dict

    ev = rp.evaluate(s800_task, gradient=True)
    d = evaluation_to_dict(ev)["gradient"]
    assert d["x"] == pytest.approx(ev.gradient[0] / 1000, rel=1e-8)
    assert d["p"] == pytest.approx(ev.gradient[4] * np.pi / 180, rel=1e-8)


def test_yaw_does_not_change_a_two_pose_move(s800_task):
    """Base yaw only shifts J1 in both poses: zero gradient, same time."""
    ev = rp.evaluate(s800_task, gradient=True)
    assert abs(ev.gradient[5]) < 1e-12
    turned = rp.evaluate(s800_task, rp.pose_from_mm_deg([0, 0, 0], [0, 0, 25]))
    assert turned.time == pytest.approx(ev.time, rel=1e-12)
