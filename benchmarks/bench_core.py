"""Benchmark: the compiled evaluation core against a fused numba bound and the numpy path, in one process.

Run ``python benchmarks/bench_core.py`` (``--full`` for the 10,000-base memory figure; the first run compiles
the kernels, minutes on a busy machine, then they load from numba's disk cache). Printed, with the load
average beside each figure (a busy machine slows every side alike; the ratios are the figures):

1. S-800 paper task (2 poses, OPW, paper time): cells/s of a *bound* written here (the OPW solutions from
   the core's own closed form, then only the in-limit 2-pi shifts of each lane and the paper time: no FK
   check, no branch test, no singularity test), of the project's ``evaluate_many`` (compiled core) and of
   its numpy path, for one branch and for ``auto`` (8 branches); the project / bound ratio, and the
   largest time difference of the bound against the project on the cells both reach.
2. Planar (2R closed form) and UR5 cycle (UR family): cells/s of the core (``evaluate_many``'s default),
   of the numpy path (``compiled=False``) and of ``time_map``; an M-20iA 3-pose cycle, ``mixed`` (the mixed
   core, :mod:`robot_placement.evaluation.compiled_mixed`, against the numpy path in wall and CPU time, and
   ``time_map`` below and above the compiled threshold) and ``auto`` (the core).
3. Per cell-pose cost of the compiled core from 2 to 1000 poses (S-800, ``auto``).
4. Peak memory (tracemalloc: numpy's arrays) of ``evaluate_many`` at 1000 poses x 8 branches x M bases.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
import tracemalloc

import numpy as np
from numba import njit, prange

import robot_placement as rp
from robot_placement.evaluation.compiled import kernel_inputs
from robot_placement.evaluation.compiled_kernel import _opw
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.paper import task_path

REPEATS = 3  # best of this many runs per figure
TWO_PI = 2.0 * math.pi


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


@njit(cache=True, parallel=True)
def bound_map(X, Rw, pw, geo, slots, lane_joint, lane_ctrl, lane_k, lo_u, hi_u, lo_c, hi_c, C, accel, out):
    """The least task time over the given slots and the lanes' in-limit shifts, 2-pose open task, per base [s]."""
    M = X.shape[0]
    L = lane_joint.shape[0]
    Kk = lane_k.shape[1]
    for mb in prange(M):
        us = np.empty((2, 8, 6))
        vs = np.zeros((2, 8), dtype=np.bool_)
        edge = np.zeros(1, dtype=np.int64)
        w = np.empty(36)  # the closed form's scratch
        R = np.empty((3, 3))
        p = np.empty(3)
        cw, sw = math.cos(X[mb, 3]), math.sin(X[mb, 3])
        cp, sp = math.cos(X[mb, 4]), math.sin(X[mb, 4])
        cr, sr = math.cos(X[mb, 5]), math.sin(X[mb, 5])
        Rb = np.array(
            [
                [cr * cp, cr * sp * sw - sr * cw, cr * sp * cw + sr * sw],
                [sr * cp, sr * sp * sw + cr * cw, sr * sp * cw - cr * sw],
                [-sp, cp * sw, cp * cw],
            ]
        )
        for n in range(2):
            for i in range(3):
                for j in range(3):
                    R[i, j] = Rb[0, i] * Rw[n, 0, j] + Rb[1, i] * Rw[n, 1, j] + Rb[2, i] * Rw[n, 2, j]
                p[i] = (Rb[0, i] * (pw[n, 0] - X[mb, 0]) + Rb[1, i] * (pw[n, 1] - X[mb, 1])) + Rb[2, i] * (
                    pw[n, 2] - X[mb, 2]
                )
            _opw(geo, R, p, us[n], vs[n], edge, w)
        best = np.inf
        Q = np.empty((2, 6))
        for s in slots:
            if not (vs[0, s] and vs[1, s]):
                continue
            for n in range(2):
                for i in range(6):
                    Q[n, i] = 0.0
                    for j in range(6):
                        Q[n, i] += C[i, j] * us[n, s, j]
            ok = True
            d = np.empty(6)
            for i in range(6):
                d[i] = abs(Q[1, i] - Q[0, i])
            for j in range(6):  # a joint that is not a lane: its one value within the limits
                lane = False
                for ln in range(L):
                    lane = lane or lane_joint[ln] == j
                for n in range(2):
                    if not lane and (us[n, s, j] < lo_u[j] or us[n, s, j] > hi_u[j]):
                        ok = False
                    if not lane and (Q[n, j] < lo_c[j] or Q[n, j] > hi_c[j]):
                        ok = False
            for ln in range(L):  # a lane: its least motion over the in-limit shifts at both ends
                j, i = lane_joint[ln], lane_ctrl[ln]
                dm = np.inf
                for ka in range(Kk):
                    xa, va = us[0, s, j] + TWO_PI * lane_k[ln, ka], Q[0, i] + TWO_PI * lane_k[ln, ka]
                    if xa < lo_u[j] or xa > hi_u[j] or va < lo_c[i] or va > hi_c[i]:
                        continue
                    for kb in range(Kk):
                        xb, vb = us[1, s, j] + TWO_PI * lane_k[ln, kb], Q[1, i] + TWO_PI * lane_k[ln, kb]
                        if lo_u[j] <= xb <= hi_u[j] and lo_c[i] <= vb <= hi_c[i]:
                            dm = min(dm, abs(vb - va))
                if dm == np.inf:
                    ok = False
                d[i] = dm
            if not ok:
                continue
            t = 0.0
            for i in range(6):
                t = max(t, 2.0 * math.sqrt(d[i] / accel[i]))
            best = min(best, t)
        out[mb] = best


