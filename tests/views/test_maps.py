"""Time maps and plots."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import robot_placement as rp  # noqa: E402
from robot_placement.cli import main  # noqa: E402
from robot_placement.maps import time_map  # noqa: E402
from robot_placement.optimize import optimize  # noqa: E402
from robot_placement.paper import task_path  # noqa: E402
from robot_placement.plots import plot_convergence, plot_time_map  # noqa: E402


@pytest.fixture(scope="module")
def planar_map():
    task = rp.load_task(task_path("planar2_paper"))
    return task, time_map(task, n=15, limits={"x": (-0.1, 0.25), "y": (-0.15, 0.2)})


def test_map_values_and_reachability(planar_map):
    task, m = planar_map
    assert m.times.shape == (15, 15) and m.branch == "down"
    poses = [p.translation[:2] for p in task.poses]
    for j in range(0, 15, 3):
        for i in range(0, 15, 3):
            base = np.array([m.u[i], m.v[j]])
            # independent: the 2-link arm reaches a point iff its distance is at most l1 + l2 = 0.2 m
            assert m.reachable[j, i] == all(np.linalg.norm(p - base) <= 0.2 for p in poses)
            if m.reachable[j, i]:
                ev = rp.evaluate(task, rp.pose_from_mm_deg([m.u[i] * 1e3, m.v[j] * 1e3, 0]))
                assert m.times[j, i] == pytest.approx(ev.time, abs=1e-9)  # IK reaches 1e-9


def test_map_best_is_no_better_than_the_optimizer(planar_map):
    task, m = planar_map
    t, u, v = m.best
    assert t >= optimize(task, "minimax").optimal.time - 1e-9


def test_map_needs_limits_and_axes():
    task = rp.load_task(task_path("planar2_paper"))
    with pytest.raises(rp.TaskError, match="two different axes"):
        time_map(task, ("x", "x"))
    with pytest.raises(rp.TaskError, match="limits for r"):
        time_map(task, ("x", "r"))


def test_plots(planar_map):
    task, m = planar_map
    r = optimize(task, "minimax")
    fig = plot_time_map(m, r)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "base x [mm]" and ax.get_ylabel() == "base y [mm]"
    line = ax.get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), r.history[:, 0] * 1e3)
    fig2 = plot_convergence(r, optimize(task, "paper"))
    assert len(fig2.axes[0].get_lines()) == 2


def test_cli_map_writes_png(tmp_path, capsys):
    out = tmp_path / "map.png"
    code = main(["map", str(task_path("planar2_paper")), "--n", "9", "--out", str(out)])
    assert code == 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "best grid point" in capsys.readouterr().out
    code = main(["map", str(task_path("planar2_paper")), "--axes", "x,q", "--out", str(out)])
    assert code == 2
