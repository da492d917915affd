"""Time models (robot_placement.timing): cross-checks between kinds, derivatives against finite differences,
ruckig against its own synchronized runs, trajectories within their limits, and each kind through
evaluate, optimize and the task file."""

import dataclasses
import functools

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.exceptions import TaskError
from robot_placement.objective import Evaluator
from robot_placement.paper import MEASURED, measured_predictions, task_path
from robot_placement.task import task_from_dict
from robot_placement.timing import (
    FanucTimeModel,
    PaperTimeModel,
    RuckigTimeModel,
    TrapezoidTimeModel,
    make_time_model,
)
from robot_placement.timing.ruckig_model import jerk_motion, jerk_time

from ..conftest import central_differences as central_fd

A = np.deg2rad([80.0, 70.0, 90.0, 150.0, 160.0, 200.0])  # rad/s^2
V = np.deg2rad([40.0, 30.0, 35.0, 120.0, 100.0, 150.0])  # rad/s: reached by moves above ~20 deg
J = np.deg2rad([400.0, 300.0, 500.0, 1500.0, 1200.0, 2000.0])  # rad/s^3
S800_V = np.deg2rad([100, 90, 90, 200, 200, 240])


def models():
    """One model of each kind with limits that bind on moves of a few tens of degrees."""
    return {
        "paper": PaperTimeModel(A),
        "trapezoid": TrapezoidTimeModel(A, V),
        "fanuc": FanucTimeModel(A, V, np.full(6, 0.1), np.full(6, 0.8)),
        "ruckig": RuckigTimeModel(A, V, J),
    }


@functools.cache
def load(name):
    """A shipped task, loaded once (tasks are frozen; tests replace their time model)."""
    return rp.load_task(task_path(name))


