"""The fast one-base ``auto`` path (evaluation/single.py) against the reference path and against brute force.

``Evaluator.evaluate`` takes :class:`SingleBase` where it applies; the same evaluator with ``single_fast = False``
runs the reference stages (``Evaluator._options``). Every field of the two answers must be equal bit for bit, at
reachable, unreachable and singular bases of every shipped task with a closed form; the times must also be the
least over every 2-pi wrap of every branch's solutions (brute force on the FK-checked IK solutions), and the
gradient must match central differences of the time.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import MIXED_NOTE_GAIN, Evaluator
from robot_placement.evaluation.single import SingleBase
from robot_placement.exceptions import RobotPlacementError
from robot_placement.files import read_yaml
from robot_placement.paper import task_path
from robot_placement.poses import pose_from_vector, vector_from_pose
from robot_placement.task import task_from_dict

from ..conftest import assert_jacobian, task_through

TASKS = ("abb_irb2400_floor", "planar2_paper", "s800_fanuc", "s800_paper", "ur10_ceiling", "ur5_cycle")


class Reference(Evaluator):
    """The evaluator on the reference stages only."""

    single_fast = False


def _answer(ev: Evaluator, x: np.ndarray):
    """Every field of ``ev.evaluate(x, gradient=True)`` as plain values, or the error's type and text."""
    try:
        e = ev.evaluate(x, gradient=True)
    except RobotPlacementError as err:
        return (type(err).__name__, str(err))
    moves = [(m.start, m.end, m.dq.tolist(), m.joint_times.tolist(), m.limiting_joint, m.time) for m in e.moves]
    return (
        e.time, e.branch, e.q.tolist(), e.q_controller.tolist(), moves, e.gradient.tolist(),
        e.joint_jacobians.tolist(), e.branch_times, e.pose_branches, e.singular_poses, e.mixed_time, e.notes,
        e.base_vector.tolist(), e.ik,
    )  # fmt: skip


def _bases(task, n: int, seed: int) -> np.ndarray:
    """Random bases around the task's own, up to 0.4 of the distance to its first pose away (some unreachable)."""
    rng = np.random.default_rng(seed)
    x = vector_from_pose(task.base)
    scale = 0.4 * float(np.linalg.norm(task.poses[0].translation - x[:3]))
    step = np.array([scale, scale, 0.0 if task.planar else scale, 0.0, 0.0, 0.6])
    return np.vstack([x, x + rng.uniform(-1, 1, size=(n - 1, 6)) * step])


@pytest.mark.parametrize("name", TASKS)
def test_fast_path_equals_reference(name):
    task = rp.load_task(task_path(name))
    fast, ref = Evaluator(task), Reference(task)
    single = fast._single_base()
    assert single.applies
    taken = 0
    for x in _bases(task, 12, 3):
        taken += single.options(x) is not None
        a, b = _answer(fast, x), _answer(ref, x)
        assert a == b, f"base {x}"
    assert taken >= 3  # the fast path is the one tested, not only the fallback
    assert fast.evaluations == ref.evaluations


@pytest.mark.parametrize(
    "time_model",
    [
        {"kind": "trapezoid", "accel": 150, "velocity": 120},
        {"kind": "ruckig", "accel": 150, "velocity": 120, "jerk": 900},
    ],
)
def test_fast_path_equals_reference_other_time_models(time_model):
    """The time models beyond the paper's (a velocity limit, a jerk limit) through the same comparison."""
    spec = read_yaml(task_path("ur5_cycle"))
    task = task_from_dict({**spec, "time_model": time_model})
    fast, ref = Evaluator(task), Reference(task)
    taken = 0
    for x in _bases(task, 6, 11):
        taken += fast._single_base().options(x) is not None
        assert _answer(fast, x) == _answer(ref, x)
    assert taken >= 2


def test_unreachable_base_same_error():
    task = rp.load_task(task_path("s800_paper"))
    x = np.array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # 5 m away: no pose within reach
    assert Evaluator(task)._single_base().options(x) is None
    with pytest.raises(rp.UnreachableError) as fast:
        Evaluator(task).evaluate(x)
    with pytest.raises(rp.UnreachableError) as ref:
        Reference(task).evaluate(x)
    assert str(fast.value) == str(ref.value) and "out of reach" in str(fast.value)


