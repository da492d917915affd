"""Benchmark: the official UR descriptions (ur_description's UR5e and UR10), closed form against damped IK.

Run ``python benchmarks/bench_ur_descriptions.py`` (about two minutes on 2 cores). Issue 15: these
files write pi/2 as 1.570796327 and carry 2e-11 m offsets, and the UR family used to be rejected on
them, so they ran on the damped IK. For each arm, a closed 4-pose cycle (the tool0 poses of four
joint configurations, with the base at the origin; x, y and yaw free in +-300 mm, +-30 deg) is
timed both ways in one process:

* ``time_map`` cells per second on the robot's own IK (the UR closed form) and with ``ik="damped"``
  (on a smaller grid of the same box), their ratio and the largest time difference on the small grid;
* the wall time of ``optimize(task, "global")`` with the closed form and with the damped IK (a
  second copy of the robot whose solver is the damped one, as it was when the family was rejected).

Each figure is printed with the 1-minute load average beside it (``os.getloadavg()``): the machine
may be shared, and a load above the number of cores slows every figure alike.
"""

from __future__ import annotations

import dataclasses
import os
import time
import warnings
from pathlib import Path

import numpy as np

import robot_placement as rp
from robot_placement.ik import DampedSolver
from robot_placement.poses import pose_to_mm_deg
from robot_placement.task import task_from_dict

ROOT = Path(__file__).resolve().parents[1]
VENDOR = ROOT / "tests" / "data" / "vendor"
# joint configurations [deg] whose tool0 poses make the cycle (ur5_cycle's)
CONFIGS = ([10, -70, 80, -100, -90, 20], [60, -100, 100, -90, -80, 0], [-30, -60, 70, -110, -95, 40],
           [-60, -90, 110, -100, -90, -30])  # fmt: skip
N_FAST, N_DAMPED = 101, 9


def load_avg() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def cycle_task(name: str) -> rp.Task:
    """The 4-pose cycle of CONFIGS on a vendor copy, x y r free."""
    robot = rp.load_robot(VENDOR / f"{name}.urdf")
    poses = []
    for q in CONFIGS:
        xyz, wpr = pose_to_mm_deg(robot.tip_pose(np.deg2rad(q)))
        poses.append({"xyz": [float(v) for v in xyz], "wpr": [float(v) for v in wpr]})
    spec = {
        "name": f"{name}_cycle",
        "robot": str(VENDOR / f"{name}.urdf"),
        "poses": poses,
        "cycle": True,
        "time_model": {"kind": "paper", "accel": [120, 120, 150, 200, 200, 200]},
        "branch": "auto",
        "base": {"mount": "floor", "bounds": {"x": [-300, 300], "y": [-300, 300], "r": [-30, 30]}},
    }
    return task_from_dict(spec)


def cells_per_second(task, n: int, ik: str | None) -> tuple[float, rp.TimeMap]:
    """Cells per second of a fresh x-y time map (a new evaluator: no state carried over)."""
    t0 = time.perf_counter()
    m = rp.time_map(task, n=n, ik=ik, progress=False)
    return n * n / (time.perf_counter() - t0), m


def with_damped_ik(task) -> rp.Task:
    """The task on a second copy of its robot whose IK is the damped one (the fallback of a rejected family)."""
    robot = rp.load_robot(task.robot.urdf_path)
    robot._ik = DampedSolver(robot, "forced by the benchmark")
    return dataclasses.replace(task, robot=robot)


def global_wall(task, runs: int) -> tuple[rp.OptimizationResult, list[float], str]:
    rp.optimize(task, "minimax")  # warm-up: solver and seeds
    walls, load = [], load_avg()
    for _ in range(runs):
        r = rp.optimize(task, "global")
        walls.append(r.wall_time_s)
    return r, walls, load


def main() -> None:
    head = f"{'arm':<8}{'ik':<6}{'grid':>9}{'cells/s':>11}  {'':<10}{'damped':>9}  {'':<10}{'ratio':>7}"
    print(head + f"{'max |dt| [s]':>14}")
    tasks = {}
    for name in ("ur5e", "ur10"):
        task = cycle_task(name)
        tasks[name] = task
        assert task.robot.ik_name == "ur", task.robot.ik_note
        rp.time_map(task, n=3, progress=False)  # load and verify the solver once
        load_fast = load_avg()
        fast, _ = cells_per_second(task, N_FAST, None)
        load_slow = load_avg()
        slow, m_damped = cells_per_second(task, N_DAMPED, "damped")
        _, m_small = cells_per_second(task, N_DAMPED, None)
        both = m_small.reachable & m_damped.reachable
        same = np.array_equal(m_small.reachable, m_damped.reachable)
        dt = float(np.max(np.abs(m_small.times[both] - m_damped.times[both]), initial=0.0))
        print(
            f"{name:<8}{task.robot.ik_name:<6}{f'{N_FAST}x{N_FAST}':>9}{fast:>11.0f}  {load_fast:<10}{slow:>9.1f}  "
            f"{load_slow:<10}{fast / slow:>7.0f}{dt:>14.1e}{'' if same else '  reachability differs!'}"
        )
    print()
    for name, task in tasks.items():
        fast, walls_fast, load_fast = global_wall(task, 3)
        slow, walls_slow, load_slow = global_wall(with_damped_ik(task), 1)
        print(
            f"{name}: optimize --method global: ur {min(walls_fast):.2f}-{max(walls_fast):.2f} s over 3 runs "
            f"({load_fast}), damped {walls_slow[0]:.2f} s ({load_slow}), ratio {walls_slow[0] / min(walls_fast):.1f}; "
            f"optimum {fast.optimal.time:.4f} s (damped {slow.optimal.time:.4f} s)"
        )


if __name__ == "__main__":
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the copies have no meshes: nothing to warn about
        main()
