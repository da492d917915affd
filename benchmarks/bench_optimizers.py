"""Benchmark: evaluations and wall time of the optimizers at equal precision, as ratios.

Run ``python benchmarks/bench_optimizers.py`` (about 10 s on 2 cores). For each task it runs,
in one process:

* ``paper`` (eq. 7), ``minimax`` and ``global`` (robot_placement.optimize),
* scipy's Nelder-Mead (derivative-free) on the evaluated time from the initial
  base, with tolerances set to the precision below,
* an exhaustive grid over the base bounds at the coarsest spacing whose best
  point is within ``PRECISION_S`` of the best time found. The full grid is not
  run: the spacing is found on the grid cells around the optimum (whose best
  point bounds the full grid's best from above), and the full grid's wall
  time is its point count times the cost per base of the batched
  ``evaluate_many`` measured on 4096 of its points.

Ratios are against ``minimax``. A method's time counts only if it is within
``PRECISION_S`` of the best time found.
"""

from __future__ import annotations

import dataclasses
import itertools
import time

import numpy as np
from scipy.optimize import minimize

import robot_placement as rp
from robot_placement.objective import Evaluator
from robot_placement.optimize import optimize
from robot_placement.paper import task_path

PRECISION_S = 1e-3  # the paper's "3 decimal places in time"
SPACINGS_MM = tuple(200.0 / 2**k for k in range(14))  # 200 mm ... 0.024 mm


def nelder_mead(task):
    ev = Evaluator(task)
    free = [rp.poses.BASE_DOFS.index(d) for d in task.free]
    x0 = rp.poses.vector_from_pose(task.base)
    bounds = [task.bounds.get(d, (None, None)) for d in task.free]

    def f(z):
        x = x0.copy()
        x[free] = z
        try:
            return ev.evaluate(x).time
        except rp.UnreachableError:
            return 1e3

    t0 = time.perf_counter()
    res = minimize(f, x0[free], method="Nelder-Mead", bounds=bounds,
                   options={"xatol": 1e-4, "fatol": PRECISION_S / 10, "maxfev": 20000})  # fmt: skip
    return res.fun, ev.evaluations, time.perf_counter() - t0


def grid_at_equal_precision(task, best):
    """Coarsest grid spacing reaching best.time + PRECISION_S, its size and extrapolated wall time.

    The grid's cells around the optimum decide the spacing; the full grid's wall time is its point
    count times the cost per base of ``evaluate_many`` (the batched path a real scan takes) measured
    on 4096 points spread over the whole grid, on the optimum's branch.
    """
    free = [rp.poses.BASE_DOFS.index(d) for d in task.free]
    lo = np.array([task.bounds[d][0] for d in task.free])
    hi = np.array([task.bounds[d][1] for d in task.free])
    x_best = rp.poses.vector_from_pose(best.base)
    ev = Evaluator(task)
    rng = np.random.default_rng(0)
    for h_mm in SPACINGS_MM:
        h = h_mm * 1e-3
        # the grid lo + k h; its cells around the optimum, 4 points a side
        k0 = np.floor((x_best[free] - lo) / h).astype(int)
        axes = [lo[i] + h * np.arange(k0[i] - 1, k0[i] + 3) for i in range(len(free))]
        axes = [a[(a >= lo[i] - 1e-12) & (a <= hi[i] + 1e-12)] for i, a in enumerate(axes)]
        patch = np.tile(x_best, (int(np.prod([len(a) for a in axes])), 1))
        patch[:, free] = np.array(list(itertools.product(*axes)))
        patch_best = float(np.min(ev.evaluate_many(patch, branch=best.branch).time))
        if patch_best <= best.time + PRECISION_S:
            counts = np.floor((hi - lo) / h) + 1
            n_full = int(np.prod(counts))
            sample = np.tile(x_best, (4096, 1))
            sample[:, free] = lo + h * np.floor(rng.random((4096, len(free))) * counts)
            t0 = time.perf_counter()
            ev.evaluate_many(sample, branch=best.branch)
            per_eval = (time.perf_counter() - t0) / len(sample)
            # a real scan tries every branch; counting one keeps the grid's figure a lower bound
            return h_mm, n_full, n_full * per_eval
    return None, None, None


def bench(label, task):
    rows = {}
    for method in ("paper", "minimax", "global"):
        r = optimize(task, method)
        rows[method] = (r.optimal.time, r.evaluations, r.wall_time_s)
        if method == "global":
            best = r.optimal
    rows["nelder-mead"] = nelder_mead(task)
    best_time = min(v[0] for v in rows.values())
    h, n, wall = grid_at_equal_precision(task, best)
    base_e, base_w = rows["minimax"][1], rows["minimax"][2]
    print(f"\n{label}: best time {best_time:.4f} s, precision {PRECISION_S} s; ratios against minimax")
    print(f"{'method':<14}{'time [s]':>10}{'evals':>12}{'wall [s]':>12}{'evals/minimax':>15}{'wall/minimax':>14}  note")
    for name, (t, e, w) in rows.items():
        note = "" if t <= best_time + PRECISION_S else f"stalls {t - best_time:+.4f} s above the best"
        print(f"{name:<14}{t:>10.4f}{e:>12d}{w:>12.3f}{e / base_e:>15.1f}{w / base_w:>14.1f}  {note}")
    if h is not None:
        note = f"spacing {h:g} mm over the bounds; wall time extrapolated"
        print(f"{'grid':<14}{'':>10}{n:>12d}{wall:>12.1f}{n / base_e:>15.0f}{wall / base_w:>14.0f}  {note}")
    else:
        print(f"{'grid':<14} no spacing down to {SPACINGS_MM[-1]:g} mm reaches the precision")


if __name__ == "__main__":
    s800 = rp.load_task(task_path("s800_paper"))
    bench("S-800, free x y z in the paper's box", s800)
    planar = rp.load_task(task_path("planar2_paper"))
    bench("2-link, amax (100, 100), x y in [-250, 250] mm", planar)
    planar50 = dataclasses.replace(planar, time_model=rp.PaperTimeModel(np.deg2rad([50, 100])))
    bench("2-link, amax (50, 100)", planar50)
