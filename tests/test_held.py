"""The held program's fast path (held.py) against the reference path of Program.at and against FK + eq. 1."""

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.held import held_at, held_slots
from robot_placement.paper import task_path
from robot_placement.robustness import Program, base_status, program_time

from .optimize.scale_tasks import scale_task


def _bases(x, n, spread, seed):
    """n bases around x: the first within +-spread, the last quarter far (some poses out of reach) [m, rad]."""
    rng = np.random.default_rng(seed)
    X = np.tile(x, (n, 1))
    X += rng.uniform(-1.0, 1.0, X.shape) * spread
    far = n - n // 4
    X[far:, :3] += rng.uniform(-1.0, 1.0, (n - far, 3)) * 0.6  # [m]: beyond the reach of some poses
    return X


def _reference(prog, X, q_ref=None):
    """Program.at by its reference path: every IK slot solved and checked (a shared solve skips the fast path)."""
    return prog.at(X, solved=prog.solve(X), q_ref=q_ref)


CASES = [
    ("s800_paper", "auto"),
    ("ur5_cycle", "auto"),
    ("ur10_ceiling", "auto"),
    ("abb_irb2400_floor", "auto"),
    ("planar2_paper", "auto"),
    ("ur5_cycle", "mixed"),
]


@pytest.mark.parametrize(("name", "branch"), CASES)
def test_held_equals_reference(name, branch):
    """Every field of ProgramAt bit for bit, at bases near and far (the far ones exercise the fallback)."""
    task = rp.load_task(task_path(name))
    if branch != task.branch:
        from dataclasses import replace

        task = replace(task, branch=branch)
    ev = rp.evaluate(task)
    prog = Program(task, ev)
    assert held_slots(prog) is not None  # closed forms with one slot per branch: the fast path applies
    spread = np.array([5e-3] * 3 + [np.deg2rad(0.5)] * 3)
    X = _bases(ev.base_vector, 40, spread * 4, seed=hash(name) % 1000)
    if task.planar:
        X[:, 2:5] = ev.base_vector[2:5]
    fast, ref = held_at(prog, X, True, None), _reference(prog, X)
    for field in ("q", "q_controller", "solved", "any_solution", "manipulability", "S"):
        a, b = getattr(fast, field), getattr(ref, field)
        assert np.array_equal(a, b), field
    # the far bases include unsolved poses (the fallback ran), the near ones are all solved
    assert ref.solved[:10].all() and not ref.solved.all()
    assert np.array_equal(base_status(prog, fast)[0], base_status(prog, ref)[0])
    # per-base taught configurations (the robust search's candidates)
    q_ref = np.repeat(prog.q_ref[None], len(X), axis=0) + np.random.default_rng(1).normal(
        0, 0.1, (len(X), *prog.q_ref.shape)
    )
    fast, ref = held_at(prog, X, False, q_ref), _reference(prog, X, q_ref)
    assert np.array_equal(fast.q, ref.q) and np.array_equal(fast.solved, ref.solved)


def test_held_time_against_fk_and_eq1():
    """Independent check on a 100-pose mixed program: the held solution of each pose reaches its target by FK (1e-9),
    keeps the taught branch and wrap (within pi of the taught joint), and the program time is eq. 1 summed."""
    task = scale_task("ur10", 100, False, "mixed")
    ev = rp.evaluate(task)
    prog = Program(task, ev)
    robot = task.robot
    X = _bases(ev.base_vector, 12, np.array([5e-3] * 3 + [np.deg2rad(0.5)] * 3), seed=3)[:9]
    P = held_at(prog, X, False, None)
    assert P.solved.all()
    from robot_placement.evaluation import targets_in_base

    R, p = targets_in_base(task, X)
    for m in range(len(X)):
        for n in range(0, len(task.poses), 7):  # Pinocchio's FK, one configuration at a time
            oMf = robot.tip_pose(P.q[m, n])
            assert np.linalg.norm(oMf.translation - p[m, n]) < 1e-9 * max(1.0, robot.chain.reach)
            assert np.linalg.norm(oMf.rotation - R[m, n]) < 1e-8
    assert np.array_equal(robot.branch_index(P.q), np.broadcast_to(prog.labels, P.q.shape[:2]))
    assert np.all(np.abs(P.q - prog.q_ref[None]) <= np.pi + 1e-9)
    tm = task.time_model
    assert tm.kind == "paper"
    qc = robot.to_controller(P.q)
    t = np.zeros(len(X))
    for i, j in task.moves:  # eq. 1-2 written out
        t += np.max(2.0 * np.sqrt(np.abs(qc[:, j] - qc[:, i]) / tm.accel), axis=-1) + tm.move_overhead_s
    assert np.allclose(program_time(prog, P), t, rtol=1e-12, atol=0)
    # at the taught base the held program is the taught one
    P0 = held_at(prog, ev.base_vector[None], False, None)
    assert np.allclose(P0.q[0], ev.q, atol=1e-9)
    assert np.isclose(program_time(prog, P0)[0], ev.time, rtol=1e-12)
