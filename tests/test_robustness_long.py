"""The robustness of long programs, cut where exact: each cut against the path it replaces, bit for bit.

* held.py falls back to the reference path per pose (not per base) where a pose's held slot fails its check;
* a certificate evaluates each sample base once (held.HeldMemo: halved cells repeat their parent's samples);
* the event scan evaluates each direction's first point before the others (robustness._first_events).

Each reference is built here: the reference path of Program.at (every IK slot solved and FK-checked), a
certificate with the memo replaced by plain calls, and one batch of every scan point with the first event
read off by hand.
"""

import numpy as np
import pytest

from robot_placement import held
from robot_placement import robustness as rb
from robot_placement.held import HeldMemo, held_at

from .optimize.scale_tasks import scale_task

TOL = np.array([5e-3] * 3 + [np.deg2rad(0.5)] * 3)  # the default box [m, rad]


@pytest.fixture(scope="module")
def ur10_program():
    """A 40-pose UR10 cycle (one branch) taught at its reference base, where some poses are near their limits."""
    import robot_placement as rp

    task = scale_task("ur10", 40, True, "single")
    ev = rp.evaluate(task)
    return task, ev, rb.Program(task, ev)


def test_held_falls_back_per_pose_bit_for_bit(ur10_program):
    """At bases where some poses leave their held slot and the others keep it, every field equals the reference."""
    task, ev, prog = ur10_program
    rng = np.random.default_rng(7)
    X = np.tile(ev.base_vector, (30, 1))
    X[:, :3] += rng.uniform(-1.0, 1.0, (30, 3)) * np.array([0.5, 0.5, 0.3])  # [m]: some poses out of reach
    fast = held_at(prog, X, True, None)
    ref = prog.at(X, solved=prog.solve(X))
    for field in ("q", "q_controller", "solved", "any_solution", "manipulability", "S"):
        assert np.array_equal(getattr(fast, field), getattr(ref, field)), field
    mixed = ~ref.solved.all(axis=1) & ref.solved.any(axis=1)
    assert mixed.sum() >= 3  # bases with poses both solved and not: the per-pose fallback ran beside held poses


def test_memo_equals_program_at_and_counts_its_hits(ur10_program):
    """HeldMemo.at equals Program.at bit for bit, with bases repeated within a call and across calls."""
    _, ev, prog = ur10_program
    rng = np.random.default_rng(3)
    X = ev.base_vector + rng.uniform(-1.0, 1.0, (6, 6)) * TOL
    memo = HeldMemo(prog)
    first = memo.at(np.vstack([X[:4], X[1:2]]))  # one base twice in the call
    again = memo.at(X[2:])  # two bases seen before, two new
    assert memo.hits == 1 + 2
    for got, bases in ((first, np.vstack([X[:4], X[1:2]])), (again, X[2:])):
        want = prog.at(bases)
        for field in ("q", "q_controller", "solved", "any_solution", "manipulability", "S"):
            assert np.array_equal(getattr(got, field), getattr(want, field)), field


class _NoMemo:
    """HeldMemo without the memo: every call evaluated afresh (the path the memo replaces)."""

    def __init__(self, prog):
        self.prog = prog

    def at(self, X):
        return self.prog.at(X)


def test_certificate_with_and_without_the_memo(monkeypatch):
    """certify_box's answer with the memo is the one without it, field for field, on a box that splits."""
    import robot_placement as rp

    task = scale_task("s800", 40, False, "single")
    ev = rp.evaluate(task)
    prog = rb.Program(task, ev)
    made = []

    class Counting(HeldMemo):
        def __init__(self, prog):
            super().__init__(prog)
            made.append(self)

    monkeypatch.setattr(rb, "HeldMemo", Counting)
    # a box 8 times the default along x y z: the first cell does not certify, its children are (4 cells)
    delta = TOL * np.array([8, 8, 8, 1, 1, 1])
    with_memo = rb.certify_box(prog, ev.base_vector, delta, prove=False)
    assert with_memo.cells > 1 and made[0].hits > 0
    monkeypatch.setattr(rb, "HeldMemo", _NoMemo)
    plain = rb.certify_box(prog, ev.base_vector, delta, prove=False)
    for field in ("worst_time", "feasible", "certified", "sampled_worst", "cells", "witness_event", "witness_pose"):
        assert getattr(with_memo, field) == getattr(plain, field), field
    assert (with_memo.witness is None) == (plain.witness is None)
    if plain.witness is not None:
        assert np.array_equal(with_memo.witness, plain.witness)


