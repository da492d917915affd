"""Benchmark: the optimizers on tasks of 100 to 1000 poses, against today's code in the same process.

Run ``python benchmarks/bench_scale.py`` (``--sizes 100 300``, ``--budget 60``, ``--grid 7``; the full run
takes about 15 min on 2 idle cores). The tasks are tests/optimize/scale_tasks.py's (S-800 and UR10, open
single-branch and cyclic mixed, poses reachable from the whole base box). Sections:

* ``threshold``: minimax's two solvers, SLSQP (the path of tasks below ``SPARSE_MOVES`` moves) and the
  sequential LP, on S-800 tasks of 4 to 32 poses: the wall time of each and their optima;
* ``scale``: at every size, ``minimax`` (sequential LP; the method's own time, the notes, the robustness
  of its optimum and the whole ``rp.optimize`` call) against today's minimax (SLSQP, forced, stopped
  after ``--budget`` s; the method and its notes), the best cell of a dense ``--grid``^3 grid of the
  base over the bounds (evaluate_many; skipped where its measured rate says it would take more than
  ``--budget`` s), and ``paper`` (its time per step over 5 steps; the evaluator's call dominates it);
* ``global``: the global method (32 seeds) with sequential-LP polishes against SLSQP polishes.

Every figure is printed with the load average (os.getloadavg()) beside it: on a shared machine the
absolute times move with the load, the ratios (both runs in one process, one after the other) less.
"""

from __future__ import annotations

import argparse
import itertools
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import robot_placement as rp  # noqa: E402
from robot_placement.evaluation import Evaluator  # noqa: E402
from robot_placement.optimize import local  # noqa: E402
from robot_placement.optimize.api import _optimize  # noqa: E402
from robot_placement.poses import BASE_DOFS, vector_from_pose  # noqa: E402
from tests.optimize.scale_tasks import scale_task  # noqa: E402


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


class Budget(Exception):
    """Today's code ran out of its time budget."""


def timed(fn, budget: float | None = None):
    """(result or None when stopped by the budget, wall time [s])."""

    def stop(*_):
        raise Budget

    old = signal.signal(signal.SIGALRM, stop)
    if budget:
        signal.setitimer(signal.ITIMER_REAL, budget)
    t = time.perf_counter()
    try:
        out = fn()
    except Budget:
        out = None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return out, time.perf_counter() - t


def slsqp(fn):
    """Run fn with minimax on SLSQP whatever the moves (today's code)."""
    saved = local.SPARSE_MOVES
    local.SPARSE_MOVES = 10**9
    try:
        return fn()
    finally:
        local.SPARSE_MOVES = saved


def slp(fn):
    """Run fn with minimax on the sequential LP whatever the moves."""
    saved = local.SPARSE_MOVES
    local.SPARSE_MOVES = 0
    try:
        return fn()
    finally:
        local.SPARSE_MOVES = saved


def threshold():
    print("== threshold: minimax on S-800 open single-branch tasks, SLSQP and the sequential LP")
    print(f"{'poses':>5} {'SLSQP s':>8} {'SLP s':>8} {'ratio':>6} {'SLSQP time':>12} {'SLP time':>12}")
    for n in (4, 8, 12, 16, 24, 32):
        task = scale_task("s800", n, False, "single", seed=n)
        a, _ = timed(lambda task=task: slsqp(lambda: method_only(task, "minimax")))
        b, _ = timed(lambda task=task: slp(lambda: method_only(task, "minimax")))
        ta, tb = a.wall_time_s, b.wall_time_s
        print(
            f"{n:5d} {ta:8.2f} {tb:8.2f} {ta / tb:6.2f} {a.optimal.time:12.6f} {b.optimal.time:12.6f}  {load()}",
            flush=True,
        )


def grid_best(task, n: int, budget: float):
    """The best cell of an n^k grid of the base over the bounds, or None when it would take over ``budget`` s."""
    x0 = vector_from_pose(task.base)
    free = [BASE_DOFS.index(d) for d in task.free]
    X = np.tile(x0, (n ** len(free), 1))
    X[:, free] = np.array(list(itertools.product(*[np.linspace(*task.bounds[d], n) for d in task.free])))
    ev = Evaluator(task)
    t = time.perf_counter()
    T = [ev.evaluate_many(X[:16]).time]
    rate = 16 / (time.perf_counter() - t)
    if len(X) / rate > budget:
        return None, len(X) / rate
    T += [ev.evaluate_many(X[a : a + 256]).time for a in range(16, len(X), 256)]
    return float(np.min(np.concatenate(T))), time.perf_counter() - t


