"""Benchmark: the optimizers on tasks of 100 to 1000 poses, against today's code in the same process.

Run ``python benchmarks/bench_scale.py`` (``--sizes 100 300 1000``, ``--budget 60``, ``--grid 11``, ``--rows 0 4``,
``--slsqp-max 300``; the full run takes tens of minutes on 2 idle cores). The tasks are
tests/optimize/scale_tasks.py's: the eight cases of ``ROWS`` (S-800 and UR10, open and cyclic, single
branch and mixed; poses reachable from the whole base box). Sections:

* ``threshold``: minimax's two solvers, SLSQP (the path of tasks below ``SPARSE_MOVES`` moves) and the
  sequential LP, on S-800 tasks of 4 to 32 poses: the wall time of each and their optima;
* ``scale``: at every size and row, ``minimax`` (the sequential LP; the method alone, without the notes on
  its optimum: wall and CPU time) and the robustness of its optimum that ``rp.optimize`` adds (CPU);
  today's minimax forced onto SLSQP (stopped after ``--budget`` s; tasks of at most ``--slsqp-max``
  poses); the best cell of a dense ``--grid``^k grid of the base over the bounds (one ``evaluate_many``
  on the compiled core where it applies, else the numpy path, skipped where its measured rate says it
  would take more than ``--budget`` s); ``auto`` (the default method, wall and CPU), and both optima's
  ratio to the grid's best cell; ``paper`` (its time per step over 5 steps);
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
from robot_placement.evaluation.compiled import use_compiled  # noqa: E402
from robot_placement.evaluation.compiled_mixed import use_compiled_mixed  # noqa: E402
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
    """The best cell of an n^k grid of the base over the bounds, or None when it would take over ``budget`` s.

    The whole grid in one ``evaluate_many`` call on the compiled core where it applies (a single branch or
    ``mixed`` on the OPW and UR closed forms: the core agrees with the numpy path to 1e-12 s), else on the numpy path in
    batches; its rate is measured on 16 bases first (numpy) and the grid skipped when it says more than
    ``budget`` s. Returns (best time [s] or None, wall time [s]).
    """
    x0 = vector_from_pose(task.base)
    free = [BASE_DOFS.index(d) for d in task.free]
    X = np.tile(x0, (n ** len(free), 1))
    X[:, free] = np.array(list(itertools.product(*[np.linspace(*task.bounds[d], n) for d in task.free])))
    ev = Evaluator(task)
    t = time.perf_counter()
    if use_compiled(ev, task.branch) or (task.branch == "mixed" and use_compiled_mixed(ev)):
        T = ev.evaluate_many(X, compiled=True).time
        return float(np.min(T)), time.perf_counter() - t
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


ROWS = tuple(
    (robot, cycle, kind) for kind in ("single", "mixed") for robot in ("s800", "ur10") for cycle in (False, True)
)  # the eight cases: S-800 and UR10, open and cyclic, single branch and mixed


def no_notes(fn):
    """Run fn without the notes on an optimum (a DOF on its bound, a flat DOF): the method's own CPU time."""
    from robot_placement.optimize import auto

    saved = auto.bound_notes, auto.flat_dofs
    auto.bound_notes, auto.flat_dofs = (lambda *a: []), (lambda *a: [])
    try:
        return fn()
    finally:
        auto.bound_notes, auto.flat_dofs = saved


def cpu(fn, budget: float | None = None):
    """(result or None when stopped by the budget, wall time [s], CPU time of this process [s])."""
    c = time.process_time()
    out, wall = timed(fn, budget)
    return out, wall, time.process_time() - c


def scale(sizes, budget: float, grid: int, rows, slsqp_max: int):
    print(f"== scale: minimax (sequential LP) and auto against a {grid}^k grid; SLSQP (stopped after {budget:g} s)")
    print(
        "   minimax and auto: the method alone (no notes), wall and CPU [s]; robust: the robustness of minimax's "
        "optimum that rp.optimize adds, CPU [s]; SLSQP: today's minimax forced onto SLSQP (tasks of at most "
        f"{slsqp_max} poses), wall [s]; grid: its best cell, and each optimum's ratio to it"
    )
    head = f"{'task':<30} {'mm wall':>7} {'mm CPU':>7} {'robust':>7} {'SLSQP':>7} {'mm time':>12} {'grid best':>12}"
    head += f" {'mm/grid':>8} {'auto wall':>9} {'auto CPU':>8} {'auto time':>12} {'auto/grid':>9}"
    print(head + f" {'paper s/step':>12}")
    warm = scale_task("s800", 16, False, "single")  # scipy.optimize and HiGHS loaded before the first figure
    rp.optimize(warm, "minimax")
    from robot_placement.robustness import robustness

    for n in sizes:
        for r, (robot, cycle, kind) in enumerate(ROWS):
            if rows is not None and r not in rows:
                continue
            task = scale_task(robot, n, cycle, kind)
            new, mm_wall, mm_cpu = cpu(lambda task=task: no_notes(lambda: method_only(task, "minimax")))
            _, _, rb_cpu = cpu(lambda task=task, ev=new.optimal: robustness(task, ev))
            if n <= slsqp_max:
                old, _ = timed(lambda task=task: slsqp(lambda: no_notes(lambda: method_only(task, "minimax"))), budget)
                old_s = f"{old.wall_time_s:7.2f}" if old else f">{budget:6.0f}"
            else:
                old_s = f"{'-':>7}"
            best, _ = grid_best(task, grid, budget)
            au, au_wall, au_cpu = cpu(lambda task=task: no_notes(lambda: method_only(task, "auto")))
            paper, _ = timed(lambda task=task: method_only(task, "paper", max_iterations=5))
            per_step = paper.wall_time_s / max(paper.evaluations, 1)
            if best:
                g = f"{best:12.4f} {new.optimal.time / best:8.5f}"
                ga = f"{au.optimal.time / best:9.5f}"
            else:
                g, ga = f"{'(>budget)':>12} {'':>8}", f"{'':>9}"
            print(
                f"{task.name:<30} {new.wall_time_s:7.2f} {mm_cpu:7.2f} {rb_cpu:7.2f} {old_s} "
                f"{new.optimal.time:12.4f} {g} {au.wall_time_s:9.2f} {au_cpu:8.2f} {au.optimal.time:12.4f} {ga} "
                f"{per_step:12.3f}  {load()}",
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
    ap.add_argument("--grid", type=int, default=11)
    ap.add_argument("--rows", type=int, nargs="*", default=None, help="indices of ROWS (default: all eight)")
    ap.add_argument("--slsqp-max", type=int, default=300, help="SLSQP's comparison up to this many poses")
    ap.add_argument("--skip", nargs="*", default=[], choices=["threshold", "scale", "global"])
    args = ap.parse_args()
    print(f"robot_placement {rp.__version__ if hasattr(rp, '__version__') else ''}, {os.cpu_count()} cores, {load()}")
    if "threshold" not in args.skip:
        threshold()
    if "scale" not in args.skip:
        scale(args.sizes, args.budget, args.grid, args.rows, args.slsqp_max)
    if "global" not in args.skip:
        global_([n for n in args.sizes if n <= 300], args.budget)


if __name__ == "__main__":
    main()