def _grid(task, n: int) -> np.ndarray:
    b = task.bounds
    xs = np.linspace(*b.get("x", (-1.0, 1.0)), n)
    ys = np.linspace(*b.get("y", (-1.0, 1.0)), n)
    X = np.zeros((n * n, 6))
    X[:, 0], X[:, 1] = (a.ravel() for a in np.meshgrid(xs, ys))
    X[:, 2] = np.mean(b.get("z", (0.0, 0.0)))
    return X


def _best_rate(f, cells: int) -> float:
    best = np.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return cells / best


def s800_figures(n: int):
    task = rp.load_task(task_path("s800_paper"))
    ev = Evaluator(task)
    inp = kernel_inputs(ev)
    X = _grid(task, n)
    names = task.robot.branch_names
    one = "front-up-noflip"
    lo_u, hi_u = inp["lo_u"], inp["hi_u"]
    for label, branch, slots in (
        ("one branch", one, [int(np.nonzero(inp["label_map"] == names.index(one))[0][0])]),
        ("auto", "auto", list(range(8))),
    ):
        out = np.empty(len(X))
        args = (X, inp["Rw"], inp["pw"], inp["geo"], np.array(slots), inp["lane_joint"], inp["lane_ctrl"])
        args = (*args, inp["lane_k"], lo_u, hi_u, inp["lo_c"], inp["hi_c"], inp["C"], inp["accel"], out)
        bound_map(*args)  # compile / load
        r_bound = _best_rate(lambda a=args: bound_map(*a), len(X))
        ev.evaluate_many(X[:300], branch=branch, compiled=True)
        r_core = _best_rate(lambda b=branch: ev.evaluate_many(X, branch=b, compiled=True), len(X))
        sub = X[:: max(1, len(X) // 4000)]
        r_numpy = _best_rate(lambda b=branch, x=sub: ev.evaluate_many(x, branch=b, compiled=False), len(sub))
        res = ev.evaluate_many(X, branch=branch, compiled=True)
        both = np.isfinite(out) & res.reachable
        diff = float(np.max(np.abs(out[both] - res.time[both]))) if both.any() else float("nan")
        print(
            f"S-800 paper map, {label}: bound {r_bound:,.0f} cells/s, core {r_core:,.0f} "
            f"({r_core / r_bound:.1%} of the bound), numpy path {r_numpy:,.0f} (core / numpy "
            f"{r_core / r_numpy:.1f}x); {int(both.sum())} cells both reach, |bound - project| at most "
            f"{diff:.1e} s; {load()}"
        )


def other_figures():
    for name, n in (("planar2_paper", 201), ("ur5_cycle", 101)):
        task = rp.load_task(task_path(name))
        ev = Evaluator(task)
        X = _grid(task, n)
        if task.planar:
            X[:, 2] = 0.0
        ev.evaluate_many(X[:50])
        r_core = _best_rate(lambda e=ev, x=X: e.evaluate_many(x), len(X))
        sub = X[:: max(1, len(X) // 2000)]
        r_numpy = _best_rate(lambda e=ev, x=sub: e.evaluate_many(x, compiled=False), len(sub))
        r_map = _best_rate(lambda t=task, k=n: rp.time_map(t, n=k, progress=False), n * n)
        print(
            f"{name} (auto, {task.robot.ik.name}): core {r_core:,.0f} cells/s, numpy path {r_numpy:,.0f} "
            f"(core / numpy {r_core / r_numpy:.1f}x), time_map {r_map:,.0f} cells/s; {load()}"
        )
    mixed_figure()


def mixed_figure():
    """The M-20iA-like 3-pose cycle, ``mixed``: the mixed core against the numpy path (and ``auto`` on the core)."""
    path = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "vendor", "fanuc_m20ia.urdf")
    robot = rp.load_robot(path)
    q = np.deg2rad([[0, 10, -10, 0, -60, 0], [40, 30, 0, 30, -40, 20], [-30, 20, 20, -40, -70, -30]])
    poses = tuple(robot.tip_pose(u) for u in q)
    task = rp.Task(robot, poses, rp.PaperTimeModel(np.full(robot.nv, 10.0)), cycle=True, branch="mixed")
    task = dataclasses.replace(task, bounds={"x": (-0.3, 0.3), "y": (-0.3, 0.3)})
    rp.time_map(task, n=5, progress=False)
    r = _best_rate(lambda: rp.time_map(task, n=21, progress=False), 21 * 21)
    ev = Evaluator(task)
    X = _grid(task, 101)
    ev.evaluate_many(X[:50], branch="auto")
    r_auto = _best_rate(lambda: ev.evaluate_many(X, branch="auto"), len(X))
    ev.evaluate_many(X[:50], branch="mixed", compiled=True)  # compiles the mixed kernel on a first run
    t_cpu = time.process_time()
    r_core = _best_rate(lambda: ev.evaluate_many(X, branch="mixed"), len(X))
    cpu_core = (time.process_time() - t_cpu) / (REPEATS * len(X))
    sub = X[:: max(1, len(X) // 2000)]
    t_cpu = time.process_time()
    r_numpy = _best_rate(lambda: ev.evaluate_many(sub, branch="mixed", compiled=False), len(sub))
    cpu_numpy = (time.process_time() - t_cpu) / (REPEATS * len(sub))
    r_map = _best_rate(lambda: rp.time_map(task, n=41, progress=False), 41 * 41)
    fast = ev.evaluate_many(sub, branch="mixed", compiled=True)
    ref = ev.evaluate_many(sub, branch="mixed", compiled=False)
    both = fast.reachable & ref.reachable
    print(
        f"M-20iA-like 3-pose cycle ({robot.ik.name}): mixed core {r_core:,.0f} cells/s, numpy path {r_numpy:,.0f} "
        f"(core / numpy {r_core / r_numpy:.1f}x; CPU per cell {cpu_core * 1e6:.1f} vs {cpu_numpy * 1e6:.1f} us, "
        f"{cpu_numpy / cpu_core:.1f}x), time_map mixed {r:,.0f} cells/s at 21 x 21 (below the compiled "
        f"threshold: numpy) and {r_map:,.0f} at 41 x 41 (core); |core - numpy| <= "
        f"{np.max(np.abs(fast.time[both] - ref.time[both]), initial=0):.1e} s; auto {r_auto:,.0f} cells/s (core); "
        f"{load()}"
    )


def _many_poses(task, n: int):
    q0 = rp.evaluate(task).q[0]
    rng = np.random.default_rng(0)
    poses = [task.base * task.robot.tip_pose(q0 + rng.uniform(-0.3, 0.3, 6)) for _ in range(n)]
    return dataclasses.replace(task, poses=tuple(poses))


def pose_scaling(base_poses: int):
    task = rp.load_task(task_path("s800_paper"))
    rng = np.random.default_rng(1)
    for n in (2, 10, 100, 1000):
        t = _many_poses(task, n) if n > 2 else task
        M = max(256, base_poses // n)
        X = np.zeros((M, 6))
        X[:, :3] = rng.uniform(-0.05, 0.05, (M, 3))
        ev = Evaluator(t)
        ev.evaluate_many(X[:256], compiled=True)
        best = np.inf
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            res = ev.evaluate_many(X, compiled=True)
            best = min(best, time.perf_counter() - t0)
        print(
            f"S-800 auto, {n} poses x {M} bases: {best / (M * n) * 1e6:.2f} us per cell-pose "
            f"({res.reachable.mean():.0%} reachable); {load()}"
        )


def peak_memory(M: int):
    task = _many_poses(rp.load_task(task_path("s800_paper")), 1000)
    rng = np.random.default_rng(2)
    X = np.zeros((M, 6))
    X[:, :3] = rng.uniform(-0.05, 0.05, (M, 3))
    ev = Evaluator(task)
    for compiled in (True, False):
        Xm = X if compiled else X[: max(1, M // 20)]
        tracemalloc.start()
        t0 = time.perf_counter()
        ev.evaluate_many(Xm, compiled=compiled)
        dt = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        path = "core" if compiled else "numpy path"
        print(
            f"peak memory, 1000 poses x 8 branches x {len(Xm)} bases ({path}): {peak / 2**20:.0f} MiB "
            f"(budget 512 MiB), {dt:.1f} s; {load()}"
        )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the memory figure at 10,000 bases (minutes)")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores; numba threads {__import__('numba').config.NUMBA_NUM_THREADS}; {load()}")
    s800_figures(201)
    other_figures()
    pose_scaling(20_000)
    peak_memory(10_000 if args.full else 1_000)


if __name__ == "__main__":
    main()
