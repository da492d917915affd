"""The default method ``auto`` against ``minimax`` and ``global`` on the shipped tasks (issue 21).

``python benchmarks/bench_auto.py [TASK ...]`` prints, per task, each method's time found [s],
wall time [s], CPU time [s] (time.process_time: what a loaded machine inflates least), wall-time ratio against
``minimax`` in the same process and evaluations, with the
load average (os.getloadavg()) beside each figure: on a shared machine the wall times scale with
it, the ratios less. The imports the methods need (scipy.optimize for every one, scipy.stats for
the Sobol seeds of ``auto`` and ``global``) are timed first, on their own: a fresh process (the
command line) pays them once, on top of the figures below. ``panda_floor`` (the Panda's closed form with q7
optimized per pose, and minimax over the base and q7 together, optimize/redundant.py) is in the default list.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["s800_paper", "planar2_paper", "ur5_cycle", "ur10_ceiling", "abb_irb2400_floor", "s800_fanuc", "panda_floor"]


def main(names: list[str]) -> None:
    warnings.simplefilter("ignore")
    sys.path.insert(0, str(ROOT))
    from robot_placement.optimize import optimize
    from robot_placement.task import load_task

    t0 = time.perf_counter()
    import scipy.optimize  # noqa: F401

    t1 = time.perf_counter()
    from scipy.stats import qmc  # noqa: F401

    t2 = time.perf_counter()
    print(f"imports: scipy.optimize {t1 - t0:.2f} s, scipy.stats {t2 - t1:.2f} s (load {os.getloadavg()[0]:.1f})")
    head = f"{'task':<20}{'method':<9}{'time [s]':>10}{'wall [s]':>10}{'cpu [s]':>9}{'x minimax':>11}"
    print(f"{head}{'evals':>7}{'load':>7}")
    for name in names:
        task = load_task(ROOT / "robot_placement" / "tasks" / f"{name}.yaml")
        base = None
        for method in ("minimax", "auto", "global"):
            t0, c0 = time.perf_counter(), time.process_time()
            r = optimize(task, method)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            base = wall if method == "minimax" else base
            print(f"{name:<20}{method:<9}{r.optimal.time:>10.4f}{wall:>10.3f}{cpu:>9.3f}{wall / base:>11.2f}"
                  f"{r.evaluations:>7}{os.getloadavg()[0]:>7.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    args = sys.argv[1:]
    shipped = sorted(p.stem for p in (ROOT / "robot_placement" / "tasks").glob("*.yaml"))
    unknown = [a for a in args if a not in shipped]
    if unknown or "-h" in args or "--help" in args:
        print("usage: python benchmarks/bench_auto.py [TASK ...]  (shipped task names; default: all of them)")
        if unknown and not {"-h", "--help"} & set(args):
            print(f"unknown task {', '.join(map(repr, unknown))}; shipped tasks: {', '.join(shipped)}")
            sys.exit(2)
        sys.exit(0)
    main(args or DEFAULT)
