"""Benchmark: the cost of one ``rp.evaluate`` (auto, with gradient) against baselines run in the same process.

Run ``python benchmarks/bench_evaluate.py``. For the S-800 paper task and the UR5 cycle it prints, with the
load average beside each figure (a busy machine slows every side alike; the ratios are the figures):

- ``rp.evaluate(task, base, gradient=True)``: median over many calls after a first one [us];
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
import time

import numpy as np

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator, targets_in_base
from robot_placement.evaluation.wraps import candidates
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

TASKS = ("s800_paper", "ur5_cycle")
CALLS = 300  # calls per median
BASES = 2048  # bases of the evaluate_many figure


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def median_us(f, calls: int = CALLS) -> float:
    """Median wall time of one call of f [us] after a first call (warm-up)."""
    f()
    ts = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        f()
        ts[i] = time.perf_counter() - t0
    return float(np.median(ts) * 1e6)


class PerOption(Evaluator):
    """The evaluator with every option selected alone, one batch of one base each (the reference path)."""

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


def measure(name: str, rng: np.random.Generator) -> str:
    """The figures of one shipped task, as one printed line."""
    task = rp.load_task(task_path(name))
    base, x = task.base, vector_from_pose(task.base)
    ev = Evaluator(task)
    t_api = median_us(lambda: rp.evaluate(task, base, gradient=True))
    t_ev = median_us(lambda: ev.evaluate(x, gradient=True))
    t_raw = median_us(lambda: baseline(task, ev, x))
    alone = PerOption(task)
    t_alone = median_us(lambda: alone.evaluate(x, gradient=True))
    X = x + rng.normal(scale=[0.02, 0.02, 0.02, 0, 0, 0.05], size=(BASES, 6))
    t0 = time.perf_counter()
    rp.evaluate_many(task, X)
    t_many = (time.perf_counter() - t0) / BASES * 1e6
    return (
        f"{name} ({len(task.poses)} poses, branch {task.branch}): rp.evaluate {t_api:,.0f} us, "
        f"Evaluator.evaluate {t_ev:,.0f} us; raw IK + time formula {t_raw:,.0f} us "
        f"(evaluate / raw {t_api / t_raw:.0f}x); options one at a time {t_alone:,.0f} us "
        f"(Evaluator.evaluate / that {t_ev / t_alone:.2f}x); evaluate_many {t_many:,.1f} us per base "
        f"(evaluate / per base {t_api / t_many:.1f}x); {load()}"
    )


def main() -> None:
    print(f"machine: {os.cpu_count()} cores; {load()}")
    rng = np.random.default_rng(0)
    for name in TASKS:
        print(measure(name, rng))


if __name__ == "__main__":
    main()
