"""Benchmark: time maps on the damped IK, the compiled many-target solver against the Pinocchio loop.

Run ``python benchmarks/bench_damped.py`` (about half a minute on 2 cores; the first run also compiles the
LM, about 10 s, cached on disk afterwards). In one process, on the Franka panda (7 joints, redundant, here
without its branch tests: one branch, and ``ik="damped"``, its own solver being the ``panda`` closed form), a
21 x 21 map:

* ``batched``: ``rp.time_map`` as it runs now (``DampedSolver.solve_many`` ->
  ``robot_placement.ik.damped.solve_branches_many``, the compiled LM of ``robot_placement/ik/lm_kernel.py``);
* ``scalar``: the same map with ``DampedSolver`` patched back to one Pinocchio :func:`solve_branches` per
  target and per-base calls (the damped path before the batched solver).

Each map is timed ``REPEAT`` times, alternating, and the best is kept (wall clock and CPU time of this
process; other load on the machine inflates the wall clock). The two maps must reach the same cells with the
same times to rounding (the compiled LM solves its damped system by Cholesky, Pinocchio's path by LU).
Arms with several branches keep the per-base Pinocchio search with warm starts (``ik="damped"`` on the S-800),
so they are not compared here.
"""

from __future__ import annotations

import time
from unittest import mock

import numpy as np

import robot_placement as rp
from robot_placement.ik import DampedSolver, solve_branches
from robot_placement.ik import _beyond_reach as beyond_reach
from robot_placement.robot.robot import Robot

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
    a, b = maps["batched"].times, maps["scalar"].times
    same_reach = np.array_equal(np.isfinite(a), np.isfinite(b))
    both = np.isfinite(a) & np.isfinite(b)
    dt = float(np.max(np.abs(a[both] - b[both]), initial=0.0))
    cells = n * n
    print(f"{label}: {n} x {n} map, {np.isfinite(maps['batched'].times).mean():.0%} of the cells reachable")
    for path in ("scalar", "batched"):
        wall, cpu = best[path]
        print(f"  {path:8s} {cells / wall:8.0f} cells/s wall   {cells / cpu:8.0f} cells/s CPU")
    ratio_wall = best["scalar"][0] / best["batched"][0]
    ratio_cpu = best["scalar"][1] / best["batched"][1]
    print(
        f"  ratio    {ratio_wall:8.2f} x wall      {ratio_cpu:8.2f} x CPU    "
        f"same reachable cells: {same_reach}, max |dt| {dt:.1e} s"
    )
    return ratio_wall


def panda_task():
    # without its branch tests (ik/panda.py gives it 8): the one-branch redundant arm of the compiled damped path
    loaded = rp.load_robot("panda")
    robot = Robot(loaded.name, loaded.model, loaded.tip, branch_tests=())
    cfg = [np.array([0, -0.3, 0, -2.2, 0, 2.0, 0.8]), np.array([0.5, -0.1, 0.2, -2.0, 0.1, 1.9, 0.5])]
    return rp.Task(
        robot=robot,
        poses=tuple(robot.tip_pose(c) for c in cfg),
        time_model=rp.PaperTimeModel(np.full(7, 1.0)),
        bounds={"x": (-0.3, 0.3), "y": (-0.3, 0.3)},
    )


def main() -> None:
    compare("panda (damped IK, batched evaluation)", panda_task(), 21, ik="damped")


if __name__ == "__main__":
    main()
