"""One base of a long ``mixed`` program: the kernel's choice (evaluation/long_mixed.py) against the numpy path.

For the mixed rows of benchmarks/bench_scale.py (S-800 and UR10, open and cyclic, 100 poses by default), the CPU
time of ``Evaluator.evaluate(x, gradient=True, branch="mixed")`` at a few bases about the task's base, with the
kernel's choice and on the numpy path (``ROBOT_PLACEMENT_COMPILED=0``), in one process, one after the other; the
largest difference of the times and gradients, and whether the configurations are the same bit for bit. The
load average (os.getloadavg()) is printed beside each row. The kernel's first call (its load from numba's disk
cache, or its compilation) is made before the figures.

    python benchmarks/bench_long_mixed.py [--poses 100] [--bases 4]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "optimize"))

from scale_tasks import scale_task  # noqa: E402

from robot_placement.evaluation.evaluator import COMPILED_ENV, Evaluator  # noqa: E402
from robot_placement.poses import vector_from_pose  # noqa: E402


def load() -> str:
    return "load " + " ".join(f"{v:.1f}" for v in os.getloadavg())


def numpy_evaluator(task) -> Evaluator:
    os.environ[COMPILED_ENV] = "0"
    try:
        ev = Evaluator(task)
        assert not ev._long_mixed().applies
    finally:
        del os.environ[COMPILED_ENV]
    return ev


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100)
    ap.add_argument("--bases", type=int, default=4)
    args = ap.parse_args()
    print(f"one base of a long mixed program, evaluate(gradient=True), CPU per base [ms]; {os.cpu_count()} cores")
    for robot, cycle in (("s800", False), ("s800", True), ("ur10", False), ("ur10", True)):
        task = scale_task(robot, args.poses, cycle, "mixed")
        ev, ref = Evaluator(task), numpy_evaluator(task)
        assert ev._long_mixed().applies
        rng = np.random.default_rng(0)
        X = np.tile(vector_from_pose(task.base), (args.bases, 1))
        X[:, :2] += rng.uniform(-0.05, 0.05, (args.bases, 2))
        ev.evaluate(X[0], branch="mixed")  # the kernel's first call
        t_k = t_n = 0.0
        dt = dg = 0.0
        same = True
        for x in X:
            c = time.process_time()
            a = ev.evaluate(x, gradient=True, branch="mixed")
            t_k += time.process_time() - c
            c = time.process_time()
            b = ref.evaluate(x, gradient=True, branch="mixed")
            t_n += time.process_time() - c
            dt = max(dt, abs(a.time - b.time))
            dg = max(dg, float(np.max(np.abs(a.gradient - b.gradient))))
            same &= bool(np.array_equal(a.q, b.q)) and a.pose_branches == b.pose_branches
        n = len(X)
        print(
            f"{task.name:<30} kernel {1e3 * t_k / n:8.1f}  numpy {1e3 * t_n / n:8.1f}  numpy/kernel {t_n / t_k:6.1f}x"
            f"  |dt| {dt:.1e} s  |dgrad| {dg:.1e}  same q and branches: {same}  {load()}",
            flush=True,
        )


if __name__ == "__main__":
    main()
