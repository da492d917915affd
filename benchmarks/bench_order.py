"""Benchmark: ``order: free`` against the listed order, in one process.

Run ``python benchmarks/bench_order.py`` (a few minutes on 2 cores). Three parts:

1. time per evaluation of a spot-weld task (welds on three seams, listed by x across them, as a
   drawing numbers them; a UR10 on one branch) at 10, 30 and 100 poses: the free order (Held-Karp
   at 10, LKH-3 above) and the listed order, their ratio, the order's solver and gap and the time it
   saves; the best of three runs of each side, the load average (os.getloadavg) beside each line;
2. the five CoBRA BPO24 tasks (../shared/benchmarks/cobra-bpo24; goals as UR10 tool0 poses, the
   obstacles ignored): the free order at the listed order's best grid base, the base optimized for
   the listed order then the order solved there, and the base and the order together;
3. the same for the 60-pose spot-weld task.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

import robot_placement as rp
from robot_placement.order import VisitOrder
from robot_placement.poses import pose_from_vector

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
# the CoBRA task and the grid start exactly as the tests build them
from tests.optimize.test_order_optimize import UR10_ACCEL, cobra_task, initial_base  # noqa: E402

REPEATS = 3
COBRA = Path(__file__).resolve().parents[1] / "tests" / "data" / "cobra"  # copies of ../shared/benchmarks/cobra-bpo24


def load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def spot_weld_task(n: int) -> rp.Task:
    """n spot welds on three seams of a part 0.45-0.95 m in front of a floor UR10, listed by x across the seams."""
    spots = []
    seams = ((-0.35, 0.25, 10.0), (0.0, 0.32, 0.0), (0.35, 0.25, -10.0))
    for k in range(n):
        seam, i, per = k % 3, k // 3, (n + 2 - k % 3) // 3
        y, z, tilt = seams[seam]
        f = i / max(per - 1, 1)
        x_b = np.array([0.45 + 0.5 * f, y, z, np.deg2rad(180 + tilt), 0.0, np.deg2rad(30.0 * f - 15.0)])
        spots.append(pose_from_vector(x_b))
    return rp.Task(
        robot=rp.load_robot("ur10"),
        poses=tuple(spots),
        time_model=rp.PaperTimeModel(UR10_ACCEL),
        branch="sn-ep-wp",
        free=("x", "y"),
        bounds={"x": (-0.4, 0.4), "y": (-0.4, 0.4)},
        name=f"spot weld {n}",
        visit_order=VisitOrder(),
    )


def best_of(f, repeats: int = REPEATS) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _near(evaluator, x: np.ndarray):
    """A new base within 0.1 mm of x (x, y) each call: an evaluator keeps no result between bases."""
    rng = np.random.default_rng(0)
    return lambda: evaluator.evaluate(x + rng.normal(0, 1e-4, 6) * [1, 1, 0, 0, 0, 0])


def per_evaluation() -> None:
    print("time per evaluation, spot-weld task on one branch (the best of 3 runs each):")
    for n in (10, 30, 100):
        task = spot_weld_task(n)
        free, fixed = rp.Evaluator(task), rp.Evaluator(dataclasses.replace(task, visit_order=None))
        x = np.zeros(6)
        free.evaluate(x)  # compile and warm up
        fixed.evaluate(x)
        t_free, ev = best_of(_near(free, x))
        t_fixed, _ = best_of(_near(fixed, x))
        saved = 100 * (ev.listed_time - ev.time) / ev.listed_time
        print(
            f"  {n:3d} poses: free {1000 * t_free:8.1f} ms  listed {1000 * t_fixed:6.1f} ms"
            f"  ratio {t_free / t_fixed:6.1f}x"
            f"  ({ev.order_solver}, gap {100 * ev.order_gap:.2f} %, {saved:.1f} % saved)  [{load()}]"
        )


def together(task: rp.Task, x0: np.ndarray) -> None:
    fixed = dataclasses.replace(task, visit_order=None)
    t0 = time.perf_counter()
    seq = rp.optimize(fixed, "minimax", base=pose_from_vector(x0))
    then = rp.evaluate(task, seq.base)
    t1 = time.perf_counter()
    joint = rp.optimize(task, "minimax", base=pose_from_vector(x0))
    t2 = time.perf_counter()
    at0 = rp.evaluate(task, pose_from_vector(x0))
    print(
        f"  {task.name:32s} {len(task.poses):3d} poses: at x0 listed {at0.listed_time:7.3f} s free {at0.time:7.3f} s | "
        f"listed optimized {seq.optimal.time:7.3f} s, then order {then.time:7.3f} s ({t1 - t0:5.1f} s) | "
        f"together {joint.optimal.time:7.3f} s ({t2 - t1:5.1f} s, gap {100 * joint.optimal.order_gap:.2f} %)"
        f"  {100 * (then.time - joint.optimal.time) / then.time:5.1f} % better  [{load()}]"
    )


def main() -> None:
    per_evaluation()
    print("base and order together against one after the other (minimax from the same base):")
    for path in sorted(COBRA.glob("*.json")):
        task = cobra_task(path)
        together(task, initial_base(task))
    together(spot_weld_task(60), np.zeros(6))


if __name__ == "__main__":
    main()
