"""Benchmark: robustness over an installation tolerance (+-5 mm / +-0.5 deg on all six DOFs), and ``--robust``.

``python benchmarks/bench_robust.py proof`` measures the validated estimate and the proven bound against the 5^k
grid plus 2000 random points at +-5/0.5, +-1/0.1 and +-0.5/0.05 (mm/deg), printed as the markdown rows of
docs/robustness.md's table; ``... sobol`` the issue's Sobol baseline both ways and the UR5's least 65-point
maximum over a grid of its whole base region (``sobol grid``: the grid alone); ``... claims`` asserts the checks moved
out of the tests (the S-800 robust optimum against the nominal one and the issue's Sobol figure, the UR5 with
``auto`` and ``mixed`` against a dense sample).

Run ``python benchmarks/bench_robust.py [auto|minimax|global] [fast]`` (auto by default; ``global`` takes
minutes on 2 busy cores; ``fast`` skips the Sobol reference, 33,000 evaluations per task). In one process,
for the planar paper task, the S-800 paper task, UR5 cycle and UR10 ceiling:

* the cost of the robustness report: ``Robustness.wall_time_s`` beside the optimize it is part of;
* ``--robust`` against the nominal optimize, wall clock of each in the same process (ratio);
* the certified worst case of the nominal and of the robust optimum, and the robust optimum's nominal time;
* the issue's baseline (:func:`sobol_reference`): 512 Sobol centres over the bounds (seed 0), each scored by
  the largest time over 65 box points (centre and the 64 corners of the 6-D box), the evaluator re-selecting
  the branch at each point (a sample, not a certificate), and the same with the program held; the best kept;
* the smallest 65-point maximum the polish (``optimize/box_minimax.py``) reaches with the program held
  (:func:`kept_minimax`): no upper bound of the worst case in those basins can be below it;
* the certificate against brute force: the maximum over the 3^6 grid of the box of the program's time at the
  robust optimum (the certificate must not be below it).

The load average is printed beside each figure (others share the machine; ratios are in one process).
"""

from __future__ import annotations

import os
import sys
import time
from itertools import product

import numpy as np
from scipy.stats import qmc

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.optimize.robust import box_points
from robot_placement.paper import task_path
from robot_placement.parallel import single_blas_thread
from robot_placement.poses import BASE_DOFS, vector_from_pose
from robot_placement.robustness import Program, default_tolerance, program_time

TASKS = ("planar2_paper", "s800_paper", "ur5_cycle", "ur10_ceiling")


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


def sobol_reference(task, delta: np.ndarray, keep_program: bool = False) -> tuple[float, np.ndarray]:
    """The issue's baseline: the best of 512 Sobol centres scored by their worst of 65 box points.

    The centres: ``scipy.stats.qmc.Sobol(d, scramble=True, seed=0)``, 512 points scaled to ``base.bounds`` of the
    free DOFs (the other DOFs at the task's base). The 65 box points of a centre: the centre and the 64 corners of
    the 6-D box +-delta. The score: the largest time over them, the task's branch selection re-selecting at each
    point (``keep_program=False``, the issue's wording: a sample, not a certificate), or with the program taught at
    the centre held at every point (``True``: what ``--robust`` optimizes). Returns (best score [s], its centre).
    """
    free = [BASE_DOFS.index(d) for d in task.free]
    lo = np.array([task.bounds[d][0] for d in task.free])
    hi = np.array([task.bounds[d][1] for d in task.free])
    Z = lo + qmc.Sobol(d=len(free), scramble=True, seed=0).random(512) * (hi - lo)
    X = np.tile(vector_from_pose(task.base), (len(Z), 1))
    X[:, free] = Z
    V = box_points(delta)
    ev = Evaluator(task)
    nominal = ev.evaluate_many(X)
    best, where = np.inf, None
    for i in np.nonzero(np.isfinite(nominal.time))[0]:
        if keep_program:
            prog = Program(task, ev.evaluate(X[i]))
            t = float(program_time(prog, prog.at(X[i] + V, jacobians=False)).max())
        else:
            t = float(ev.evaluate_many(X[i] + V).time.max())
        if t < best:
            best, where = t, X[i]
    return best, where


