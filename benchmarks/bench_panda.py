"""The Panda's closed form (ik/panda.py, q7 optimized per pose) against the damped IK on the shipped panda_floor task.

Run: ``PYTHONPATH=. python benchmarks/bench_panda.py [n] [optimize]``: ``evaluate`` at the task's base (best of 3
each, the closed form first, then ``ik="damped"``, in one process), an n x n ``evaluate_many`` map over +-50 mm
(default 3) and, with a second argument 1, ``optimize`` of the task (its default method). Every figure is printed
with the load average (os.getloadavg(), 1 minute) beside it and the process's CPU time: the machine is shared, and
at a load above its 2 cores the wall time is the CPU time times about load / 2.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

import robot_placement as rp
from robot_placement.paper import task_path


def best_of(f, k: int = 3) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(k):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def cpu_of(f, k: int = 3) -> float:
    """The least CPU time [s] of k calls of f (time.process_time)."""
    best = np.inf
    for _ in range(k):
        t = time.process_time()
        f()
        best = min(best, time.process_time() - t)
    return best


def main(n: int = 3, optimize: int = 0) -> None:
    task = rp.load_task(task_path("panda_floor"))
    print(f"panda_floor: solver {task.robot.ik_name} ({task.robot.ik_note})")
    rp.evaluate(task)  # warm-up
    for ik in (None, "damped"):
        dt, ev = best_of(lambda ik=ik: rp.evaluate(task, ik=ik))
        cpu = cpu_of(lambda ik=ik: rp.evaluate(task, ik=ik))
        q7 = np.round(np.rad2deg(ev.q[:, 6]), 2).tolist()
        print(
            f"evaluate ik={ev.ik}: {1e3 * dt:.0f} ms (CPU {1e3 * cpu:.0f} ms), time {ev.time:.6f} s, q7 {q7} deg "
            f"(load {os.getloadavg()[0]:.1f})"
        )
    xs = np.linspace(-0.05, 0.05, n)
    X = np.zeros((n * n, 6))
    X[:, 0], X[:, 1] = np.repeat(xs, n), np.tile(xs, n)
    for ik in (None, "damped"):
        dt, evs = best_of(lambda ik=ik: rp.evaluate_many(task, X, ik=ik), 1)
        print(
            f"map {n} x {n} ik={evs.ik}: {len(X) / dt:.1f} cells/s, mean time {np.mean(evs.time):.4f} s "
            f"(load {os.getloadavg()[0]:.1f})"
        )

    if optimize:
        t, c = time.perf_counter(), time.process_time()
        res = rp.optimize(task)
        print(
            f"optimize ({res.method}): {time.perf_counter() - t:.1f} s (CPU {time.process_time() - c:.1f} s), "
            f"time {res.optimal.time:.6f} s (load {os.getloadavg()[0]:.1f})"
        )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
