"""Benchmark: one ``rp.evaluate`` (auto, with gradient) of this checkout against another checkout's, in one process.

Run ``python benchmarks/bench_single.py --before /path/to/other/checkout`` (e.g. the main checkout before a
change). The other checkout's package is copied into a temporary folder under the name ``rp_before`` and imported
beside this one (the package's imports are relative, so both live in one interpreter), and for the S-800 paper
task and the UR5 cycle it prints, with the load average:

- both ``rp.evaluate(task, base, gradient=True)`` timed in turn (A B C A B C ...) after a first call of each,
  medians of the CPU time of this thread [us] (a busy machine preempts the benchmark; CPU time is what the call
  costs), and their ratio;
- a floor run in the same loop: the closed-form IK of every pose at the base (``solver.solve_many`` on the
  targets of eq. 4-5, unchecked) and the paper time t = 2 max_i sqrt(|dq_i| / a_i) (eq. 1) of each move on the
  first solution of every pose (no FK check, branches, wraps, selection or gradient) [us], and each
  evaluation's ratio to it;
- that the two checkouts' answers are equal bit for bit (time, configurations, gradient).

- ``rp.evaluate(task, base, gradient=True, compiled=True)`` (the compiled one-base kernel,
  evaluation/single_compiled.py) in the same loop: its median, its ratios to the floor and to the numpy path,
  its median when repeated on its own (400 calls back to back: the kernel's code and data stay in the caches,
  which the numpy call between two in turn evicts),
  the wall time of its first call in the process (numba's import and the kernel's load from the disk cache, or
  its compilation), and how far its answer is from the numpy path's (time, configurations, gradient).

Without ``--before`` only this checkout and the floor are timed. ``--docs`` also writes the printed lines into
docs/evaluation.md, between its ``bench_single`` markers.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from docs_block import write_block

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.paper import task_path
from robot_placement.poses import targets_in_base, vector_from_pose

TASKS = ("s800_paper", "ur5_cycle")
CALLS = 400


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def floor(task, ev: Evaluator, x: np.ndarray) -> float:
    """The raw IK of every pose and the paper time of each move on the first solution [s]."""
    R, p = targets_in_base(task, x[None])
    s = ev.solver.solve_many(R[0], p[0], checked=False)
    first = np.argmax(s.valid, axis=1)
    q = task.robot.to_controller(s.u[np.arange(len(first)), first])
    a = task.time_model.accel
    return sum(2.0 * float(np.max(np.sqrt(np.abs(q[j] - q[i]) / a))) for i, j in task.moves)


def in_turn(fs: list, calls: int = CALLS) -> np.ndarray:
    """Median CPU time [us] of each callable, timed in turn after a first call of each."""
    for f in fs:
        f()
    t = np.empty((len(fs), calls))
    for i in range(calls):
        for k, f in enumerate(fs):
            t0 = time.thread_time()
            f()
            t[k, i] = time.thread_time() - t0
    return np.median(t, axis=1) * 1e6


def import_before(checkout: Path, tmp: Path):
    """The other checkout's package, imported as ``rp_before`` (its robot files beside it, as in a checkout)."""
    shutil.copytree(checkout / "robot_placement", tmp / "rp_before", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp / "urdf").symlink_to(checkout / "urdf")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("rp_before")


def measure(name: str, before) -> str:
    task = rp.load_task(task_path(name))
    x = vector_from_pose(task.base)
    ev = Evaluator(task)
    t0 = time.perf_counter()
    c = rp.evaluate(task, task.base, gradient=True, compiled=True)  # numba's import and load (or compile)
    first = time.perf_counter() - t0
    r = rp.evaluate(task, task.base, gradient=True)
    fs = [
        lambda: rp.evaluate(task, task.base, gradient=True),
        lambda: floor(task, ev, x),
        lambda: rp.evaluate(task, task.base, gradient=True, compiled=True),
    ]
    same = ""
    if before is not None:
        old = before.load_task(str(task_path(name)))
        fs.append(lambda: before.evaluate(old, old.base, gradient=True))
        a, b = rp.evaluate(task, task.base, gradient=True), before.evaluate(old, old.base, gradient=True)
        equal = a.time == b.time and np.array_equal(a.q, b.q) and np.array_equal(a.gradient, b.gradient)
        same = "; the two answers are equal bit for bit" if equal else "; THE ANSWERS DIFFER"
    start, cpu0 = load(), time.process_time()
    t = in_turn(fs)
    alone = in_turn(fs[2:3])[0]  # the compiled call repeated on its own: its code and data stay in the caches
    line = f"{name}: rp.evaluate {t[0]:,.0f} us ({t[0] / t[1]:.2f}x the floor)"
    if before is not None:
        line += f", before {t[3]:,.0f} us ({t[3] / t[1]:.2f}x the floor; before / now {t[3] / t[0]:.2f}x)"
    grad = float(np.abs(c.gradient - r.gradient).max() / np.abs(r.gradient).max())
    line += (
        f"; compiled=True {t[2]:,.1f} us in turn ({t[2] / t[1]:.2f}x the floor; numpy / compiled {t[0] / t[2]:.1f}x), "
        f"{alone:,.1f} us repeated on its own (numpy / compiled {t[0] / alone:.1f}x; "
        f"first call {first:.2f} s wall; |time - numpy| {abs(c.time - r.time):.1e} s, "
        f"|q - numpy| {float(np.abs(c.q - r.q).max()):.1e} rad, gradient {grad:.1e} relative)"
    )
    return (
        f"{line}; floor (raw IK + eq. 1) {t[1]:,.0f} us{same}; thread CPU medians of {CALLS} calls; "
        f"{start} -> {load()}; {time.process_time() - cpu0:.1f} s CPU"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, help="another checkout (its folder holding robot_placement/)")
    parser.add_argument("--docs", action="store_true", help="write the printed lines into docs/evaluation.md")
    args = parser.parse_args()
    lines = [f"machine: {os.cpu_count()} cores; {load()}"]
    print(lines[0])
    with tempfile.TemporaryDirectory() as tmp:
        before = None if args.before is None else import_before(args.before.resolve(), Path(tmp))
        for name in TASKS:
            lines.append(measure(name, before))
            print(lines[-1], flush=True)
    if args.docs:
        write_block(Path(__file__).resolve().parents[1] / "docs" / "evaluation.md", "bench_single", lines)


if __name__ == "__main__":
    main()