def sample_dq(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return np.deg2rad(rng.uniform(-60, 60, size=(n, 6)))


# -- cross-checks ---------------------------------------------------------------------------------


def test_trapezoid_with_huge_velocities_is_the_paper_model_bitwise():
    dq = np.vstack([sample_dq(200), np.zeros((1, 6))])
    p, t = PaperTimeModel(A), TrapezoidTimeModel(A, np.full(6, 1e150))
    assert np.array_equal(p.joint_times(dq), t.joint_times(dq))
    np.testing.assert_allclose(t.joint_time_slopes(dq), p.joint_time_slopes(dq), rtol=1e-15, atol=0)
    tau = np.linspace(0, 3, 31)
    np.testing.assert_allclose(t.joint_motion(tau), p.joint_motion(tau), rtol=1e-15, atol=0)


def test_trapezoid_with_huge_velocities_times_the_s800_task_as_the_paper():
    task = load("s800_paper")
    fast = dataclasses.replace(task, time_model=TrapezoidTimeModel(task.time_model.accel, np.full(6, 1e150)))
    assert rp.evaluate(fast).time == rp.evaluate(task).time


def test_ruckig_with_huge_jerk_is_the_trapezoid():
    dq = sample_dq(100)
    err = np.abs(RuckigTimeModel(A, V, np.full(6, 1e9)).joint_times(dq) - TrapezoidTimeModel(A, V).joint_times(dq))
    assert err.max() <= 1e-6, err.max()


def test_fanuc_without_filter_and_acceleration_time_is_the_trapezoid():
    dq = sample_dq(100)
    f, t = FanucTimeModel(A, V, np.zeros(6), np.zeros(6)), TrapezoidTimeModel(A, V)
    assert np.array_equal(f.joint_times(dq), t.joint_times(dq))
    assert f.move_overhead_s == 0.0
    assert np.array_equal(f.joint_time_slopes(dq), t.joint_time_slopes(dq))


def test_fanuc_minimum_acceleration_time_and_filter():
    f = FanucTimeModel(A, V, np.full(6, 0.1), np.full(6, 0.8))
    np.testing.assert_allclose(f.effective_accel, np.minimum(A, V / 0.8))
    dq = sample_dq(10)
    t, times, lim = f.move_time(dq[0])
    assert t == pytest.approx(TrapezoidTimeModel(f.effective_accel, V).joint_times(dq[0]).max() + 0.1, abs=1e-15)


def test_ruckig_synchronized_duration_is_the_max_of_single_dof_runs():
    m = RuckigTimeModel(A, V, J)
    dq = sample_dq(30, seed=3)
    err = [abs(m.synchronized_duration(d) - m.joint_times(d).max()) for d in dq]
    assert max(err) <= 1e-9, max(err)


@pytest.mark.parametrize("v_factor", [1.0, 0.1, 100.0])  # a^2/j < v (typical), > v, v never reached
def test_ruckig_closed_forms_match_ruckig(v_factor):
    m = RuckigTimeModel(A, V * v_factor, J)
    d = np.abs(sample_dq(200, seed=4)) * 1.5
    t = m.joint_times(d)
    assert np.abs(jerk_time(d, m.velocity, m.accel, m.jerk) - t).max() <= 1e-12
    back = np.einsum("kii->ki", jerk_motion(t, m.velocity, m.accel, m.jerk)[0])
    assert np.abs(back - d).max() <= 1e-10


def test_joint_motion_inverts_joint_times():
    for kind, m in models().items():
        tau = np.linspace(0.0, 3.0, 61)
        d = m.joint_motion(tau)  # (61, 6)
        t = np.array([m.joint_times(row) for row in d])
        np.testing.assert_allclose(t, np.broadcast_to(tau[:, None], t.shape), atol=1e-9, err_msg=kind)


# -- derivatives against central differences -------------------------------------------------------


@pytest.mark.parametrize("kind", ["paper", "trapezoid", "fanuc", "ruckig"])
def test_joint_time_slopes_match_finite_differences(kind):
    m = models()[kind]
    worst = 0.0
    for dq in sample_dq(25, seed=1):
        fd = np.diag(central_fd(m.joint_times, dq, 1e-6))
        an = m.joint_time_slopes(dq)
        worst = max(worst, np.max(np.abs(an - fd) / np.abs(fd)))
    assert worst <= 1e-5, worst
    assert np.all(m.joint_time_slopes(np.zeros(6)) == 0.0)


@pytest.mark.parametrize("kind", ["paper", "trapezoid", "fanuc", "ruckig"])
def test_joint_motion_slope_matches_finite_differences(kind):
    m = models()[kind]
    tau = np.linspace(0.05, 3.0, 40) + 1e-3 * np.pi  # off the regime boundaries
    fd = np.array([central_fd(lambda x: m.joint_motion(x[0]), [t], 1e-7)[:, 0] for t in tau])
    np.testing.assert_allclose(m.joint_motion_slope(tau), fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("kind", ["paper", "trapezoid", "fanuc", "ruckig"])
def test_base_gradient_matches_finite_differences(kind):
    task = load("s800_paper")
    tm = {**models(), "fanuc": FanucTimeModel(task.time_model.accel, V, np.full(6, 0.1), np.full(6, 0.8))}[kind]
    ev = Evaluator(dataclasses.replace(task, time_model=tm))
    rng = np.random.default_rng(2)
    errors = []
    while len(errors) < 4:
        x = np.concatenate([rng.uniform(-0.3, 0.3, 3), np.zeros(3)])
        try:
            e = ev.evaluate(x, gradient=True)
        except rp.UnreachableError:
            continue
        lim = [m.limiting_joint for m in e.moves]

        def time(y, e=e, lim=lim):
            out = ev.evaluate(y, branch=e.branch)
            if [m.limiting_joint for m in out.moves] != lim:
                raise ArithmeticError  # a kink of the max between y and x
            return out.time

        try:
            fd = central_fd(time, x, 1e-6)[0]
        except (ArithmeticError, rp.UnreachableError):
            continue
        errors.append(np.linalg.norm(e.gradient - fd) / np.linalg.norm(fd))
    assert max(errors) <= 1e-4, errors


# -- trajectories ------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["paper", "trapezoid", "fanuc", "ruckig"])
def test_trajectory_ends_and_limits(kind):
    m = models()[kind]
    for dq in sample_dq(4, seed=5):
        q0 = np.deg2rad(np.arange(6.0))
        q1 = q0 + dq
        T, _, _ = m.move_time(dq)
        t = np.linspace(0.0, T, 4001)
        q = m.trajectory(q0, q1, t)
        np.testing.assert_allclose(q[0], q0, atol=1e-12)
        np.testing.assert_allclose(q[-1], q1, atol=1e-9)
        np.testing.assert_allclose(m.trajectory(q0, q1, [T + 1.0])[0], q1, atol=1e-9)
        dt = t[1] - t[0]
        v = np.diff(q, axis=0) / dt
        a = np.diff(v, axis=0) / dt
        vmax = getattr(m, "velocity", np.full(6, np.inf))
        assert np.all(np.abs(v) <= vmax * (1 + 1e-6) + 1e-9), kind
        assert np.all(np.abs(a) <= m.accel * (1 + 1e-3) + 1e-6), kind  # sampled: the kinks round off


def test_paper_trajectory_is_bang_bang_of_the_slowest():
    m = PaperTimeModel(A)
    dq = sample_dq(1)[0]
    T, _, i = m.move_time(dq)
    q = m.trajectory(np.zeros(6), dq, [T / 2])[0]
    np.testing.assert_allclose(q, dq / 2, atol=1e-15)


def test_plot_joint_profiles(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from robot_placement.plots import plot_joint_profiles

    task = load("s800_fanuc")
    fig = plot_joint_profiles(rp.evaluate(task))
    fig.savefig(tmp_path / "profiles.png")
    assert (tmp_path / "profiles.png").stat().st_size > 0


# -- through the package ------------------------------------------------------------------------------


def variant(task, kind):
    """The task with a model of ``kind`` whose velocities bind (S-800: 40 deg/s; UR5: 60 deg/s)."""
    a, nv = task.time_model.accel, task.robot.nv
    v = np.full(nv, np.deg2rad(40.0 if task.robot.name == "s800" else 60.0))
    kw = {} if kind == "paper" else {"velocity": v}
    if kind == "ruckig":
        kw["jerk"] = 5.0 * a
    if kind == "fanuc":
        kw.update(filter_s=0.1, min_accel_time_s=0.6)
    return dataclasses.replace(task, time_model=make_time_model(kind, a, nv, **kw))


@pytest.mark.parametrize("kind", ["paper", "trapezoid", "fanuc", "ruckig"])
def test_task_time_is_the_sum_of_moves_with_overhead(kind):
    task = variant(load("ur5_cycle"), kind)
    tm = task.time_model
    e = rp.evaluate(task)
    qc = e.q_controller
    expect = sum(tm.joint_times(qc[j] - qc[i]).max() + tm.move_overhead_s for i, j in task.moves)
    assert e.time == pytest.approx(expect, abs=1e-12)
    assert e.time == pytest.approx(sum(m.time for m in e.moves), abs=1e-12)
    many = rp.evaluate_many(task, [e.base_vector])
    assert many.time[0] == pytest.approx(e.time, abs=1e-12)
    np.testing.assert_allclose(many.move_times[0], [m.time for m in e.moves], atol=1e-12)


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle"])
@pytest.mark.parametrize("kind", ["paper", "trapezoid", "fanuc", "ruckig"])
def test_minimax_beats_the_initial_base(name, kind):
    task = variant(load(name), kind)
    r = rp.optimize(task, "minimax")
    assert r.optimal.time < r.initial.time * 0.99, (r.initial.time, r.optimal.time)


@pytest.mark.parametrize("kind", ["trapezoid", "fanuc", "ruckig"])
def test_paper_and_global_methods_beat_the_initial_base(kind):
    task = variant(load("s800_paper"), kind)
    r = rp.optimize(task, "paper", max_iterations=100)  # eq. 7 steps on t / t0: ~1 % per 20 steps here
    assert r.optimal.time < r.initial.time * 0.99
    g = rp.optimize(task, "global", n_seeds=32, polish_per_branch=1)
    assert g.optimal.time < g.initial.time * 0.99


def test_minimax_paper_result_unchanged():
    r = rp.optimize(load("s800_paper"), "minimax")
    assert r.optimal.time == pytest.approx(0.9877, abs=6e-5)
    np.testing.assert_allclose(rp.poses.pose_to_mm_deg(r.base)[0], [357.1, -423.2, 754.7], atol=0.06)


def test_time_map_with_fanuc_includes_the_filter():
    task = load("s800_fanuc")
    m = rp.time_map(task, axes=("x", "y"), n=3, limits={"x": (-0.1, 0.1), "y": (-0.1, 0.1)})
    ok = np.isfinite(m.times)
    assert ok.any() and np.all(m.times[ok] > 0.1)


# -- task files -----------------------------------------------------------------------------------------

GOOD = {
    "robot": "s800",
    "poses": [{"xyz": [1040, 0, 634], "wpr": [160, -90, 19]}, {"xyz": [1616, 0, 789], "wpr": [160, -90, 19]}],
}


def task_with(**tm):
    return task_from_dict({**GOOD, "time_model": tm})


def test_task_file_kinds_and_defaults():
    t = task_with(kind="trapezoid", accel=80)
    assert isinstance(t.time_model, TrapezoidTimeModel)
    np.testing.assert_allclose(t.time_model.velocity, t.robot.model.velocityLimit)  # URDF: 180 deg/s
    f = task_with(kind="fanuc", velocity=[100, 90, 90, 200, 200, 240])
    assert f.time_model.move_overhead_s == 0.1 and np.all(f.time_model.min_accel_time_s == 0)
    np.testing.assert_allclose(f.time_model.accel, np.deg2rad(80))  # the data file's accel_deg_s2
    r = task_with(kind="ruckig", jerk=400)
    np.testing.assert_allclose(r.time_model.jerk, np.deg2rad(400))
    ref = load("s800_fanuc").time_model
    np.testing.assert_allclose(ref.velocity, S800_V)


@pytest.mark.parametrize(
    "tm, match",
    [
        ({"kind": "trapezoid", "velocity": [1, 2, 3]}, r"time_model.velocity has 3 values but the robot has 6 joints; "
                                                       r"give 1 or 6 \(deg/s\)"),
        ({"kind": "paper", "velocity": 90}, r"time_model.velocity is not used by kind paper"),
        ({"kind": "ruckig"}, r"needs jerk; give time_model.jerk \(deg/s\^3\)"),
        ({"kind": "fanuc", "filter_s": -1}, r"time_model.filter_s must be finite and >= 0 \(s\)"),
        ({"kind": "trapezoid", "velocity": 0}, r"time_model.velocity must be finite and > 0 \(deg/s\)"),
        ({"kind": "fanuc", "jerk": 5}, r"time_model.jerk is not used by kind fanuc; remove it or use kind ruckig"),
        ({"kind": "bogus"}, r"unknown; use one of paper, trapezoid, fanuc, ruckig"),
        ({"kind": "paper", "speed": 1}, r"unknown key"),
    ],
)  # fmt: skip
def test_task_file_errors(tm, match):
    with pytest.raises(TaskError, match=match):
        task_with(**tm)


def test_measured_predictions():
    rows = measured_predictions()
    assert [r["measured"] for r in rows] == [m.measured_s for m in MEASURED] == [1.456, 1.176]
    assert rows[0]["paper_model"] == pytest.approx(1.547, abs=1e-3)
    assert rows[1]["paper_model"] == pytest.approx(1.102, abs=2e-3)
    for r in rows:
        assert r["model_kind"] == "fanuc" and r["model"] > r["paper_model"]
