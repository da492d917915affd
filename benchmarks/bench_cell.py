"""Benchmark: ``evaluate_many`` on the five CoBRA BPO24 tasks (issue 17), without and with obstacles.

Run ``python benchmarks/bench_cell.py [--n 9] [--rotated 729] [--repeat 3] [--robot ur10] [--tasks DIR]``.
Each task of ``DIR`` (default ``tests/data/cobra``, copies of ``../shared/benchmarks/cobra-bpo24``) is
converted by :func:`robot_placement.cobra.import_cobra` for the robot, then timed in one process on the
same bases: an ``n x n x n`` grid over the base region (x, y, z, the base unrotated) and ``rotated``
bases drawn uniformly over the whole region and W, R in [-180, 180], P in [-90, 90] deg (seeded).

Variants, each the best of ``repeat`` runs (the wall clock; other load on the machine inflates it), the runs
interleaved (free, poses, paths, free, ...) so that a burst of load on the shared machine hits every variant alike:

* ``free``: the task without ``obstacles`` and ``collision`` (today's numbers);
* ``poses``: the converted task as written (boxes, ``collision: {self: true}``), the poses checked;
* ``paths``: the same with ``collision.paths: true`` (the joint-interpolated moves checked too).

With ``--mixed`` the three run again with ``branch: mixed`` (each pose on its own branch; with paths the choice is
made again over every free solution and wrap, :func:`robot_placement.evaluation.cell.free_sequence`), the ratios
against the mixed run without obstacles.

``poses`` and ``paths`` run only when the task loader knows the ``obstacles`` key (issue 17's core);
before that they print ``-``. The columns: reach % and best time without obstacles;
``free %`` and its best time with the poses checked (the bases that reach every pose collision free); the
wall time and rate of ``free``. The ratios are each variant's time over ``free`` on the same bases in the
same process; issue 17 asks for at most 1.5x (poses) and 4x (paths). ``spread`` is the slowest over the
fastest of the ``free`` repeats, the noise the ratios stand on. The load average is printed beside each row.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
CELL_KEYS = ("obstacles", "collision")


def bases(task, n: int, rotated: int, seed: int = 0) -> np.ndarray:
    """The grid and the rotated sample over the task's bounds: (x, y, z, w, p, r) [m, rad], shape (n^3 + rotated, 6)."""
    lo = np.array([task.bounds[d][0] for d in "xyz"])
    hi = np.array([task.bounds[d][1] for d in "xyz"])
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    grid = np.hstack([grid, np.zeros((len(grid), 3))])
    rng = np.random.default_rng(seed)
    angles = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], size=(rotated, 3))
    sample = np.hstack([rng.uniform(lo, hi, size=(rotated, 3)), angles])
    return np.vstack([grid, sample])


def best_of(tasks: dict, X: np.ndarray, repeat: int, branch: str | None = None):
    """Per variant: (best wall time [s], slowest / fastest, the Evaluations of the last run), the runs interleaved."""
    from robot_placement.evaluation import evaluate_many

    times = {k: [] for k in tasks}
    last = {}
    for _ in range(repeat):
        for k, task in tasks.items():
            t0 = time.perf_counter()
            last[k] = evaluate_many(task, X, branch=branch)
            times[k].append(time.perf_counter() - t0)
    return {k: (min(t), max(t) / min(t), last[k]) for k, t in times.items()}


def _best(ev) -> float:
    return float(np.min(ev.time)) if ev.reachable.any() else float("inf")


def variants(path: Path) -> dict:
    """The task of each variant this version can load (``free`` always)."""
    from robot_placement.task import TASK_KEYS, load_task, task_from_dict

    spec = yaml.safe_load(path.read_text())
    free = {k: v for k, v in spec.items() if k not in CELL_KEYS}
    out = {"free": task_from_dict(free, base_dir=path.parent, name=path.stem)}
    if all(k in TASK_KEYS for k in CELL_KEYS):
        out["poses"] = load_task(path)
        paths = dict(spec, collision={**(spec.get("collision") or {}), "paths": True})
        out["paths"] = task_from_dict(paths, base_dir=path.parent, name=path.stem)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=str(ROOT / "tests" / "data" / "cobra"), help="folder of CoBRA JSON tasks")
    parser.add_argument("--robot", default="ur10")
    parser.add_argument("--n", type=int, default=9, help="grid points per axis over x, y, z (default 9)")
    parser.add_argument("--rotated", type=int, default=729, help="rotated bases drawn over the region (default 729)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per variant, the best kept (default 3)")
    parser.add_argument("--mixed", action="store_true", help="also branch: mixed (each pose on its own branch)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")

    from robot_placement.cobra import import_cobra
    from robot_placement.robot import load_robot

    robot = load_robot(args.robot)
    files = sorted(Path(args.tasks).glob("*.json"))
    print(
        f"evaluate_many on {len(files)} CoBRA tasks, {args.robot}: {args.n}^3 grid + {args.rotated} rotated "
        f"bases, best of {args.repeat} interleaved runs"
    )
    header = f"{'task':<32}{'branch':>7}{'bases':>6}{'reach %':>8}{'best [s]':>9}{'free %':>8}{'best [s]':>9}"
    header += f"{'wall [s]':>9}{'bases/s':>8}"
    print(header + f"{'spread':>7}{'poses':>7}{'paths':>7}{'load':>6}")
    with tempfile.TemporaryDirectory() as folder:
        for src in files:
            path = Path(folder) / f"{src.stem}.yaml"
            import_cobra(src, robot, path)
            tasks = variants(path)
            X = bases(tasks["free"], args.n, args.rotated)
            for branch in ("auto", "mixed") if args.mixed else ("auto",):
                runs = best_of(tasks, X, args.repeat, branch)
                t_free, spread, ev = runs["free"]
                ratios = {k: runs[k][0] / t_free for k in ("poses", "paths") if k in runs}
                checked = runs["poses"][2] if "poses" in runs else None
                cells = "".join(f"{ratios[k]:>6.2f}x" if k in ratios else f"{'-':>7}" for k in ("poses", "paths"))
                free_cells = f"{100 * ev.reachable.mean():>8.1f}{_best(ev):>9.4f}"
                checked_cells = (
                    f"{100 * checked.reachable.mean():>8.1f}{_best(checked):>9.4f}" if checked else f"{'-':>17}"
                )
                print(
                    f"{src.stem:<32}{branch:>7}{len(X):>6}{free_cells}{checked_cells}{t_free:>9.3f}"
                    f"{len(X) / t_free:>8.0f}{spread:>7.2f}{cells}{os.getloadavg()[0]:>6.2f}",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
