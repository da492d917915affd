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
    """Independent check on a 30-pose mixed program: the held solution of each pose reaches its target by FK (1e-9),
    keeps the taught branch and wrap (within pi of the taught joint), and the program time is eq. 1 summed."""
    task = scale_task("ur10", 30, False, "mixed")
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


@pytest.mark.parametrize("which", ["swap", "selection"])
def test_switches_are_real_switches(which):
    """Every switch reported is one: the configurations it uses reach their poses (Pinocchio's FK), eq. 1-2 with
    them is faster than the held program, and the exact mixed selection (evaluate_many) there is at least as fast
    and chooses other branches; none at the taught base (the exact selection chose the held program there)."""
    from robot_placement.evaluation import Evaluator, targets_in_base
    from robot_placement.held import selection_switches, swap_switches

    task = scale_task("ur10", 12, False, "mixed")
    ev = rp.evaluate(task)
    prog = Program(task, ev)
    robot, tm = task.robot, task.time_model
    X = np.tile(ev.base_vector, (41, 1))
    X[:, 0] += np.linspace(-0.2, 0.2, 41)  # along x [m]
    P = held_at(prog, X, False, None)
    usable = np.nonzero(base_status(prog, P)[0] == 0)[0]
    find = swap_switches if which == "swap" else selection_switches
    sw, pose, to = find(prog, X[usable], P.q[usable])
    centre = np.argmin(np.abs(X[usable, 0] - ev.base_vector[0]))
    assert not sw[centre]
    assert sw.sum() >= 5  # the line crosses switches on this task
    exact = Evaluator(task).evaluate_many(X[usable], branch="mixed")
    differs = np.array([tuple(b) != prog.pose_branches for b in exact.pose_branches])
    assert np.all(differs[sw])  # no switch reported where the exact selection keeps the program
    R, p = targets_in_base(task, X[usable])

    def eq1(q):
        qc = robot.to_controller(q)
        return sum(np.max(2.0 * np.sqrt(np.abs(qc[j] - qc[i]) / tm.accel)) + tm.move_overhead_s for i, j in task.moves)

    for a in np.nonzero(sw)[0]:
        q = P.q[usable[a]]
        held_t = eq1(q)
        assert exact.time[a] < held_t
        n = pose[a]
        # the reported pose has a solution on the reported branch (closed form, checked; Pinocchio's FK)
        sols = prog.solver.solve_many(R[a, n][None], p[a, n][None])
        on = np.nonzero(sols.valid[0] & (sols.branch[0] == to[a]))[0]
        assert on.size
        oMf = robot.tip_pose(sols.u[0, on[0]])
        assert np.linalg.norm(oMf.translation - p[a, n]) < 1e-9 * max(1.0, robot.chain.reach)
        if which == "swap":  # one pose replaced alone (its wrap nearest the held one) is faster by eq. 1-2
            turn = np.where(prog.turn > 0, prog.turn, 1.0)
            best = np.inf
            for s in on:
                c = sols.u[0, s] + np.where(prog.turn > 0, np.round((q[n] - sols.u[0, s]) / turn) * turn, 0.0)
                q2 = q.copy()
                q2[n] = c
                best = min(best, eq1(q2))
            assert best < held_t
            assert exact.time[a] <= best * (1 + 1e-12)
