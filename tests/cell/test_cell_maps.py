"""Maps in a cell: the points marked "collides" are exactly those where the robot reaches but hits the cell."""

from __future__ import annotations

import dataclasses

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robot_placement import evaluate  # noqa: E402
from robot_placement.collision import CollisionError  # noqa: E402
from robot_placement.exceptions import UnreachableError  # noqa: E402
from robot_placement.maps import time_map  # noqa: E402
from robot_placement.poses import pose_from_vector  # noqa: E402
from robot_placement.task import task_from_dict  # noqa: E402
from robot_placement.views.plots import COLLIDES_GID, plot_limiting_joint_map, plot_time_map  # noqa: E402

from .cobra_tasks import COBRA, cobra_spec  # noqa: E402
from .test_collision import _direct  # noqa: E402

N = 9
Z = -0.5  # the slice of edge_oven_hard_6 with reachable, colliding and unreachable points


@pytest.fixture(scope="module")
def oven_map():
    task = task_from_dict(cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json"))
    base = pose_from_vector(np.array([0.0, 0.0, Z, 0.0, 0.0, 0.0]))
    return task, time_map(task, ("x", "y"), n=N, base=base, branch="auto", progress=False)


def _base(m, i: int, j: int) -> np.ndarray:
    return np.array([m.u[i], m.v[j], Z, 0.0, 0.0, 0.0])


def test_collides_cells_are_those_where_every_solution_hits_the_cell(oven_map):
    task, m = oven_map
    bare = dataclasses.replace(task, obstacles=())
    assert m.collides is not None and m.collides.any() and m.reachable.any() and (~m.reachable & ~m.collides).any()
    assert not (m.collides & m.reachable).any()
    for j in range(N):
        for i in range(N):
            x = _base(m, i, j)
            if m.reachable[j, i]:  # a free solution exists: coal called directly finds its poses free
                e = evaluate(task, pose_from_vector(x))
                assert not any(_direct(task, x, q) for q in e.q)
                assert m.status[j, i] == "reachable"
                continue
            try:  # the evaluation at this single base
                evaluate(task, pose_from_vector(x))
                raise AssertionError(f"({i}, {j}) is unreachable on the map but evaluates")
            except CollisionError:
                assert m.collides[j, i], (i, j)
            except UnreachableError:
                assert not m.collides[j, i], (i, j)
            if m.collides[j, i]:  # and without the cell every branch reaches, but collides (coal directly)
                assert m.status[j, i] == "collides"
                for b in task.robot.branch_names:
                    try:
                        e = evaluate(dataclasses.replace(bare, branch=b), pose_from_vector(x))
                    except UnreachableError:
                        continue
                    assert any(_direct(task, x, q) for q in e.q), (i, j, b)


def _painted(fig) -> np.ndarray:
    [mesh] = [c for ax in fig.axes for c in ax.collections if c.get_gid() == COLLIDES_GID]
    return ~np.ma.getmaskarray(mesh.get_array()).reshape(N, N)


def test_plots_paint_the_colliding_cells_and_say_so(oven_map):
    task, m = oven_map
    for fig in (plot_time_map(m), plot_limiting_joint_map(task, m)):
        np.testing.assert_array_equal(_painted(fig), m.collides)
        ax = fig.axes[0]
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "unreachable" in labels and any(t.startswith("collides") for t in labels)
        assert "amber: collides" in ax.get_title()


def test_a_map_without_a_cell_has_no_collides_colour():
    from robot_placement import load_task
    from robot_placement.paper import task_path

    task = load_task(task_path("planar2_paper"))
    m = time_map(task, n=9, limits={"x": (-0.1, 0.25), "y": (-0.15, 0.2)}, progress=False)
    assert m.collides is None and set(m.status.ravel()) <= {"reachable", "unreachable"}
    fig = plot_time_map(m)
    assert not [c for c in fig.axes[0].collections if c.get_gid() == COLLIDES_GID]
    assert "collides" not in fig.axes[0].get_title()


def test_cli_map_png_says_how_many_collide(tmp_path, capsys):
    import yaml

    from robot_placement.cli import main

    spec = cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json")
    spec["base"]["initial"] = {"xyz": [0.0, 0.0, 1000 * Z], "wpr": [0.0, 0.0, 0.0]}
    path = tmp_path / "oven.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "map.png"
    assert main(["map", str(path), "--n", "9", "--branch", "auto", "--out", str(out)]) == 0
    line = capsys.readouterr().out
    task = task_from_dict(spec)
    m = time_map(task, ("x", "y"), n=9, branch="auto", progress=False)
    assert m.collides.any()
    assert f"{100 * m.collides.mean():.0f} % collide" in line
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