def test_first_events_equal_one_batch_of_every_point(ur10_program):
    """_first_events (the first point of each direction first) against one batch of every point, read by hand."""
    task, ev, prog = ur10_program
    x = ev.base_vector
    dirs = [(dof, "xyzwpr".index(dof), sgn, 0.4 if dof in "xyz" else 0.6) for dof in task.free for sgn in (-1, 1)]
    T = np.array([r * np.arange(1, 9) / 8 for *_, r in dirs])  # far enough for events along every direction
    rows = np.arange(len(dirs))
    first, info = rb._first_events(prog, (), None, x, dirs, rows, T)
    X = np.repeat(x[None], T.size, axis=0)
    for a, (_, d, sgn, _) in enumerate(dirs):
        X[a * 8 : (a + 1) * 8, d] += sgn * T[a]
    kinds, pose, joint = rb._events_at(prog, (), None, X)
    hits = 0
    for a in range(len(dirs)):
        row = [not rb._is_ok(k) for k in kinds[a * 8 : (a + 1) * 8]]
        want = row.index(True) if any(row) else -1
        assert first[a] == want
        if want >= 0:
            m = a * 8 + want
            assert info[a] == (kinds[m], int(pose[m]), int(joint[m]))
            hits += 1
    assert hits >= 2  # events found along several directions


def test_held_slot_fallback_pairs_is_the_reference_per_pose(ur10_program):
    """_reference_pairs of (base, pose) pairs equals the reference path's rows for those poses."""
    task, ev, prog = ur10_program
    X = np.tile(ev.base_vector, (3, 1))
    X[:, 0] += [0.0, 0.35, -0.45]
    ref = prog.at(X, jacobians=False, solved=prog.solve(X))
    from robot_placement.evaluation import targets_in_base

    R, p = targets_in_base(task, X)
    m, n = np.meshgrid(np.arange(3), np.arange(len(task.poses)), indexing="ij")
    m, n = m.ravel(), n.ravel()
    base_ref = np.broadcast_to(prog.q_ref[None], ref.q.shape)
    q, solved, any_solution = held._reference_pairs(prog, R[m, n], p[m, n], n, base_ref[m, n])
    assert np.array_equal(q, ref.q[m, n])
    assert np.array_equal(solved, ref.solved[m, n]) and np.array_equal(any_solution, ref.any_solution[m, n])
    assert not solved.all()  # the far bases leave some poses unsolved


@pytest.mark.parametrize("scale", [1.0, 30.0])
def test_screened_certificate_equals_the_unscreened(ur10_program, scale):
    """certify_box with ``screen`` (the face centres first, without Jacobians) gives the answer without it, witness
    and all: on the default box (no witness: the screen finds nothing, the cells go on) and on a box wide enough
    that a face centre leaves a joint limit or the reach (the witness is the first cell's first unusable sample)."""
    _, ev, prog = ur10_program
    delta = TOL * np.array([scale, scale, scale, 1, 1, 1])
    plain = rb.certify_box(prog, ev.base_vector, delta, prove=False)
    screened = rb.certify_box(prog, ev.base_vector, delta, prove=False, screen=True)
    assert (plain.witness is None) == (scale == 1.0)
    for field in ("worst_time", "feasible", "certified", "sampled_worst", "cells", "witness_event", "witness_pose"):
        assert getattr(screened, field) == getattr(plain, field), field
    assert plain.witness_joint == screened.witness_joint
    if plain.witness is not None:
        assert np.array_equal(plain.witness, screened.witness)
        assert np.count_nonzero(plain.witness != ev.base_vector) == 1  # a face centre: the screen's early answer
