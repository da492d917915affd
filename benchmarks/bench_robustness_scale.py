"""Benchmark: the robustness of a long program's optimum, held fast path (held.py) against the reference path.

Run ``python benchmarks/bench_robustness_scale.py`` (``--sizes 100 300``, ``--budget 120``). For each of
bench_scale.py's tasks (tests/optimize/scale_tasks.py: S-800 and UR10, open single-branch and cyclic
mixed, and the reverse), minimax's optimum (the method's own time, as bench_scale prints it), then
:func:`robot_placement.robustness.robustness` of it twice in the same process: with held.py (each pose's one
IK slot solved and checked, the held wraps' selection for a long mixed program's branch switches) and with the
reference path (every slot FK-checked, the exact mixed selection at every scanned base; stopped after
``--budget`` s). The two must agree on the certificate (worst case, feasibility, cells, proven) and on every
event that is not a mixed branch switch; the table says so (``same``). Load average beside every figure; the CPU
columns (time.process_time) are the method's and the held robustness's, in this process, with
``--no-reference`` the cheap run (``--rows 0 1 --sizes 100 300 1000``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_scale import load, method_only, timed  # noqa: E402
from robot_placement import held  # noqa: E402
from robot_placement.robustness import robustness  # noqa: E402
from tests.optimize.scale_tasks import scale_task  # noqa: E402

ROWS = (("s800", False, "single"), ("ur10", True, "single"), ("s800", True, "mixed"), ("ur10", False, "mixed"))


def reference(fn):
    """Run fn with the held fast path off (Program.at's reference path, the exact mixed selection per base)."""
    saved = held.held_slots
    held.held_slots = lambda prog: None
    try:
        return fn()
    finally:
        held.held_slots = saved


def same(a, b) -> str:
    """Whether two robustness answers agree: the certificate exactly, the events (mixed switches apart)."""
    ca, cb = a.certificate, b.certificate
    cert = (ca.worst_time, ca.feasible, ca.cells, ca.proven, ca.sampled_worst) == (
        cb.worst_time,
        cb.feasible,
        cb.cells,
        cb.proven,
        cb.sampled_worst,
    )
    ev = all(
        (x.distance, x.kind, x.pose, x.joint) == (y.distance, y.kind, y.pose, y.joint)
        for x, y in zip(a.events, b.events, strict=True)
    )
    return "same" if cert and ev else ("cert same" if cert else "DIFFERS")


def _event(e) -> str:
    if e.distance is None:
        return "none"
    unit = 1e-3 if e.dof in "xyz" else 3.141592653589793 / 180
    return f"{e.distance / unit:.4g} {'mm' if e.dof in 'xyz' else 'deg'} {e.kind} pose {e.pose + 1}"


def shipped() -> None:
    """The robustness of minimax's optimum on the shipped tasks, held and reference (issue 20: at most 0.2 s)."""
    import time

    import robot_placement as rp
    from robot_placement.paper import task_path

    print("== shipped tasks: robustness of minimax's optimum (second call), held and reference")
    for name in ("s800_paper", "planar2_paper", "ur5_cycle", "ur10_ceiling", "abb_irb2400_floor"):
        task = rp.load_task(task_path(name))
        ev = rp.optimize(task, "minimax").optimal
        robustness(task, ev)
        t = time.perf_counter()
        a = robustness(task, ev)
        t_held = time.perf_counter() - t
        t = time.perf_counter()
        b = reference(lambda task=task, ev=ev: robustness(task, ev))
        t_ref = time.perf_counter() - t
        print(f"{name:<20} held {t_held:6.3f} s  reference {t_ref:6.3f} s  {same(a, b)}  {load()}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300])
    ap.add_argument("--budget", type=float, default=120.0)
    ap.add_argument("--rows", type=int, nargs="*", default=None, help="indices of ROWS (default: all)")
    ap.add_argument("--shipped", action="store_true", help="only the shipped tasks")
    ap.add_argument("--no-reference", action="store_true", help="skip the reference path (the held path's CPU only)")
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores, {load()}")
    if args.shipped:
        shipped()
        return
    print(f"{'task':<34} {'method':>7} {'held':>7} {'ref':>8} {'ref/held':>8} {'held/method':>11}  answer", end="")
    print(f"  {'CPU: method':>11} {'held':>6} {'held/method':>11}")
    for n in args.sizes:
        for r, (robot, cycle, kind) in enumerate(ROWS):
            if args.rows is not None and r not in args.rows:
                continue
            task = scale_task(robot, n, cycle, kind)
            c = time.process_time()
            res = method_only(task, "minimax")
            c_method = time.process_time() - c
            ev = res.optimal
            c = time.process_time()
            fast, t_fast = timed(lambda task=task, ev=ev: robustness(task, ev))
            c_fast = time.process_time() - c
            ref, t_ref = (None, 0.0)
            if not args.no_reference:
                ref, t_ref = timed(lambda task=task, ev=ev: reference(lambda: robustness(task, ev)), args.budget)
            ref_s = f"{t_ref:8.2f}" if ref else f">{args.budget:7.0f}"
            ratio = f"{t_ref / t_fast:8.1f}" if ref else f">{args.budget / t_fast:7.1f}"
            if args.no_reference:
                ref_s = ratio = f"{'-':>8}"
            verdict = same(fast, ref) if ref else "(reference not run)" if args.no_reference else "(reference stopped)"
            print(
                f"{task.name:<34} {res.wall_time_s:7.2f} {t_fast:7.2f} {ref_s} {ratio} "
                f"{t_fast / res.wall_time_s:11.2f}  {verdict}  {c_method:11.2f} {c_fast:6.2f} {c_fast / c_method:11.2f}"
                f"  {load()}",
                flush=True,
            )
            if ref:
                for x, y in zip(fast.events, ref.events, strict=True):
                    if (x.distance, x.kind, x.pose) != (y.distance, y.kind, y.pose):
                        print(f"    {x.direction:+d}{x.dof}: held {_event(x)}; reference {_event(y)}")


if __name__ == "__main__":
    main()
