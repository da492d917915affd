"""The cell's collision checks: configurations/s, and evaluate_many with checks against without (same process).

Run: ``PYTHONPATH=. python benchmarks/bench_collisions.py``. The CoBRA box tasks (../shared/benchmarks/cobra-bpo24) with
the UR10 of example-robot-data (convex hulls of its collision meshes); the load average is printed beside each figure.
"""

from __future__ import annotations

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


def best_of(f, *args, n: int = 3, **kwargs) -> float:
    """The least wall time [s] of n calls f(*args, **kwargs)."""
    out = []
    for _ in range(n):
        t = time.perf_counter()
        f(*args, **kwargs)
        out.append(time.perf_counter() - t)
    return min(out)


def load() -> str:
    return f"(load {os.getloadavg()[0]:.1f})"


def main() -> None:
    g = np.linspace(-1, 1, 15)
    X = np.zeros((len(g) ** 3, 6))
    X[:, :3] = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    rng = np.random.default_rng(0)
    for name in BOX_TASKS:
        poses = task_from_dict(cobra_spec(COBRA / f"{name}.json"))
        paths = task_from_dict(cobra_spec(COBRA / f"{name}.json", {"paths": True}))
        cell = cell_of(poses)
        K = 20000
        Xr = np.zeros((K, 6))
        Xr[:, :3] = rng.uniform(-1, 1, (K, 3))
        U = rng.uniform(-np.pi, np.pi, (K, 6))
        t = best_of(cell.collides, Xr, U, n=2)
        print(f"{name}: pose checks {K / t:,.0f} configurations/s {load()}")
        ua, ub = U[:200], U[200:400]
        samples, _ = cell.path_samples(ua, ub)
        t = best_of(cell.paths_collide, Xr[:200], ua, ub, n=2)
        print(f"{name}: path samples {len(samples) / t:,.0f} samples/s {load()}")
        bare = dataclasses.replace(poses, obstacles=())
        for branch in ("auto", "mixed"):
            t0 = best_of(evaluate_many, bare, X, branch=branch)
            t1 = best_of(evaluate_many, poses, X, branch=branch)
            t2 = best_of(evaluate_many, paths, X, branch=branch)
            print(
                f"{name} {branch}: evaluate_many {len(X)} bases {t0:.3f} s; pose checks {t1 / t0:.2f}x, "
                f"path checks {t2 / t0:.2f}x {load()}"
            )


if __name__ == "__main__":
    main()
