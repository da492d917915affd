"""Redundant 7R arms: map cells/s and task time with the optimized arm angle (srs) against the damped IK.

Run: ``PYTHONPATH=. python benchmarks/bench_redundant.py [n]`` (an n x n map over +-50 mm, default 5).
The task: 3 poses of the arm (FK of fixed configurations at the base origin), a cycle, paper time model.
"""

from __future__ import annotations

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


def main(n: int = 5) -> None:
    print(f"load average {os.getloadavg()}")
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
                f"{name:24s} {label:7s} {len(X) / dt:8.1f} cells/s  time at origin {res.time[n * n // 2]:.4f} s  "
                f"best of map {best:.4f} s"
            )
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