def test_singular_pose_handed_to_the_reference(s800):
    """A pose at the wrist singularity (u5 = 0): the fast path hands it back and the answer is the reference's."""
    q_regular = np.array([0.2, 0.3, -0.2, 0.5, 0.6, 0.4])
    q_singular = np.array([-0.1, 0.4, -0.1, 0.3, 0.0, -0.2])
    task = task_through(s800, [q_regular, q_singular], cycle=False, accel=[80] * 6)
    x = vector_from_pose(task.base)
    assert Evaluator(task)._single_base().options(x) is None
    fast, ref = _answer(Evaluator(task), x), _answer(Reference(task), x)
    assert fast == ref
    assert fast[9] == (1,)  # singular_poses: the second pose


@pytest.mark.parametrize("name", ["s800_paper", "abb_irb2400_floor"])
def test_times_are_least_over_every_wrap(name):
    """Brute force: each branch's time is the least over every in-limit 2-pi wrap of its solutions (eq. 1-2)."""
    task = rp.load_task(task_path(name))
    robot, ev = task.robot, Evaluator(task)
    names = robot.branch_names
    checked = 0
    for x in _bases(task, 6, 7):
        if ev._single_base().options(x) is None:
            continue
        e = ev.evaluate(x)
        T_b = pose_from_vector(x)
        sols = ev.solver.solve_many(
            np.array([T_b.actInv(P).rotation for P in task.poses]),
            np.array([T_b.actInv(P).translation for P in task.poses]),
        )
        for b, name_b in enumerate(names):
            per_pose = []
            for k in range(len(task.poses)):
                slots = np.nonzero(sols.valid[k] & (sols.branch[k] == b))[0]
                reps = [robot.wrap_candidates(sols.u[k, s]) for s in slots]
                per_pose.append(np.vstack([r for r in reps if len(r)]) if any(len(r) for r in reps) else None)
            if any(c is None for c in per_pose):
                assert name_b not in e.branch_times
                continue
            best = np.inf
            for combo in itertools.product(*per_pose):
                qc = robot.to_controller(np.array(combo))
                best = min(best, sum(task.time_model.move_time(qc[j] - qc[i])[0] for i, j in task.moves))
            assert e.branch_times[name_b] == pytest.approx(best, rel=1e-12)
            checked += 1
        # the chosen configurations reach the targets (FK round trip, 1e-9 of the reach)
        for k, P in enumerate(task.poses):
            err = robot.tip_pose(e.q[k]).inverse() * T_b.actInv(P)
            assert np.linalg.norm(err.translation) < 1e-9 * robot.chain.reach
    assert checked > 0


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle"])
def test_gradient_against_finite_differences(name):
    task = rp.load_task(task_path(name))
    ev = Evaluator(task)
    x = vector_from_pose(task.base) + np.array([0.01, -0.02, 0.015 if name == "s800_paper" else 0.0, 0, 0, 0.05])
    assert ev._single_base().options(x) is not None
    e = ev.evaluate(x, gradient=True)
    assert_jacobian(lambda y: np.array([ev.evaluate(y).time]), e.gradient[None], x, step=1e-7, rel=1e-5)


def test_mixed_note_kept():
    """With the shipped UR10 ceiling task mixed is faster than every branch: the note comes with its exact time."""
    task = rp.load_task(task_path("ur10_ceiling"))
    x = vector_from_pose(task.base)
    fast, ref = Evaluator(task), Reference(task)
    assert fast._single_base().options(x) is not None
    a, b = fast.evaluate(x), ref.evaluate(x)
    assert a.mixed_time is not None and a.mixed_time == b.mixed_time
    assert a.mixed_time < a.time * (1 - MIXED_NOTE_GAIN)


def test_not_applied_to_damped_solver():
    task = rp.load_task(task_path("s800_paper"))
    assert not SingleBase(Evaluator(task, ik="damped"), MIXED_NOTE_GAIN).applies
