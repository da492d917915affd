"""The report's charts (issue 21): a joint-time heat map that scales, the global method's convergence."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import robot_placement as rp  # noqa: E402
from robot_placement.optimize import optimize  # noqa: E402
from robot_placement.paper import task_path  # noqa: E402
from robot_placement.views.plots import plot_joint_time_heatmap  # noqa: E402


@pytest.fixture(scope="module")
def ur10():
    task = rp.load_task(task_path("ur10_ceiling"))
    return task, optimize(task, "minimax")


def _cells(ax) -> np.ndarray:
    return np.asarray(ax.get_images()[0].get_array())


def test_heat_map_holds_eq1_times_and_marks_the_limiting_joint(ur10):
    task, result = ur10
    fig = plot_joint_time_heatmap(result.initial, result.optimal)
    panels = [a for a in fig.axes if a.get_images()]
    assert len(panels) == 2
    accel = np.deg2rad([90, 90, 120, 180, 180, 180])  # the task file's, deg/s^2
    for ax, ev in zip(panels, (result.initial, result.optimal), strict=True):
        qc = ev.q_controller
        # eq. 1: t_i = 2 sqrt(|dq_i| / a_i) per move, from the joint values alone
        ref = np.array([2 * np.sqrt(np.abs(qc[j] - qc[i]) / accel) for i, j in task.moves])
        np.testing.assert_allclose(_cells(ax), ref, rtol=1e-9, atol=1e-12)
        boxes = sorted((round(p.get_x() + 0.5), round(p.get_y() + 0.5)) for p in ax.patches)
        assert boxes == sorted((int(np.argmax(r)), j) for j, r in enumerate(ref))  # one box per move, the slowest
        fonts = {t.get_fontsize() for t in ax.texts}
        assert fonts == {8}  # the cells are labelled at a readable size


def test_heat_map_grows_with_the_moves(ur10):
    _, result = ur10
    small = plot_joint_time_heatmap(None, result.optimal).get_size_inches()
    many = result.optimal.moves * 8  # 32 moves
    big = plot_joint_time_heatmap(None, _with_moves(result.optimal, many)).get_size_inches()
    assert big[1] > 3 * small[1] and big[0] == pytest.approx(small[0])


def _with_moves(ev, moves):
    import dataclasses

    return dataclasses.replace(ev, moves=tuple(moves))


def test_global_convergence_is_best_time_against_evaluations():
    from scipy.stats import qmc

    from robot_placement.evaluation import evaluate_many
    from robot_placement.poses import MM
    from robot_placement.views.plots import plot_convergence
    from robot_placement.views.report import format_optimization

    task = rp.load_task(task_path("planar2_paper"))
    result = optimize(task, "global")
    c = result.convergence
    assert c.shape[1] == 2 and len(c) >= 3
    assert np.all(np.diff(c[:, 0]) >= 0) and np.all(np.diff(c[:, 1]) <= 0)  # evaluations go up, the best time down
    assert c[-1, 0] <= result.evaluations and c[-1, 1] == pytest.approx(result.optimal.time, rel=1e-9)
    # reference: the best of the Sobol seeds (seed 0, 256 points over the bounds, and the initial base)
    pts = qmc.Sobol(d=2, scramble=True, seed=0).random(256)
    X = np.zeros((257, 6))
    X[1:, :2] = -250 * MM + pts * 500 * MM
    assert c[0, 1] == pytest.approx(np.min(evaluate_many(task, X, branch="down").time), rel=1e-12)
    ax = plot_convergence(result).axes[0]
    assert ax.get_xlabel() == "evaluations"
    assert max(np.max(np.asarray(line.get_xdata())) for line in ax.get_lines()) == result.evaluations
    text = format_optimization(result)
    assert f"{result.iterations} iterations" in ax.get_title() and f"{result.iterations} iterations" in text


def test_pose_table_keeps_the_given_angles():
    from robot_placement.poses import pose_to_mm_deg
    from robot_placement.task import task_from_dict
    from robot_placement.views.html_report import _task_section

    given = [30.0, 90.0, 40.0]  # gimbal lock: w and r about the same axis, many triples are this rotation
    spec = {
        "robot": "s800",
        "poses": [{"xyz": [900, 0, 500], "wpr": given}, {"xyz": [900, 200, 500], "wpr": [180, 0, 180]}],
    }
    task = task_from_dict(spec)
    assert not np.allclose(pose_to_mm_deg(task.poses[0])[1], given)  # the rotation's own triple is another one
    page = _task_section(task)
    first = page.split("<tr>")[2]  # the header, then pose 1
    assert all(f">{v:.2f}<" in first or f">{v:.1f}<" in first or f">{v:g}<" in first for v in given), first
