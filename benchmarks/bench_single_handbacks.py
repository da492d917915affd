"""Benchmark: how often ``rp.evaluate(..., compiled=True)`` answers on the kernel, and how far from the numpy path.

Run ``python benchmarks/bench_single_handbacks.py`` (``--docs`` also writes the printed lines into
docs/evaluation.md, between its ``bench_single_handbacks`` markers). For the shipped S-800, UR5, UR10, IRB 2400
and planar tasks and a vendor KUKA KR 16 (three poses taught mid-range, open and cyclic), at ``BASES`` random
bases about the task's base (x, y, z within 0.15 of the reach, w and p within 0.2 rad, r within 0.6 rad; planar:
x, y and r), ``branch: auto`` with the gradient, it prints: the reachable bases (the numpy path's answer), how
many the compiled kernel answered (the others it hands back to the numpy path), how many of those carry a
mixed note (from the compiled mixed kernel), on how many a lane came out turned by 2 pi against the numpy path
(the same motions: two shift sequences between which rounding decides), and the largest differences from the
numpy path over the bases the kernel answered: time relative to the time, gradient relative to its largest
entry, configurations [rad] up to those whole turns. CPU seconds and the load average are printed beside.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np
from docs_block import write_block

import robot_placement as rp
from robot_placement.evaluation.evaluator import MIXED_NOTE_GAIN, Evaluator
from robot_placement.evaluation.single_compiled import compiled_single
from robot_placement.evaluation.wraps import lanes_of
from robot_placement.exceptions import RobotPlacementError
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

ROOT = Path(__file__).resolve().parents[1]
VENDOR = ROOT / "tests" / "data" / "vendor"
BASES = 400
CASES = [
    ("s800_paper", None),
    ("ur5_cycle", None),
    ("ur10_ceiling", None),
    ("abb_irb2400_floor", None),
    ("planar2_paper", None),
    ("kuka_kr16_2.urdf", False),
    ("kuka_kr16_2.urdf", True),
]


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def task_of(name: str, cycle: bool | None):
    """A shipped task, or three poses taught mid-range on a vendor arm (paper time model, 150 deg/s^2)."""
    if not name.endswith(".urdf"):
        return rp.load_task(task_path(name))
    robot = rp.load_robot(str(VENDOR / name))
    rng = np.random.default_rng(4)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    qs = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (3, robot.nv))
    task = rp.Task(robot, tuple(robot.tip_pose(q) for q in qs), rp.PaperTimeModel(np.full(robot.nv, np.deg2rad(150.0))))
    return dataclasses.replace(task, cycle=bool(cycle))


def bases(task, n: int, seed: int = 11) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = vector_from_pose(task.base)
    reach = task.robot.chain.reach
    step = np.array([0.15 * reach, 0.15 * reach, 0.0 if task.planar else 0.15 * reach, 0.2, 0.2, 0.6])
    if task.planar:
        step[3:5] = 0.0
    return np.vstack([x, x + rng.uniform(-1, 1, size=(n - 1, 6)) * step])


def turned(c: np.ndarray, r: np.ndarray, columns) -> tuple[np.ndarray, bool]:
    """c with each lane column moved by the whole turn nearest r's first row; whether any was moved."""
    c = np.array(c, dtype=float)
    moved = False
    for j in columns:
        k = np.round((c[0, j] - r[0, j]) / (2 * np.pi))
        moved |= bool(k != 0)
        c[:, j] -= 2 * np.pi * k
    return c, moved


def measure(name: str, cycle: bool | None) -> str:
    task = task_of(name, cycle)
    ev = Evaluator(task)
    single = compiled_single(ev, "auto", MIXED_NOTE_GAIN)
    lanes = lanes_of(task.robot)
    cpu0, start = time.process_time(), load()
    reach = taken = noted = turns = 0
    dt = dg = dq = 0.0
    for x in bases(task, BASES):
        try:
            r = ev.evaluate(x, gradient=True)
        except RobotPlacementError:
            continue
        reach += 1
        c = single.evaluate(x, gradient=True)
        if c is None:
            continue
        taken += 1
        noted += c.mixed_time is not None
        q, moved = turned(c.q, r.q, lanes.joint)
        turns += moved
        dt = max(dt, abs(c.time - r.time) / r.time)
        dg = max(dg, float(np.abs(c.gradient - r.gradient).max() / np.abs(r.gradient).max()))
        dq = max(dq, float(np.abs(q - r.q).max()))
    label = name if cycle is None else f"{name} ({'cyclic' if cycle else 'open'})"
    return (
        f"{label}: {reach} of {BASES} bases reachable; the kernel answers {taken} ({taken / max(reach, 1):.0%}), "
        f"{noted} with a mixed note, {turns} with a lane turned by 2 pi; largest |time - numpy| / time {dt:.1e}, "
        f"gradient {dg:.1e} of its largest entry, |q - numpy| {dq:.1e} rad; {time.process_time() - cpu0:.1f} s CPU; "
        f"{start} -> {load()}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--docs", action="store_true", help="write the printed lines into docs/evaluation.md")
    args = parser.parse_args()
    lines = [f"machine: {os.cpu_count()} cores; {load()}"]
    print(lines[0])
    for name, cycle in CASES:
        lines.append(measure(name, cycle))
        print(lines[-1], flush=True)
    if args.docs:
        write_block(ROOT / "docs" / "evaluation.md", "bench_single_handbacks", lines)


if __name__ == "__main__":
    main()