def kept_minimax(task, starts, delta: np.ndarray) -> float:
    """The smallest largest time over the 65 box points the polish reaches from each start with its program held.

    Every base's worst case over its box is at least its 65-point maximum, so no upper bound of a base in these
    basins can be below this figure: an upper bound of the worst case (``--robust``'s answer) is at least it.
    """
    from robot_placement.optimize.problem import Problem
    from robot_placement.optimize.robust import _minimax_polish

    best = np.inf
    for ev0 in starts:
        prob = Problem(task, ev0.base_vector, None)
        scale = np.array([delta[BASE_DOFS.index(d)] for d in task.free])
        z0 = np.asarray(ev0.base_vector, float)[prob.free]
        z, _ = _minimax_polish(prob, ev0, z0, delta, scale)
        if z is None:
            continue
        prog = Program(task, ev0)
        best = min(best, float(program_time(prog, prog.at(prob.full(z) + box_points(delta), jacobians=False)).max()))
    return best


def grid_max(task, result) -> float:
    """The program's largest time over the 3^6 grid of the box at the result's base (brute force)."""
    rb = result.robustness
    prog = Program(task, result.optimal)
    X = rb.base + np.array(list(product((-1.0, 0.0, 1.0), repeat=6))) * rb.tolerance
    return float(program_time(prog, prog.at(X, jacobians=False)).max())


def dense_max(prog, x: np.ndarray, delta: np.ndarray, n_random: int = 2000) -> float:
    """The program's largest time over the 5^k grid of the box plus random points (brute force)."""
    dofs = np.nonzero(delta > 0)[0]
    U = np.array(list(product(np.linspace(-1.0, 1.0, 5), repeat=dofs.size)))
    U = np.vstack([U, np.random.default_rng(0).uniform(-1.0, 1.0, (n_random, dofs.size))])
    X = np.tile(x, (len(U), 1))
    X[:, dofs] += U * delta[dofs]
    return float(program_time(prog, prog.at(X, jacobians=False)).max())


def proof_figures(method: str = "minimax") -> None:
    """The validated estimate and the proven bound at each robust optimum against the 5^k grid plus 2000 points.

    Prints the rows of docs/robustness.md's table "The bounds against brute force" as markdown (pasted as printed);
    the times are wall clocks [s] of ``certify_box`` alone (the validated estimate without, then with the proof),
    the load average beside each row.
    """
    from robot_placement.robustness import certify_box, prove_box, tolerance_vector

    print(
        "| task, box | brute force | validated estimate | proven bound (cells) | certify with the proof "
        "| the proof's share | interval kinematics alone | load |"
    )
    print("|---|---|---|---|---|---|---|---|")
    labels = dict(zip(TASKS, ("planar", "S-800", "UR5 cycle", "UR10 ceiling"), strict=True))
    for name in TASKS:
        task = rp.load_task(task_path(name))
        ev = rp.optimize(task, method, robust=True).optimal
        prog = Program(task, ev)
        x = ev.base_vector
        for mm, deg in ((5.0, 0.5), (1.0, 0.1), (0.5, 0.05)):
            delta = tolerance_vector([mm] * 3, [deg] * 3, task.planar)
            with single_blas_thread():
                t0 = time.perf_counter()
                est = certify_box(prog, x, delta, prove=False)
                t_est = time.perf_counter() - t0
                t0 = time.perf_counter()
                c = certify_box(prog, x, delta)
                t_all = time.perf_counter() - t0
                t0 = time.perf_counter()
                old = prove_box(prog, x, delta, affine=False)  # the interval kinematics, without the Taylor models
                t_old = time.perf_counter() - t0
                ref = dense_max(prog, x, delta)
            assert est.worst_time >= ref and c.worst_time >= ref
            bound = (
                f"{c.worst_time:.5f} s (+{100 * (c.worst_time / ref - 1):.3f} %, {c.proven_cells} cells)"
                if c.proven
                else f"not proven ({c.proven_cells} cell{'s' if c.proven_cells != 1 else ''})"
            )
            old_text = (
                f"{max(old.worst_time, est.sampled_worst):.5f} s ({old.cells} cells, {t_old:.3f} s)"
                if old.proven
                else f"not proven ({old.cells} cell{'s' if old.cells != 1 else ''}, {t_old:.3f} s)"
            )
            print(
                f"| {labels[name]}, +-{mm:g} mm / +-{deg:g} deg | {ref:.5f} s | {est.worst_time:.5f} s "
                f"(+{100 * (est.worst_time / ref - 1):.3f} %, {t_est:.3f} s) | {bound} | {t_all:.3f} s | "
                f"{t_all - t_est:.3f} s | {old_text} | {os.getloadavg()[0]:.1f} |"
            )
        sys.stdout.flush()


