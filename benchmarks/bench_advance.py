"""Benchmark: path checks with and without conservative advancement (motion_bounds.py), in one process.

Run: ``PYTHONPATH=. python benchmarks/bench_advance.py [--n 9] [--repeat 2] [--self] [--branches auto mixed]``.
The CoBRA box tasks (tests/cell/cobra_tasks.py, the UR10, boxes only; ``--self`` adds self-collision) on an
``n^3`` grid over the base region: ``evaluate_many`` without obstacles, then with ``paths: true`` with the
advancement and without it (``Cell.advancement.enabled = False``: every sample checked), each the best of
``repeat`` interleaved runs. Printed: the wall and CPU times [s], the ratios over the call without obstacles,
the path samples checked exactly and the distance queries, whether the answers are equal, and the load average.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robot_placement import evaluate_many  # noqa: E402
from robot_placement.collision import cell_of  # noqa: E402
from robot_placement.task import task_from_dict  # noqa: E402
from tests.cell.cobra_tasks import BOX_TASKS, COBRA, cobra_spec  # noqa: E402


def grid(task, n: int) -> np.ndarray:
    """An n^3 grid over the task's base region (x, y, z; the base unrotated), shape (n^3, 6) [m, rad]."""
    axes = [np.linspace(*task.bounds[d], n) for d in "xyz"]
    X = np.zeros((n**3, 6))
    X[:, :3] = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return X


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=9)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--self", dest="self_collision", action="store_true", help="self-collision on as well")
    parser.add_argument("--branches", nargs="+", default=["auto", "mixed"])
    parser.add_argument("--tasks", nargs="+", default=list(BOX_TASKS))
    args = parser.parse_args(argv)
    print(f"{'task':<28}{'branch':>7}{'free [s]':>9}{'adv [s]':>9}{'cpu':>8}{'all [s]':>9}{'cpu':>8}"
          f"{'adv x':>7}{'all x':>7}{'samples adv/all':>18}{'queries':>9}{'equal':>6}{'load':>6}")  # fmt: skip
    for name in args.tasks:
        spec = cobra_spec(COBRA / f"{name}.json", {"paths": True, "self": args.self_collision}, True)
        adv, every = task_from_dict(spec), task_from_dict(spec)
        bare = dataclasses.replace(adv.collision, self_collision=False)
        free = dataclasses.replace(adv, obstacles=(), collision=bare)
        cell_of(every).advancement.enabled = False
        X = grid(adv, args.n)
        for branch in args.branches:
            best = {}
            res = {}
            counts = {}
            for _ in range(args.repeat):
                for key, task in (("free", free), ("adv", adv), ("all", every)):
                    cell = cell_of(task) if key != "free" else None
                    n0 = cell.configurations_checked if cell else 0
                    q0 = cell.advancement.queries if cell else 0
                    w, c = time.perf_counter(), time.process_time()
                    res[key] = evaluate_many(task, X, branch=branch)
                    w, c = time.perf_counter() - w, time.process_time() - c
                    old = best.get(key, (np.inf, np.inf))
                    best[key] = (min(old[0], w), min(old[1], c))
                    if cell:
                        counts[key] = (cell.configurations_checked - n0, cell.advancement.queries - q0)
            same = np.array_equal(res["adv"].status, res["all"].status) and np.array_equal(
                res["adv"].time, res["all"].time
            )
            f, a, e = best["free"], best["adv"], best["all"]
            print(
                f"{name[6:]:<28}{branch:>7}{f[0]:>9.3f}{a[0]:>9.3f}{a[1]:>8.3f}{e[0]:>9.3f}{e[1]:>8.3f}"
                f"{a[1] / f[1]:>6.2f}x{e[1] / f[1]:>6.2f}x{counts['adv'][0]:>9}/{counts['all'][0]:<8}"
                f"{counts['adv'][1]:>9}{'yes' if same else 'NO':>6}{os.getloadavg()[0]:>6.2f}",
                flush=True,
            )
    print("ratios: CPU time over the call without obstacles (same process); samples: configurations checked by coal")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
