"""Benchmark: a placement study on 1 and 2 Dask workers, and a 3-D map on Dask against one process.

    python benchmarks/bench_study.py                       # the example study, a 61^3 S-800 map
    python benchmarks/bench_study.py --study STUDY.yaml --n 81 --workers 1,2

Each LocalCluster is started and its workers have imported the package before the clock starts
(start-up is printed apart). The study runs without an output folder, so every item is computed.
Besides wall times it prints the CPU seconds of this process and of the workers (psutil): on a
machine that other jobs share, wall-clock speed-ups mislead, and cells per CPU second (and the
speed-up that idle cores would give, workers x one process's CPU / the workers' CPU) do not.
Not part of the tests.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import robot_placement as rp
from robot_placement import study as st
from robot_placement.maps3d import time_map_3d
from robot_placement.paper import task_path

ROOT = Path(__file__).resolve().parents[1]


def _cpu() -> float:
    """CPU seconds [s] of this process and all its children (the cluster's processes) so far."""
    import psutil

    me = psutil.Process()
    total = sum(me.cpu_times()[:2])
    for p in me.children(recursive=True):
        try:
            total += sum(p.cpu_times()[:2])
        except psutil.NoSuchProcess:
            pass
    return total


def _cluster(n: int):
    from distributed import Client

    from robot_placement.parallel import new_local_cluster

    t0 = time.perf_counter()
    cluster = new_local_cluster(n)  # as robot-placement study --workers N starts it
    client = Client(cluster)
    client.wait_for_workers(n)
    client.run(lambda: __import__("robot_placement.study") and None)  # imports paid before timing
    return cluster, client, time.perf_counter() - t0


def bench_study(path: Path, workers: list[int]) -> None:
    study = st.load_study(path)
    print(f"study {path.name}: {len(study.items())} items ({len(study.tasks)} tasks x {len(study.robots)} robots x "
          f"{len(study.mounts)} mounts x {len(study.methods)} methods), {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} (other processes share the cores)")  # fmt: skip
    walls, rows = {}, {}
    for n in workers:
        cluster, client, start = _cluster(n)
        try:
            c0, t0 = _cpu(), time.perf_counter()
            result = st.run(study, client=client, progress=False)
            walls[n] = time.perf_counter() - t0
            cpu = _cpu() - c0
            rows[n] = result.rows
        finally:
            client.close()
            cluster.close()
        busy = sum(r["wall_s"] or 0.0 for r in result.rows)
        print(f"  {n} worker(s): {walls[n]:6.2f} s wall ({start:.1f} s cluster start-up apart), {cpu:6.2f} CPU s, "
              f"{result.done} ok, {result.error} error, items' own wall time {busy:.2f} s")  # fmt: skip
    base = workers[0]
    for n in workers[1:]:
        same = all(
            a["status"] == b["status"] and (a["time_s"] is None or abs(a["time_s"] - b["time_s"]) <= 1e-9)
            for a, b in zip(rows[base], rows[n], strict=True)
        )
        print(f"  speed-up {base} -> {n} workers: {walls[base] / walls[n]:.2f}x wall (same results: {same})")


def bench_map_3d(n: int, workers: int) -> None:
    task = rp.load_task(task_path("s800_paper"))
    time_map_3d(task, n=5)  # warm-up
    c0, t0 = _cpu(), time.perf_counter()
    single = time_map_3d(task, n=n)
    t_single, c_single = time.perf_counter() - t0, _cpu() - c0
    cluster, client, start = _cluster(workers)
    try:
        time_map_3d(task, n=5, client=client)  # the task reaches every worker once
        c0, t0 = _cpu(), time.perf_counter()
        dist = time_map_3d(task, n=n, client=client)
        t_dist, c_dist = time.perf_counter() - t0, _cpu() - c0
    finally:
        client.close()
        cluster.close()
    cells = single.cells
    exact = np.array_equal(single.times, dist.times)
    print(f"3-D map of the S-800 paper task, {n}^3 = {cells} cells, branch {single.branch}, "
          f"load average {os.getloadavg()[0]:.1f}:")  # fmt: skip
    print(f"  one process:         {t_single:6.2f} s, {cells / t_single:9.0f} cells/s; {c_single:6.2f} CPU s, "
          f"{cells / c_single:9.0f} cells per CPU s")  # fmt: skip
    print(f"  {workers} Dask workers:      {t_dist:6.2f} s, {cells / t_dist:9.0f} cells/s; {c_dist:6.2f} CPU s, "
          f"{cells / c_dist:9.0f} cells per CPU s ({t_single / t_dist:.2f}x wall; on {workers} idle cores about "
          f"{workers * c_single / c_dist:.2f}x; identical times: {exact}; start-up {start:.1f} s apart)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, default=ROOT / "robot_placement" / "studies" / "example.yaml")
    parser.add_argument("--workers", default="1,2", help="worker counts to compare, e.g. 1,2")
    parser.add_argument("--n", type=int, default=61, help="grid points per axis of the 3-D map")
    parser.add_argument("--skip-study", action="store_true")
    parser.add_argument("--skip-map", action="store_true")
    args = parser.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    if not args.skip_study:
        bench_study(args.study, workers)
    if not args.skip_map:
        bench_map_3d(args.n, max(workers))


if __name__ == "__main__":
    main()
