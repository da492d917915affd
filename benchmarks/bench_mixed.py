"""Benchmark: the exact ``mixed`` selection against the bound-only selection it replaced, in one process.

Run ``python benchmarks/bench_mixed.py`` (under a minute on 2 cores). For each shipped task with
more than one branch it maps ``branch: mixed`` on a grid of its box twice in the same process:
with :func:`robot_placement.wraps.exact_mixed` (today's code, exact over every slot sequence and
wrap) and with that pass switched off (the selection before issue 15: the slots of least lane
bound, wrapped exactly for those slots only). It prints the cells per second of both, their
ratio (the best of three alternating runs of each), the share of cells whose time the exact pass
lowered and the largest decrease, and the load average beside each line (a busy machine slows both
sides alike; the ratio is the figure).
"""

from __future__ import annotations

import os
import time

import numpy as np

import robot_placement as rp
from robot_placement.evaluation import evaluator
from robot_placement.paper import task_path

REPEATS = 3  # each side runs this often, alternating with the other; the best rate of each is printed
TASKS = (("s800_paper", 101), ("ur5_cycle", 101), ("ur10_ceiling", 101), ("abb_irb2400_floor", 101))


def _rate(task, n: int, exact: bool) -> tuple[float, np.ndarray]:
    """Cells per second of an n x n ``mixed`` map of the task's box, and its times [s]."""
    keep = evaluator.exact_mixed
    if not exact:
        evaluator.exact_mixed = lambda c, tm, moves, mask, labels, costs, sel: sel
    try:
        t0 = time.perf_counter()
        m = rp.time_map(task, n=n, branch="mixed", progress=False)
        return n * n / (time.perf_counter() - t0), m.times
    finally:
        evaluator.exact_mixed = keep


def main() -> None:
    print(f"{'task':<20}{'cells':>7}{'exact/s':>10}{'bound/s':>10}{'ratio':>7}{'lowered':>9}{'max drop [s]':>14}  load")
    for name, n in TASKS:
        task = rp.load_task(task_path(name))
        if len(task.robot.branch_names) < 2:
            continue
        rp.time_map(task, n=3, branch="mixed", progress=False)  # load and verify the solver once
        runs = [(_rate(task, n, True), _rate(task, n, False)) for _ in range(REPEATS)]  # paired, alternating
        fast_exact, t_exact = max(r[0] for r in runs)
        fast_bound, t_bound = max(r[1] for r in runs)
        ok = np.isfinite(t_exact) & np.isfinite(t_bound)
        drop = t_bound[ok] - t_exact[ok]
        if np.any(drop < -1e-12 * t_bound[ok]):
            print(f"{name}: the exact pass made a cell slower: a bug")
        print(
            f"{name:<20}{n * n:>7}{fast_exact:>10.0f}{fast_bound:>10.0f}{fast_bound / fast_exact:>7.2f}"
            f"{np.mean(drop > 1e-12 * t_bound[ok]) * 100:>8.1f}%{drop.max(initial=0.0):>14.4f}"
            f"  {os.getloadavg()[0]:.2f}"
        )


if __name__ == "__main__":
    main()
