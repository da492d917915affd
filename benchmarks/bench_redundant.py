"""Redundant 7R arms: evaluate [ms], map cells/s and global wall time with the optimized arm angle (srs).

Run: ``PYTHONPATH=. python benchmarks/bench_redundant.py [n] [seeds]`` (an n x n map over +-50 mm, default 5;
global with x, y, yaw free in +-100 mm, +-30 deg from ``seeds`` Sobol seeds, default 32; 0 skips it). The task:
3 poses of the arm (FK of fixed configurations at the base origin), a cycle, paper time model. Every figure is
printed with the load average (os.getloadavg(), 1 minute) beside it: the machine is shared.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

import robot_placement as rp
from robot_placement.poses import pose_to_mm_deg
from robot_placement.task import task_from_dict

VENDOR = Path(__file__).resolve().parents[1] / "tests" / "data" / "vendor"
QS = [[0, 40, 0, -70, 0, 50, 0], [50, 30, 10, -90, 20, 40, 30], [-40, 50, -10, -60, -20, 60, -30]]


def task_of(urdf: Path):
    robot = rp.load_robot(urdf)
    poses = []
    for q in np.deg2rad(QS):
        xyz, wpr = pose_to_mm_deg(robot.tip_pose(q))
        poses.append({"xyz": [float(v) for v in xyz], "wpr": [float(v) for v in wpr]})
    spec = {
        "robot": str(urdf),
        "poses": poses,
        "cycle": True,
        "time_model": {"kind": "paper", "accel": [150, 150, 200, 200, 250, 250, 300]},
    }
    return task_from_dict(spec)


def _load() -> str:
    return f"(load {os.getloadavg()[0]:.2f})"


def _evaluate_ms(task, branch=None, gradient=True, repeat=5) -> float:
    from robot_placement.objective import Evaluator

    ev = Evaluator(task)
    ev.evaluate(np.zeros(6), gradient=gradient, branch=branch)  # warm-up (compilation, caches)
    t0 = time.perf_counter()
    for i in range(repeat):
        ev.evaluate(np.array([0.001 * i, 0, 0, 0, 0, 0]), gradient=gradient, branch=branch)
    return 1e3 * (time.perf_counter() - t0) / repeat


def _global(name: str, seeds: int) -> None:
    task = task_of(VENDOR / f"{name}.urdf")
    spec_free = ("x", "y", "r")
    bounds = {"x": (-0.1, 0.1), "y": (-0.1, 0.1), "r": (-np.pi / 6, np.pi / 6)}
    task = dataclasses.replace(task, free=spec_free, bounds=bounds)
    t0 = time.perf_counter()
    res = rp.optimize(task, "global", n_seeds=seeds)
    x = rp.poses.vector_from_pose(res.base)
    print(
        f"{name:24s} global ({seeds} seeds, x y yaw free) {time.perf_counter() - t0:6.1f} s {_load()}  "
        f"time {res.optimal.time:.6f} s at x {1e3 * x[0]:.2f} mm, y {1e3 * x[1]:.2f} mm, "
        f"yaw {np.rad2deg(x[5]):.2f} deg, "
        f"arm angles {np.round(np.rad2deg(res.optimal.arm_angles), 2).tolist()} deg"
    )


def main(n: int = 5, seeds: int = 32) -> None:
    print(f"load average {os.getloadavg()}")
    for name in ("kuka_lbr_iiwa_14_r820", "motoman_sia20d"):
        task = task_of(VENDOR / f"{name}.urdf")
        branch = task.robot.branch_names[0]
        print(
            f"{name:24s} evaluate with gradient: auto (8 branches + mixed) {_evaluate_ms(task):6.1f} ms {_load()}, "
            f"one branch {_evaluate_ms(task, branch):6.1f} ms {_load()}"
        )
    g = np.linspace(-0.05, 0.05, n)
    X = np.zeros((n * n, 6))
    X[:, 0], X[:, 1] = np.repeat(g, n), np.tile(g, n)
    for name in ("kuka_lbr_iiwa_14_r820", "motoman_sia20d"):
        task = task_of(VENDOR / f"{name}.urdf")
        for ik in (None, "damped"):
            rp.evaluate_many(task, X[:1], ik=ik)  # warm-up (seeds, compilation)
            t0 = time.perf_counter()
            res = rp.evaluate_many(task, X, ik=ik)
            dt = time.perf_counter() - t0
            label = ik or task.robot.ik_name
            best = float(np.min(res.time))
            print(
                f"{name:24s} {label:7s} {len(X) / dt:8.1f} cells/s {_load()}  "
                f"time at origin {res.time[n * n // 2]:.4f} s  "
                f"best of map {best:.4f} s"
            )
    if seeds:
        for name in ("kuka_lbr_iiwa_14_r820", "motoman_sia20d"):
            _global(name, seeds)
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5, int(sys.argv[2]) if len(sys.argv) > 2 else 32)
