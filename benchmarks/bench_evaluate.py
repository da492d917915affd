"""Benchmark: the cost of one ``rp.evaluate`` (auto, with gradient) against baselines run in the same process.

Run ``python benchmarks/bench_evaluate.py`` (``--docs`` also writes the printed lines into docs/evaluation.md,
between its ``bench_evaluate`` markers). For the S-800 paper task and the UR5 cycle it prints, with the load
average beside each figure (a busy machine slows every side alike; the ratios are the figures). Times are the
CPU time of the benchmark's thread (:func:`clock`), not wall time:

- ``rp.evaluate(task, base, gradient=True)``: median over many calls after a first one [us];
- the previous path, run in the same process: the evaluator on the reference stages only
  (``single_fast = False``, what ``rp.evaluate`` ran before :mod:`robot_placement.evaluation.single`), timed in
  pairs with the fast one (A B A B ...), and the median of the pairs' ratios;
- the share of random bases around the task's own (within 0.3 of the distance to the first pose) that the fast
  path answers itself (the others, e.g. unreachable or singular ones, go to the reference path);
- ``Evaluator.evaluate`` of one reused evaluator (what the optimizers call) [us];
- a baseline written here: the closed-form IK of every pose at that base (``solver.solve_many`` on the
  targets of eq. 4-5) plus the paper time formula t = 2 max_i sqrt(|dq_i| / a_i) (eq. 1) of each move on
  the first solution of every pose, i.e. the least work any evaluation does (no branches, wraps,
  selection or gradient) [us], and the ratio of the evaluation to it;
- ``Evaluator.evaluate`` with the options selected one at a time (the path before the single-branch options
  were stacked as the rows of one batch, ``Evaluator._stacked``; the same floats) [us], and the ratio;
- the per-base cost of ``evaluate_many`` over 2048 bases near the task's base [us] (the batch
  machinery's cost spread over many bases), and the ratio.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
from docs_block import write_block

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator, targets_in_base
from robot_placement.evaluation.wraps import candidates
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

TASKS = ("s800_paper", "ur5_cycle")
CALLS = 300  # calls per median
BASES = 2048  # bases of the evaluate_many figure


def clock() -> float:
    """CPU seconds of this thread: on a shared machine the other jobs preempt the benchmark, which inflates its
    wall time by whole scheduler slices (several ms, as long as one evaluation) but not its CPU time."""
    return time.thread_time()


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


class Reference(Evaluator):
    """The evaluator on the reference stages only (the path before the fast one-base path)."""

    single_fast = False


def paired_us(f, g, calls: int = CALLS) -> tuple[float, float, float]:
    """Medians of f and g [us] timed in alternation after a first call of each, and the median ratio g / f."""
    f(), g()
    tf, tg = np.empty(calls), np.empty(calls)
    for i in range(calls):
        t0 = clock()
        f()
        t1 = clock()
        g()
        tg[i], tf[i] = clock() - t1, t1 - t0
    return float(np.median(tf) * 1e6), float(np.median(tg) * 1e6), float(np.median(tg / tf))


def median_us(f, calls: int = CALLS) -> float:
    """Median wall time of one call of f [us] after a first call (warm-up)."""
    f()
    ts = np.empty(calls)
    for i in range(calls):
        t0 = clock()
        f()
        ts[i] = clock() - t0
    return float(np.median(ts) * 1e6)


class PerOption(Reference):
    """The reference evaluator with every option selected alone, one batch of one base each."""

    def _select(self, sols, labels, R, p):
        c = candidates(self.task.robot, self.lanes, sols.u, sols.valid)
        return [self._option(c, sols, label, R, p) for label in labels]


def baseline(task, ev: Evaluator, x: np.ndarray):
    """The raw IK solve of every pose and the paper time of each move on the first valid solution [s]."""
    R, p = targets_in_base(task, x[None])
    s = ev.solver.solve_many(R[0], p[0], checked=False)
    first = np.argmax(s.valid, axis=1)
    q = task.robot.to_controller(s.u[np.arange(len(first)), first])
    a = task.time_model.accel if hasattr(task.time_model, "accel") else 1.0
    return sum(2.0 * float(np.max(np.sqrt(np.abs(q[j] - q[i]) / a))) for i, j in task.moves)


def fast_share(task, ev: Evaluator, rng: np.random.Generator, n: int = 200) -> float:
    """The share of n random bases near the task's own that the fast one-base path answers itself."""
    x = vector_from_pose(task.base)
    scale = 0.3 * float(np.linalg.norm(task.poses[0].translation - x[:3]))
    step = np.array([scale, scale, 0.0 if task.planar else scale, 0.0, 0.0, 0.5])
    single = ev._single_base()
    return float(np.mean([single.options(b) is not None for b in x + rng.uniform(-1, 1, (n, 6)) * step]))


def measure(name: str, rng: np.random.Generator) -> str:
    """The figures of one shipped task, as one printed line."""
    task = rp.load_task(task_path(name))
    base, x = task.base, vector_from_pose(task.base)
    ev, ref = Evaluator(task), Reference(task)
    t_api, t_prev, gain = paired_us(
        lambda: rp.evaluate(task, base, gradient=True), lambda: ref.evaluate(x, gradient=True)
    )
    load_pair = load()
    t_ev = median_us(lambda: ev.evaluate(x, gradient=True))
    t_raw = median_us(lambda: baseline(task, ev, x))
    share = fast_share(task, ev, rng)
    alone = PerOption(task)
    t_alone = median_us(lambda: alone.evaluate(x, gradient=True))
    X = x + rng.normal(scale=[0.02, 0.02, 0.02, 0, 0, 0.05], size=(BASES, 6))
    t0 = clock()
    rp.evaluate_many(task, X)
    t_many = (clock() - t0) / BASES * 1e6
    return (
        f"{name} ({len(task.poses)} poses, branch {task.branch}): rp.evaluate {t_api:,.0f} us against the "
        f"previous path {t_prev:,.0f} us (previous / now {gain:.1f}x, {load_pair}); Evaluator.evaluate "
        f"{t_ev:,.0f} us; raw IK + time formula {t_raw:,.0f} us (evaluate / raw {t_api / t_raw:.1f}x); fast path "
        f"taken at {share:.0%} of random bases; previous path with options one at a time {t_alone:,.0f} us; "
        f"evaluate_many {t_many:,.1f} us per base (evaluate / per base {t_api / t_many:.2f}x); {load()}"
    )


DOCS = Path(__file__).resolve().parents[1] / "docs" / "evaluation.md"


def write_docs(lines: list[str]) -> None:
    """Replace the figures between this benchmark's markers in docs/evaluation.md with the printed lines."""
    write_block(DOCS, "bench_evaluate", lines)


def main() -> None:
    lines = [f"machine: {os.cpu_count()} cores; {load()}"]
    print(lines[0])
    rng = np.random.default_rng(0)
    for name in TASKS:
        lines.append(measure(name, rng))
        print(lines[-1])
    if "--docs" in sys.argv[1:]:
        write_docs(lines)


if __name__ == "__main__":
    main()
