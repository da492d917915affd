"""Benchmark: the batched evaluation core, as ratios against the damped path in the same process.

Run ``python benchmarks/bench_fast_core.py`` (about a minute on 2 cores). It prints, per task,
the cells per second of ``time_map`` on the robot's own IK (closed form where one fits) and on
the damped IK (``ik="damped"``, the generic path, on a smaller grid of the same box), their
ratio, and the largest time difference between the two on the small grid (both must agree);
then the wall time of ``robot-placement map`` at the paper's resolution (201 x 201, start-up
included) and of the global optimizer on the S-800 box task.

One core: the numbers are for one process; numpy's own threads are left as they are.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import robot_placement as rp
from robot_placement.paper import task_path

ROOT = Path(__file__).resolve().parents[1]
TASKS = (("s800_paper", 201, 9), ("planar2_paper", 401, 31), ("ur5_cycle", 201, 9))


def cells_per_second(task, n: int, ik: str | None) -> tuple[float, rp.TimeMap]:
    """Cells per second of a fresh time map (a new evaluator: no state carried over)."""
    t0 = time.perf_counter()
    m = rp.time_map(task, n=n, ik=ik, progress=False)
    return n * n / (time.perf_counter() - t0), m


def main() -> None:
    print(f"{'task':<16}{'ik':<10}{'grid':>10}{'cells/s':>12}{'damped':>10}{'ratio':>9}{'max |dt| [s]':>14}")
    for name, n_fast, n_damped in TASKS:
        task = rp.load_task(task_path(name))
        rp.time_map(task, n=3, progress=False)  # load and verify the solver once
        fast, _ = cells_per_second(task, n_fast, None)
        slow, m_damped = cells_per_second(task, n_damped, "damped")
        _, m_small = cells_per_second(task, n_damped, None)
        both = m_small.reachable & m_damped.reachable
        same = np.array_equal(m_small.reachable, m_damped.reachable)
        dt = float(np.max(np.abs(m_small.times[both] - m_damped.times[both]), initial=0.0))
        print(
            f"{name:<16}{task.robot.ik_name:<10}{f'{n_fast}x{n_fast}':>10}{fast:>12.0f}{slow:>10.1f}"
            f"{fast / slow:>9.0f}{dt:>14.1e}{'' if same else '  reachability differs!'}"
        )
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "robot_placement.cli", "map", str(task_path("s800_paper")), "--n", "201", "--out",
         str(ROOT / "benchmarks" / "_map201.png")],
        check=True, capture_output=True,
    )  # fmt: skip
    print(f"\nrobot-placement map s800_paper.yaml --n 201: {time.perf_counter() - t0:.2f} s wall (start-up included)")
    (ROOT / "benchmarks" / "_map201.png").unlink(missing_ok=True)
    task = rp.load_task(task_path("s800_paper"))
    rp.optimize(task, "minimax")  # warm-up: solver and seeds
    walls = []
    for _ in range(3):
        r = rp.optimize(task, "global")
        walls.append(r.wall_time_s)
    print(
        f"optimize --method global, S-800 box: {r.optimal.time:.4f} s at "
        f"{np.round(r.base.translation * 1000, 1).tolist()} mm, {r.evaluations} evaluations, "
        f"wall {min(walls):.3f}-{max(walls):.3f} s over 3 runs"
    )


if __name__ == "__main__":
    main()