def method_only(task, method: str, max_iterations: int | None = None, n_seeds: int | None = None):
    """The method's run as :func:`rp.optimize` makes it (its notes included), without the robustness of its optimum
    (its ``wall_time_s`` is the method's own time)."""
    return _optimize(task, method, None, 0, None, 1e4, (1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3), n_seeds, None, max_iterations)


def scale(sizes, budget: float, grid: int):
    print(f"== scale: minimax (sequential LP) against today's (SLSQP, stopped after {budget:g} s), a {grid}^3 grid")
    print(
        "   SLP: rp.optimize(task, 'minimax') split into the method (result.wall_time_s), its notes, the robustness "
        "of the optimum (result.robustness.wall_time_s) and the whole call; SLSQP: the method and its notes"
    )
    head = f"{'task':<34} {'method':>7} {'notes':>6} {'robust':>7} {'total':>7} {'SLSQP':>8} {'ratio':>6}"
    print(head + f" {'SLP time':>12} {'SLSQP time':>12} {'grid best':>12} {'SLP/grid':>9} {'paper s/step':>12}")
    warm = scale_task("s800", 16, False, "single")  # scipy.optimize and HiGHS loaded before the first figure
    rp.optimize(warm, "minimax")
    for n in sizes:
        for robot, cycle, kind in (
            ("s800", False, "single"),
            ("ur10", True, "single"),
            ("s800", True, "mixed"),
            ("ur10", False, "mixed"),
        ):
            task = scale_task(robot, n, cycle, kind)
            new, t_new = timed(lambda task=task: rp.optimize(task, "minimax"))
            method = new.wall_time_s
            robust = new.robustness.wall_time_s
            notes = t_new - method - robust
            old, t_old = timed(lambda task=task: slsqp(lambda: method_only(task, "minimax")), budget)
            best, t_grid = grid_best(task, grid, budget)
            paper, t_paper = timed(lambda task=task: method_only(task, "paper", max_iterations=5))
            old_s = f"{old.wall_time_s:8.2f}" if old else f">{budget:7.0f}"
            ratio = f"{old.wall_time_s / method:6.2f}" if old else f">{budget / method:5.1f}"
            old_t = f"{old.optimal.time:12.4f}" if old else f"{'stopped':>12}"
            grid_s = f"{best:12.4f} {new.optimal.time / best:9.5f}" if best else f"{'(>budget)':>12} {'':>9}"
            per_step = paper.wall_time_s / max(paper.evaluations, 1)
            print(
                f"{task.name:<34} {method:7.2f} {notes:6.2f} {robust:7.2f} {t_new:7.2f} {old_s} {ratio} "
                f"{new.optimal.time:12.4f} {old_t} {grid_s} {per_step:12.3f}  {load()}",
                flush=True,
            )


def global_(sizes, budget: float):
    print(f"== global (32 seeds): sequential-LP polishes against SLSQP polishes (stopped after {budget:g} s)")
    for n in sizes:
        task = scale_task("s800", n, False, "single")
        new, _ = timed(lambda task=task: method_only(task, "global", n_seeds=32))
        old, _ = timed(lambda task=task: slsqp(lambda: method_only(task, "global", n_seeds=32)), budget)
        t_new = new.wall_time_s
        old_s = f"{old.wall_time_s:7.2f} s, time {old.optimal.time:.4f}" if old else f"> {budget:g} s (stopped)"
        print(f"{task.name:<34} SLP {t_new:7.2f} s, time {new.optimal.time:.4f}; SLSQP {old_s}  {load()}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000])
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--grid", type=int, default=7)
    ap.add_argument("--skip", nargs="*", default=[], choices=["threshold", "scale", "global"])
    args = ap.parse_args()
    print(f"robot_placement {rp.__version__ if hasattr(rp, '__version__') else ''}, {os.cpu_count()} cores, {load()}")
    if "threshold" not in args.skip:
        threshold()
    if "scale" not in args.skip:
        scale(args.sizes, args.budget, args.grid)
    if "global" not in args.skip:
        global_([n for n in args.sizes if n <= 300], args.budget)


if __name__ == "__main__":
    main()
