"""Benchmark: CPU time per base of the compiled core and of bench_core's fused bound, on one thread, in one process.

Run ``python benchmarks/bench_core_cpu.py``. The rows of :mod:`bench_core` (S-800 paper map with one branch and
``auto``, planar 2R and UR5 cycle with ``auto``), timed with ``time.process_time`` (best of 5) with numba on one
thread (``numba.set_num_threads(1)``): on a shared machine the CPU time of one thread is steadier than the wall
time of two, and the core / bound ratio is the figure. The core's time is ``evaluate_many``'s whole call
(kernel, Python around it, and the numpy path on the bases it hands back); printed apart: the kernel alone
(``compiled.run_kernel``) and the bases handed back. The load average is printed beside each row.
"""

from __future__ import annotations

import os
import time

import numba
import numpy as np
from bench_core import _grid, bound_map, load

import robot_placement as rp
from robot_placement.evaluation.compiled import kernel_inputs, run_kernel
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.paper import task_path

REPEATS = 5


def _cpu(f) -> float:
    best = np.inf
    for _ in range(REPEATS):
        t0 = time.process_time()
        f()
        best = min(best, time.process_time() - t0)
    return best


def _core(ev, X, branch: str) -> tuple[float, str]:
    names = ev.task.robot.branch_names
    searched = tuple(names) if branch == "auto" else (branch,)
    ev.evaluate_many(X[:300], branch=branch, compiled=True)  # compile / load
    t_all = _cpu(lambda: ev.evaluate_many(X, branch=branch, compiled=True))
    t_kernel = _cpu(lambda: run_kernel(ev, X, searched))
    flagged = int(run_kernel(ev, X, searched)[-1].sum())
    M = len(X)
    return t_all, (
        f"core {t_all / M * 1e6:.2f} us per base (kernel {t_kernel / M * 1e6:.2f} us; {flagged} of {M} bases "
        f"handed back to the numpy path)"
    )


def main():
    numba.set_num_threads(1)
    print(f"numba threads {numba.get_num_threads()}; CPU time per base, best of {REPEATS}; {load()}")
    task = rp.load_task(task_path("s800_paper"))
    ev = Evaluator(task)
    inp = kernel_inputs(ev)
    X = _grid(task, 201)
    names = task.robot.branch_names
    one = "front-up-noflip"
    for label, branch, slots in (
        ("one branch", one, [int(np.nonzero(inp["label_map"] == names.index(one))[0][0])]),
        ("auto", "auto", list(range(8))),
    ):
        out = np.empty(len(X))
        args = (X, inp["Rw"], inp["pw"], inp["geo"], np.array(slots), inp["lane_joint"], inp["lane_ctrl"])
        args = (*args, inp["lane_k"], inp["lo_u"], inp["hi_u"], inp["lo_c"], inp["hi_c"], inp["C"], inp["accel"], out)
        bound_map(*args)  # compile / load
        t_bound = _cpu(lambda a=args: bound_map(*a))
        t_core, text = _core(ev, X, branch)
        print(
            f"S-800 paper map, {label}: bound {t_bound / len(X) * 1e6:.2f} us per base, {text}; "
            f"core at {t_bound / t_core:.1%} of the bound; {load()}"
        )
    for name, n in (("planar2_paper", 201), ("ur5_cycle", 101)):
        task = rp.load_task(task_path(name))
        ev = Evaluator(task)
        X = _grid(task, n)
        if task.planar:
            X[:, 2] = 0.0
        print(f"{name} (auto, {task.robot.ik.name}): {_core(ev, X, 'auto')[1]}; {load()}")
    print(f"machine: {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