def sobol_figures(grid_only: bool = False) -> None:
    """The issue's Sobol baseline both ways (re-selected at each box point, the program held), and for the UR5 the
    least re-selected 65-point maximum over a 5 mm grid of the whole base region (no base can beat it); the grid is
    laid through the held minimum the polish finds from the nominal optimum (``grid_only``: the grid alone)."""
    from robot_placement.optimize.box_minimax import box_minimax
    from robot_placement.optimize.problem import Problem

    for name in [] if grid_only else TASKS[1:]:
        task = rp.load_task(task_path(name))
        delta = default_tolerance(task.planar)
        with single_blas_thread():
            again, _ = sobol_reference(task, delta)
            held, _ = sobol_reference(task, delta, keep_program=True)
        print(f"{name}: best of 512 Sobol centres: re-selected {again:.4f} s, program held {held:.4f} s [{load()}]")
    task = rp.load_task(task_path("ur5_cycle"))
    delta = default_tolerance(False)
    V = box_points(delta)
    ev0 = rp.optimize(task).optimal
    prob = Problem(task, ev0.base_vector, None)
    scale = np.array([delta[BASE_DOFS.index(d)] for d in task.free])
    with single_blas_thread():
        low = box_minimax(prob, ev0, np.asarray(ev0.base_vector)[prob.free], V, scale, 60)
        gx, gy = (low.z[i] + np.arange(-300.0, 300.0 + 1e-9, 5.0) * 1e-3 for i in (0, 1))
        gx, gy = gx[np.abs(gx) <= 0.3], gy[np.abs(gy) <= 0.3]  # base.bounds: +-300 mm
        X = np.tile(ev0.base_vector, (gx.size * gy.size, 1))
        X[:, :2] = np.array(list(product(gx, gy)))
        ev = Evaluator(task)
        T = np.concatenate(
            [
                ev.evaluate_many((X[a : a + 500, None] + V[None]).reshape(-1, 6)).time.reshape(-1, len(V)).max(axis=1)
                for a in range(0, len(X), 500)
            ]
        )
    i = int(np.argmin(T))
    print(
        f"ur5_cycle: least re-selected 65-point maximum over the 5 mm grid of the base region {T[i]:.5f} s at "
        f"{np.round(X[i, :2] * 1e3, 1)} mm; least with the program held (polish from the nominal optimum) "
        f"{low.value:.5f} s at {np.round(low.z * 1e3, 2)} mm [{load()}]"
    )


def check_claims() -> None:
    """The heavy checks moved out of tests/test_robustness.py (asserted here, run by hand)."""
    from robot_placement.optimize.problem import Problem
    from robot_placement.optimize.robust import robust_search

    task = rp.load_task(task_path("s800_paper"))
    nominal = rp.optimize(task, "minimax")
    prob = Problem(task, nominal.optimal.base_vector, None)
    _, optimal, rb, _, _ = robust_search(prob, [nominal.optimal], nominal.robustness.tolerance)
    assert rb.feasible and rb.worst_time < nominal.robustness.worst_time
    assert rb.worst_time < 1.0071  # the best of 512 Sobol centres scored by their worst of 65 box points
    assert optimal.time <= nominal.optimal.time * 1.015
    X = rb.base + np.array(list(product((-1.0, 0.0, 1.0), repeat=6))) * rb.tolerance
    many = Evaluator(task).evaluate_many(X, branch=optimal.branch)
    assert rb.worst_time >= many.time.max()
    print(f"S-800 robust optimum: worst {rb.worst_time:.5f} s < nominal's {nominal.robustness.worst_time:.5f} s, ok")
    ur5 = rp.load_task(task_path("ur5_cycle"))
    for branch in ("auto", "mixed"):
        from dataclasses import replace

        t = replace(ur5, branch=branch)
        r = rp.optimize(t, "minimax")
        prog = Program(t, r.optimal)
        ref = dense_max(prog, r.robustness.base, r.robustness.tolerance, n_random=300)
        assert r.robustness.worst_time >= ref and r.robustness.worst_time <= ref * 1.005
        print(f"UR5 cycle ({branch}): worst case {r.robustness.worst_time:.5f} s >= dense sample {ref:.5f} s, ok")


