"""evaluate_many under a memory budget: batches sized by the real footprint, the same numbers."""

import dataclasses
import tracemalloc

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import BYTES_PER_IK_VALUE, Evaluator, batch_bases
from robot_placement.paper import task_path


def _many_pose_task(n_poses: int):
    """The S-800 paper task with n_poses poses: FK of configurations around its first solution."""
    task = rp.load_task(task_path("s800_paper"))
    q0 = rp.evaluate(task).q[0]
    rng = np.random.default_rng(7)
    poses = [task.base * task.robot.tip_pose(q0 + rng.uniform(-0.3, 0.3, task.robot.nv)) for _ in range(n_poses)]
    return dataclasses.replace(task, poses=tuple(poses))


def _same(a, b):
    for name in ("time", "reachable", "branch", "pose_branches", "limiting_joint", "move_times", "singular"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.branch_times, b.branch_times)


def test_batch_bases():
    # 10 MB left after 2 MB of results, 1 MB a base: 8 bases; never below 1, never above the small-task batch
    assert batch_bases(2**20, 2 * 2**20, 10 * 2**20, 2048) == 8
    assert batch_bases(2**30, 0, 2**20, 2048) == 1
    assert batch_bases(1, 0, 2**30, 2048) == 2048


def test_footprint_counts_poses_slots_joints():
    task = _many_pose_task(30)
    ev = Evaluator(task)
    assert ev.slots() == 8  # OPW: 8 closed-form solutions per target
    assert ev.bytes_per_base() == 30 * 8 * 6 * BYTES_PER_IK_VALUE


@pytest.mark.parametrize("branch", ["auto", "front-up-noflip", "mixed"])
def test_peak_memory_under_budget_and_same_numbers(branch):
    task = _many_pose_task(20)
    rng = np.random.default_rng(3)
    X = np.zeros((24, 6))
    X[:, :3] = rng.uniform(-0.05, 0.05, (24, 3))
    budget = 3 * 2**20  # 3 MiB: 6 bases a batch for these 20 poses (0.47 MiB a base by the footprint)
    ev = Evaluator(task)
    ev.slots()  # the solver's one-target probe, outside the measurement
    done = []
    tracemalloc.start()
    try:
        chunked = ev.evaluate_many(X, branch=branch, memory_budget=budget, progress=done.append, compiled=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert done == [6, 12, 18, 24]
    assert peak < budget, f"peak {peak / 2**20:.2f} MiB over the {budget / 2**20:.0f} MiB budget"
    whole = Evaluator(task).evaluate_many(X, branch=branch, memory_budget=2**40, compiled=False)  # one batch of 24
    assert chunked.reachable.sum() > 12
    _same(chunked, whole)


def test_budget_must_be_positive():
    task = rp.load_task(task_path("s800_paper"))
    with pytest.raises(rp.TaskError, match="memory_budget"):
        rp.evaluate_many(task, np.zeros((2, 6)), memory_budget=0)
