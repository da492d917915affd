"""``auto`` on redundant arms: its settings against the previous ones, on many Panda tasks and bases (issue 21).

``python benchmarks/bench_auto_redundant.py [CASE ...]`` runs ``optimize(task, "auto")`` twice per case in one
process: with ``auto.PREVIOUS_REDUNDANT`` (32 seeds each evaluated exactly, 3 basins polished, the initial base
polished again on its other branches; the settings of the previous stop) and with ``auto.AUTO_GLOBAL_REDUNDANT``
(the seeds screened, 2 basins). It prints the time found [s] by each, the CPU time [s] (time.process_time: what a
loaded machine inflates least) and wall time [s] of each, their CPU ratio, and the load average (os.getloadavg())
beside each row. Both rows share the lazy best iterates' evaluation with their gradient (minimax._best_visited),
which changes no time.

The cases: the shipped ``panda_floor`` from its initial base and from 4 random ones inside its bounds, and 7
random Panda tasks (3-5 poses through the tips of random configurations within +-35 % of the joint ranges around
their middle, open and cycles, x, y in +-100 mm and the yaw in +-30 deg free, panda_floor's accelerations);
``iiwa_cycle`` (an SRS arm, the KUKA iiwa's 3-pose cycle of tests/evaluation/test_redundancy.py, ~15 s a run) only
when named.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FREE = {"free": ["x", "y", "r"], "bounds": {"x": [-100, 100], "y": [-100, 100], "r": [-30, 30]}}
ACCEL = [150, 75, 100, 125, 150, 200, 200]  # deg/s^2, panda_floor's
RANDOM = ((5, 4, True), (6, 3, False), (8, 5, False), (11, 3, True), (12, 4, False), (13, 3, False), (14, 4, True))


def _through(robot_name: str, robot, qs, cycle: bool, accel) -> object:
    """A task (paper time model, x, y, r free) through the tips of configurations qs [rad]."""
    from robot_placement.poses import pose_to_mm_deg
    from robot_placement.task import task_from_dict

    poses = []
    for q in qs:
        xyz, wpr = pose_to_mm_deg(robot.tip_pose(q))
        poses.append({"xyz": [float(v) for v in xyz], "wpr": [float(v) for v in wpr]})
    spec = {"robot": robot_name, "poses": poses, "cycle": cycle, "time_model": {"kind": "paper", "accel": accel}}
    return task_from_dict(spec | {"base": dict(FREE), "branch": "auto"})


def cases() -> dict:
    """The benchmark's tasks by name (module docstring)."""
    import robot_placement as rp
    from robot_placement.poses import pose_from_vector
    from robot_placement.task import load_task

    out = {}
    floor = load_task(ROOT / "robot_placement" / "tasks" / "panda_floor.yaml")
    out["panda_floor"] = floor
    rng = np.random.default_rng(21)
    for i in range(4):
        x = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0, 0.0, 0.0, rng.uniform(-0.5, 0.5)])
        out[f"panda_floor@base{i}"] = replace(floor, base=pose_from_vector(x))
    panda = rp.load_robot("panda")
    lo, hi = panda.urdf_lower, panda.urdf_upper
    for seed, n, cycle in RANDOM:
        r = np.random.default_rng(seed)
        qs = [0.5 * (lo + hi) + r.uniform(-0.35, 0.35, 7) * (hi - lo) for _ in range(n)]
        out[f"panda_random{seed}_{n}{'cycle' if cycle else 'open'}"] = _through("panda", panda, qs, cycle, ACCEL)
    return out


def iiwa_cycle():
    """The SRS arm's case (tests/evaluation/test_redundancy.py's cycle, x, y, r free)."""
    import robot_placement as rp

    iiwa = rp.load_robot(ROOT / "tests" / "data" / "vendor" / "kuka_lbr_iiwa_14_r820.urdf")
    qs = np.deg2rad([[0, 40, 0, -70, 0, 50, 0], [50, 30, 10, -90, 20, 40, 30], [-40, 50, -10, -60, -20, 60, -30]])
    return _through(str(iiwa.urdf_path), iiwa, qs, True, [150, 150, 200, 200, 250, 250, 300])


def main(names: list[str]) -> None:
    warnings.simplefilter("ignore")
    sys.path.insert(0, str(ROOT))
    import importlib

    import robot_placement as rp

    auto = importlib.import_module("robot_placement.optimize.auto")
    import scipy.optimize  # noqa: F401  (imported before the clocks start)
    from scipy.stats import qmc  # noqa: F401

    now = auto.AUTO_GLOBAL_REDUNDANT
    every = cases()
    if "iiwa_cycle" in names:
        every["iiwa_cycle"] = iiwa_cycle()
    head = f"{'case':<24}{'before [s]':>12}{'now [s]':>12}{'cpu before':>12}{'cpu now':>9}{'wall before':>13}"
    print(f"{head}{'wall now':>10}{'cpu ratio':>11}{'load':>7}")
    ratios = []
    for name in names or list(every):
        task = every[name]
        rp.optimize(task, "minimax", max_iterations=2)  # the kernels loaded, the caches of the closed forms warm
        row = {}
        for label, options in (("before", auto.PREVIOUS_REDUNDANT), ("now", now)):
            auto.AUTO_GLOBAL_REDUNDANT = options
            t0, c0 = time.perf_counter(), time.process_time()
            r = rp.optimize(task, "auto")
            row[label] = (r.optimal.time, time.process_time() - c0, time.perf_counter() - t0)
        auto.AUTO_GLOBAL_REDUNDANT = now
        (tb, cb, wb), (tn, cn, wn) = row["before"], row["now"]
        ratios.append(cn / cb)
        print(f"{name:<24}{tb:>12.6f}{tn:>12.6f}{cb:>12.3f}{cn:>9.3f}{wb:>13.3f}{wn:>10.3f}{cn / cb:>11.2f}"
              f"{os.getloadavg()[0]:>7.1f}", flush=True)  # fmt: skip
    print(f"CPU ratio now / before: median {np.median(ratios):.2f}, range {min(ratios):.2f}-{max(ratios):.2f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    known = [*(["panda_floor"] + [f"panda_floor@base{i}" for i in range(4)])]
    known += [f"panda_random{s}_{n}{'cycle' if c else 'open'}" for s, n, c in RANDOM] + ["iiwa_cycle"]
    unknown = [a for a in args if a not in known]
    if unknown or "-h" in args or "--help" in args:
        print("usage: python benchmarks/bench_auto_redundant.py [CASE ...]  (default: every case but iiwa_cycle)")
        print(f"cases: {', '.join(known)}")
        sys.exit(2 if unknown and not {"-h", "--help"} & set(args) else 0)
    main(args)
