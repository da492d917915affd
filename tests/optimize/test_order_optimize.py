"""Base and order together (order: free) on the CoBRA BPO24 tasks (UR10) and a 60-pose spot-weld task.

The poses are built here from the benchmark JSON (goals xyz_m + quat_xyzw; obstacles ignored). Each task
is solved two ways from the same initial base: the base optimized for the listed order and the order
then solved at that base ("one after the other"), and the base and the order together.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.order import VisitOrder
from robot_placement.poses import pose_from_vector

COBRA = Path(__file__).resolve().parents[1] / "data" / "cobra"  # copies of ../shared/benchmarks/cobra-bpo24
# the two 3-goal tasks here (a few seconds each); benchmarks/bench_order.py runs all five
COBRA_FILES = sorted(COBRA.glob("*_3g3o_*.json")) + sorted(COBRA.glob("*oven*.json")) if COBRA.is_dir() else []
UR10_ACCEL = np.deg2rad([90.0, 90.0, 120.0, 180.0, 180.0, 180.0])  # as the shipped ur10_ceiling task


def cobra_task(path: Path) -> rp.Task:
    """A CoBRA task's goals as tool0 poses of a UR10 on a base free in x y z inside the task's region."""
    spec = json.loads(path.read_text())
    poses = []
    for g in spec["goals"]:
        x, y, z, w = g["quat_xyzw"]
        poses.append(pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.array(g["xyz_m"], float)))
    region = spec["base_region"]
    return rp.Task(
        robot=rp.load_robot("ur10"),
        poses=tuple(poses),
        time_model=rp.PaperTimeModel(UR10_ACCEL),
        free=("x", "y", "z"),
        bounds={d: tuple(region[d]) for d in "xyz"},
        name=spec["name"],
        visit_order=VisitOrder(),
    )


def spot_weld_task(n: int = 60) -> rp.Task:
    """Spot welds on a part: three seams of n/3 spots, listed by x across the seams (as a drawing numbers them).

    The part lies 0.45-0.95 m in front of a floor-mounted UR10; the tool points down, tilted 10 deg
    towards the seam's side, and turns 30 deg about its axis along each seam.
    """
    per = n // 3
    spots = []
    for seam, (y, z, tilt) in enumerate(((-0.35, 0.25, 10.0), (0.0, 0.32, 0.0), (0.35, 0.25, -10.0))):
        for i in range(per):
            x = 0.45 + 0.5 * i / (per - 1)
            yaw = 30.0 * i / (per - 1) - 15.0
            spots.append((x, seam, pose_from_vector(np.array([x, y, z, np.deg2rad(180 + tilt), 0.0, np.deg2rad(yaw)]))))
    spots.sort(key=lambda s: (round(s[0], 6), s[1]))
    return rp.Task(
        robot=rp.load_robot("ur10"),
        poses=tuple(P for _, _, P in spots),
        time_model=rp.PaperTimeModel(UR10_ACCEL),
        branch="sn-ep-wp",
        free=("x", "y"),
        bounds={"x": (-0.4, 0.4), "y": (-0.4, 0.4)},
        name="spot weld",
        visit_order=VisitOrder(),
    )


def initial_base(task: rp.Task) -> np.ndarray:
    """The fastest base of a coarse grid over the bounds for the listed order (a reachable start)."""
    fixed = dataclasses.replace(task, visit_order=None)
    axes = [np.linspace(*task.bounds[d], 7) if d in task.free else [0.0] for d in "xyz"]
    X = np.array([[x, y, z, 0, 0, 0] for x in axes[0] for y in axes[1] for z in axes[2]])
    res = rp.evaluate_many(fixed, X)
    assert res.reachable.any()
    return X[int(np.argmin(res.time))]


def one_after_the_other(task: rp.Task, x0: np.ndarray, max_iterations=None) -> tuple[float, float]:
    """(listed order at its optimized base, free order at that base) [s]."""
    fixed = dataclasses.replace(task, visit_order=None)
    res = rp.optimize(fixed, "minimax", base=pose_from_vector(x0), max_iterations=max_iterations)
    return res.optimal.time, rp.evaluate(task, res.base).time


@pytest.mark.skipif(not COBRA_FILES, reason="the CoBRA benchmark files are not here")
@pytest.mark.parametrize("path", COBRA_FILES, ids=lambda p: p.stem)
def test_cobra_base_and_order_together_beat_one_after_the_other(path):
    task = cobra_task(path)
    x0 = initial_base(task)
    at_x0 = rp.evaluate(task, pose_from_vector(x0))
    assert at_x0.time <= at_x0.listed_time * (1 + 1e-12)  # the free order is never slower than the listed one
    listed_opt, sequential = one_after_the_other(task, x0)
    assert sequential <= listed_opt * (1 + 1e-12)
    joint = rp.optimize(task, "minimax", base=pose_from_vector(x0))
    assert joint.optimal.order is not None and joint.optimal.order_gap == 0.0
    assert joint.optimal.time <= sequential * (1 + 1e-9)
    assert joint.optimal.time <= joint.optimal.listed_time * (1 + 1e-12)


def test_spot_weld_free_order_and_base_and_order_together():
    task = spot_weld_task(60)
    x0 = np.zeros(6)
    ev = rp.evaluate(task, pose_from_vector(x0))
    assert ev.order_solver == "lkh" and 0.0 <= ev.order_gap < 0.5
    assert ev.time < 0.8 * ev.listed_time  # the drawing's numbering zig-zags across the seams
    # 30 SLSQP iterations each way (the full runs, in benchmarks/bench_order.py, take a minute)
    listed_opt, sequential = one_after_the_other(task, x0, max_iterations=30)
    joint = rp.optimize(task, "minimax", base=pose_from_vector(x0), max_iterations=30)
    assert joint.optimal.time <= sequential * (1 + 1e-9)
    assert joint.optimal.time <= joint.optimal.listed_time
    print(
        f"spot weld: listed {ev.listed_time:.3f} s, free {ev.time:.3f} s (gap {ev.order_gap:.3%}); "
        f"listed optimized {listed_opt:.3f} s, then order {sequential:.3f} s, together {joint.optimal.time:.3f} s"
    )


def test_paper_descent_follows_the_free_order_time(tmp_path):
    """paper: every step's time is the free-order time at its base (the order solved again there)."""
    from ..evaluation.test_free_order import write_task

    task = rp.load_task(write_task(tmp_path / "free.yaml", "order: free\nbase:\n  free: [x, y]\n"))
    res = rp.optimize(task, "paper", max_iterations=15)
    assert res.optimal.time <= res.initial.time
    evaluator = rp.Evaluator(task)
    for x, t in zip(res.history[-3:], res.history_times[-3:], strict=True):
        assert evaluator.evaluate(x).time == pytest.approx(t, rel=1e-12)
    assert res.optimal.order is not None and res.optimal.time <= res.optimal.listed_time * (1 + 1e-12)
