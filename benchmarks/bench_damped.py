"""Benchmark: time maps on the damped IK, the batched solver against the scalar loop, as cells/s and their ratio.

Run ``python benchmarks/bench_damped.py`` (about a minute on 2 cores). In one process, for each task:

* ``batched``: ``rp.time_map`` as it runs now (``DampedSolver.solve_many`` ->
  ``robot_placement.ik.damped.solve_branches_many``);
* ``scalar``: the same map with ``DampedSolver`` patched back to one :func:`solve_branches` per target and
  per-base calls (the damped path before the batched solver).

Tasks: the Franka panda (7 joints, redundant, one branch; its own solver is the damped IK) on a 21 x 21 map,
and the paper's S-800 task forced to the damped path (``ik="damped"``; a 6-joint arm with 8 branches, whose
evaluation keeps per-base calls with warm starts, so the batched solver sees the two poses of one base at a
time and hands them to the scalar loop). Each map is timed ``REPEAT`` times, alternating, and the best is
kept (wall clock and CPU time of this process; other load on the machine inflates the wall clock). The maps
of the two paths are checked to be identical.
"""

from __future__ import annotations

import time
from unittest import mock

import numpy as np

import robot_placement as rp
from robot_placement.ik import DampedSolver, solve_branches
from robot_placement.ik import _beyond_reach as beyond_reach
from robot_placement.paper import task_path

REPEAT = 3


def scalar_solve_many(self, R, p, warm=None, wanted=None, checked=True):
    """``DampedSolver.solve_many`` as it was: one scalar search per target (targets beyond reach skipped)."""
    import pinocchio as pin

    robot = self.robot
    names = robot.branch_names
    n, S = len(p), len(names)
    u = np.zeros((n, S, robot.nv))
    valid = np.zeros((n, S), dtype=bool)
    far = beyond_reach(robot, p)
    for i in range(n):
        if far[i]:
            continue
        found = solve_branches(robot, pin.SE3(R[i], p[i]), None if warm is None else warm[i], wanted)
        for b, sol in found.items():
            s = names.index(b)
            u[i, s], valid[i, s] = sol, True
    return rp.ik.IKSolutions(u, valid, np.where(valid, np.arange(S)[None, :], -1))


def scalar_path():
    """The damped path before the batched solver (per-base calls, a scalar search per target)."""
    return mock.patch.multiple(DampedSolver, solve_many=scalar_solve_many, batched=False)


def timed_map(task, n: int, ik: str | None):
    wall, cpu = time.perf_counter(), time.process_time()
    tmap = rp.time_map(task, n=n, ik=ik, progress=False)
    return tmap, time.perf_counter() - wall, time.process_time() - cpu


def compare(label: str, task, n: int, ik: str | None = None) -> float:
    rp.time_map(task, n=3, ik=ik, progress=False)  # load and cache (seeds, solver, kinematics)
    best = {"batched": [np.inf, np.inf], "scalar": [np.inf, np.inf]}
    maps = {}
    for _ in range(REPEAT):
        for path in ("scalar", "batched"):
            if path == "scalar":
                with scalar_path():
                    maps[path], wall, cpu = timed_map(task, n, ik)
            else:
                maps[path], wall, cpu = timed_map(task, n, ik)
            best[path] = [min(best[path][0], wall), min(best[path][1], cpu)]
    same = np.array_equal(maps["batched"].times, maps["scalar"].times)
    cells = n * n
    print(f"{label}: {n} x {n} map, {np.isfinite(maps['batched'].times).mean():.0%} of the cells reachable")
    for path in ("scalar", "batched"):
        wall, cpu = best[path]
        print(f"  {path:8s} {cells / wall:8.0f} cells/s wall   {cells / cpu:8.0f} cells/s CPU")
    ratio_wall = best["scalar"][0] / best["batched"][0]
    ratio_cpu = best["scalar"][1] / best["batched"][1]
    print(f"  ratio    {ratio_wall:8.2f} x wall      {ratio_cpu:8.2f} x CPU    maps identical: {same}")
    return ratio_wall


def panda_task():
    robot = rp.load_robot("panda")
    cfg = [np.array([0, -0.3, 0, -2.2, 0, 2.0, 0.8]), np.array([0.5, -0.1, 0.2, -2.0, 0.1, 1.9, 0.5])]
    return rp.Task(
        robot=robot,
        poses=tuple(robot.tip_pose(c) for c in cfg),
        time_model=rp.PaperTimeModel(np.full(7, 1.0)),
        bounds={"x": (-0.3, 0.3), "y": (-0.3, 0.3)},
    )


def main() -> None:
    compare("panda (damped IK, batched evaluation)", panda_task(), 21)
    compare("S-800 paper task, ik='damped' (per-base evaluation)", rp.load_task(task_path("s800_paper")), 11, "damped")


if __name__ == "__main__":
    main()