def main(method: str = "minimax", reference: bool = True) -> None:
    from robot_placement.robustness import certify_box

    for name in TASKS:
        task = rp.load_task(task_path(name))
        delta = default_tolerance(task.planar)
        t0, c0 = time.perf_counter(), time.process_time()
        nominal = rp.optimize(task, method)
        t_nominal, c_nominal = time.perf_counter() - t0, time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        robust = rp.optimize(task, method, robust=True)
        t_robust, c_robust = time.perf_counter() - t0, time.process_time() - c0
        rn, rr = nominal.robustness, robust.robustness
        print(
            f"{name} ({method}): optimize {t_nominal:.2f} s of which the robustness report "
            f"{rn.wall_time_s:.3f} s; --robust {t_robust:.2f} s = {t_robust / t_nominal:.2f}x nominal (wall), "
            f"{c_robust / c_nominal:.2f}x (CPU: {c_nominal:.2f} s, {c_robust:.2f} s) [{load()}]"
        )
        prog = Program(task, nominal.optimal)
        c0 = time.process_time()
        certify_box(prog, rn.base, rn.tolerance, prove=False)
        c1 = time.process_time()
        cp = certify_box(prog, rn.base, rn.tolerance)
        c2 = time.process_time()
        print(
            f"  the proof in the report adds {(c2 - c1) - (c1 - c0):.3f} s CPU (certificate {c1 - c0:.3f} s without, "
            f"{c2 - c1:.3f} s with; proven {cp.proven}, {cp.proven_cells} cells) [{load()}]"
        )
        print(
            f"  worst case (certified) nominal optimum {rn.worst_time:.5f} s -> robust optimum {rr.worst_time:.5f} s; "
            f"nominal time {nominal.optimal.time:.4f} s -> {robust.optimal.time:.4f} s "
            f"(+{100 * (robust.optimal.time / nominal.optimal.time - 1):.2f} %) [{load()}]"
        )
        moved = (rr.base - rn.base)[[BASE_DOFS.index(d) for d in task.free]]
        print(f"  the robust base moved by {np.round(moved * 1e3, 2)} mm/mrad along {task.free}")
        with single_blas_thread():
            if rr.feasible:
                print(f"  brute force 3^6 grid at the robust optimum: {grid_max(task, robust):.5f} s [{load()}]")
                print(f"  proven: {rr.certificate.proven} (robust optimum), {rn.certificate.proven} (nominal)")
            if reference and not task.planar:
                ref, _ = sobol_reference(task, delta)
                kept, _ = sobol_reference(task, delta, keep_program=True)
                low = kept_minimax(task, [nominal.optimal, robust.optimal], delta)
                print(
                    f"  Sobol baseline (512 centres, worst of 65 box points): re-selected {ref:.4f} s, "
                    f"program held {kept:.4f} s; robust optimum {rr.worst_time:.4f} s "
                    f"({'below' if rr.worst_time < ref else 'NOT below'} the baseline) [{load()}]"
                )
                print(
                    f"  smallest 65-point maximum with the program held (polish from both optima): {low:.5f} s; "
                    f"the robust optimum's bound is {100 * (rr.worst_time / low - 1):.3f} % above it [{load()}]"
                )
        sys.stdout.flush()


if __name__ == "__main__":
    if "proof" in sys.argv[1:]:
        proof_figures()
    elif "sobol" in sys.argv[1:]:
        sobol_figures("grid" in sys.argv[1:])
    elif "claims" in sys.argv[1:]:
        check_claims()
    else:
        main(sys.argv[1] if len(sys.argv) > 1 else "auto", "fast" not in sys.argv[2:])
