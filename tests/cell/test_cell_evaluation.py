"""Collisions in the evaluation and the optimizers: far obstacles change nothing, returned solutions are free."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot_placement import evaluate, evaluate_many, load_task, optimize
from robot_placement.collision import CollisionError, cell_of
from robot_placement.exceptions import InfeasibleError
from robot_placement.poses import pose_from_vector
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec
from .test_collision import _direct

TASKS = __import__("pathlib").Path(__file__).resolve().parents[2] / "robot_placement" / "tasks"


def _grid(n: int) -> np.ndarray:
    g = np.linspace(-1, 1, n)
    X = np.zeros((n**3, 6))
    X[:, :3] = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return X


@pytest.fixture(scope="module")
def oven():
    return task_from_dict(cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json"))


def test_far_obstacles_give_the_same_numbers_bit_for_bit():
    task = load_task(TASKS / "ur10_ceiling.yaml")
    far = dataclasses.replace(task, obstacles=(dataclasses.replace(_ball(), name="moon"),))
    rng = np.random.default_rng(1)
    X = np.tile(np.array([0, 0, 2.0, math.pi, 0, 0]), (200, 1))
    X[:, :2] += rng.uniform(-0.4, 0.4, (200, 2))
    for branch in ("auto", "mixed"):
        a, b = evaluate_many(task, X, branch=branch), evaluate_many(far, X, branch=branch)
        np.testing.assert_array_equal(a.time, b.time)
        np.testing.assert_array_equal(a.branch, b.branch)
        assert not b.collides.any()
    ea, eb = evaluate(task), evaluate(far)
    assert ea.time == eb.time and np.array_equal(ea.q, eb.q)
    assert eb.collision.free and eb.collision.closest[1] == "moon" and eb.collision.min_clearance > 90


def _ball():
    from robot_placement.obstacles import parse_obstacles

    return parse_obstacles([{"name": "ball", "sphere": {"radius": 100, "xyz": [1e5, 0, 0]}}])[0]


def test_returned_solutions_are_free_and_collisions_are_real(oven):
    """Where the evaluation finds a choice its configurations are free (coal directly); where it says
    'collides', every branch's solution without obstacles collides at some pose (coal directly)."""
    free_task = dataclasses.replace(oven, obstacles=())
    X = _grid(9)
    ev = evaluate_many(oven, X)
    bare = evaluate_many(free_task, X)
    assert ev.collides.any() and ev.reachable.any()
    assert np.all(ev.time[ev.reachable] >= bare.time[ev.reachable])  # never faster than without the cell
    for m in np.nonzero(ev.reachable)[0][:6]:
        e = evaluate(oven, pose_from_vector(X[m]))
        assert e.time == ev.time[m]
        assert not any(_direct(oven, X[m], q) for q in e.q)
    for m in np.nonzero(ev.collides)[0][:4]:
        for b, t in zip(bare.branch_names, bare.branch_times[m], strict=True):
            if np.isfinite(t):
                e = evaluate(dataclasses.replace(free_task, branch=b), pose_from_vector(X[m]))
                assert any(_direct(oven, X[m], q) for q in e.q), (m, b)
        with pytest.raises(CollisionError, match="collides with the base at .* hits 'Obstacle"):
            evaluate(oven, pose_from_vector(X[m]))


def test_global_is_at_or_below_the_best_free_grid_cell(oven):
    X = _grid(9)
    best = evaluate_many(oven, X).time.min()
    assert np.isfinite(best)
    r = optimize(oven, method="global")
    assert r.optimal.time <= best * 1.002
    assert r.optimal.collision.free
    assert not any(_direct(oven, r.optimal.base_vector, q) for q in r.optimal.q)


def test_paths_swept_finely_are_free():
    """With path_step 0.25 deg and a 20 mm clearance no point of the arm moves more than 20 mm between samples
    (6 joints x 0.25 deg x 1.3 m < 2 x 20 mm): a sweep at 0.1 deg with no clearance must be free."""
    spec = cobra_spec(
        COBRA / "bpo24_whitman2020_3g3o_72.json", {"paths": True, "path_step_deg": 0.25, "clearance_mm": 20}
    )
    task = task_from_dict(spec)
    X = _grid(5)
    ev = evaluate_many(task, X)
    found = np.nonzero(ev.reachable)[0]
    assert len(found)  # this grid has free bases with paths checked
    loose = dataclasses.replace(task, collision=dataclasses.replace(task.collision, clearance=0.0))
    for m in found[:1]:
        e = evaluate(task, pose_from_vector(X[m]))
        for i, j in task.moves:
            n = max(int(np.ceil(np.abs(e.q[j] - e.q[i]).max() / math.radians(0.1))), 1)
            for s in np.linspace(0, 1, n + 1):
                assert not _direct(loose, X[m], e.q[i] + s * (e.q[j] - e.q[i]))


def test_no_free_base_is_one_line_naming_the_pair(oven):
    spec = cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json")
    # a wall through every goal: no configuration reaching them is free
    spec["obstacles"] = [
        {"name": "wall", "box": {"size": [4000, 4000, 100], "xyz": [0, 0, -250]}},
    ]
    spec["base"]["bounds"]["z"] = [0, 1000]
    task = task_from_dict(spec)
    with pytest.raises(InfeasibleError, match="no collision-free base: .* hits 'wall'") as e:
        optimize(task, method="global", n_seeds=32)
    assert "\n" not in str(e.value)
    assert cell_of(task) is not None


def test_optimizers_step_around_an_obstacle_at_the_free_optimum():
    """A ball put beside the elbow at the obstacle-free optimum: minimax and paper return a free base (coal directly),
    no faster than the free optimum, and the paper method stops at the boundary instead of crossing it."""
    spec = {
        "robot": "s800",
        "poses": [{"xyz": [1040, 0, 634], "wpr": [160, -90, 19]}, {"xyz": [1616, 0, 789], "wpr": [160, -90, 19]}],
        "base": {"free": ["x", "y", "z"], "bounds": {"x": [-1000, 1000], "y": [-1000, 1000], "z": [0, 1000]}},
    }
    free = optimize(task_from_dict(spec), method="minimax").optimal
    f = free.base.act(task_from_dict(spec).robot.chain.frames(free.q[1]).p[2])
    spec["obstacles"] = [{"name": "ball", "sphere": {"radius": 100, "xyz": (1000 * (f + [0, 0.25, 0])).tolist()}}]
    task = task_from_dict(spec)
    with pytest.raises(CollisionError, match="hits 'ball'"):
        evaluate(task, free.base)
    for method in ("minimax", "paper"):  # global: test_global_is_at_or_below_the_best_free_grid_cell
        ev = optimize(task, method=method, max_iterations=60).optimal
        assert ev.collision.free and ev.time >= free.time * (1 - 1e-9)
        assert not any(_direct(task, ev.base_vector, q) for q in ev.q), method
