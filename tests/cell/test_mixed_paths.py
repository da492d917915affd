"""``mixed`` with the moves checked is exact: the fastest sequence of per-pose solutions whose moves are free.

:func:`free_sequence` against a brute force over every combination of a few candidates per pose (every pair's path
checked), and the evaluation at bases where dropping the whole mixed choice (the old, conservative rule) found none.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from robot_placement import evaluate_many
from robot_placement.evaluation import Evaluator
from robot_placement.evaluation import cell as cell_checks
from robot_placement.evaluation.evaluator import targets_in_base
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec
from .test_collision import _direct

BASES = np.array([[-0.75, 0.0, -0.5, 0, 0, 0], [-0.75, 0.0, -0.25, 0, 0, 0]])  # 9^3 grid points 119, 120


@pytest.fixture(scope="module")
def oven_paths():
    spec = cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json", collision={"paths": True})
    return dataclasses.replace(task_from_dict(spec), branch="mixed")


def _candidates(task, ev, x_b) -> list[np.ndarray]:
    """Every free slot of each pose with each wrap in the limits (URDF [rad]), as the evaluator builds them."""
    R, p = targets_in_base(task, x_b[None])
    sols, _ = cell_checks.free_slots(ev.cell, x_b[None], ev._solve(R, p, None, checked=True))
    out = []
    for k in range(len(task.poses)):
        reps = [task.robot.wrap_candidates(sols.u[0, k, s]) for s in np.nonzero(sols.valid[0, k])[0]]
        out.append(np.vstack([r for r in reps if len(r)]))
    return out


def _brute(task, cell, x_b, cands) -> tuple[float, tuple[int, ...]] | None:
    """Every combination: its time (controller angles, eq. 2) and whether every move's path is free."""
    tm, robot = task.time_model, task.robot
    free = {}
    for a, b in task.moves:
        pairs = list(itertools.product(range(len(cands[a])), range(len(cands[b]))))
        ua = np.array([cands[a][i] for i, _ in pairs])
        ub = np.array([cands[b][j] for _, j in pairs])
        hit = cell.paths_collide(np.tile(x_b, (len(pairs), 1)), ua, ub)
        free[a, b] = {pr: not h for pr, h in zip(pairs, hit, strict=True)}
    best = None
    for combo in itertools.product(*(range(len(c)) for c in cands)):
        q = [cands[k][i] for k, i in enumerate(combo)]
        if not all(free[a, b][combo[a], combo[b]] for a, b in task.moves):
            continue
        t = sum(float(tm.move_times(robot.to_controller(q[b]) - robot.to_controller(q[a]))) for a, b in task.moves)
        if best is None or t < best[0]:
            best = (t, combo)
    return best


def _costs(task, cands) -> list[np.ndarray]:
    """Per move, the move time between every pair of candidates, paths unchecked [s]."""
    Q = [task.robot.to_controller(c) for c in cands]
    return [task.time_model.joint_times(Q[b][None] - Q[a][:, None]).max(axis=2) for a, b in task.moves]


def test_free_sequence_equals_the_brute_force_over_every_combination(oven_paths):
    task = oven_paths
    ev = Evaluator(task)
    rng = np.random.default_rng(5)
    nontrivial = 0
    for x_b in BASES:
        full = _candidates(task, ev, x_b)
        for _ in range(3):
            # a few candidates per pose, the fastest sequence's among them (so that its moves are tried first)
            fastest, _ = cell_checks._least_sequence(_costs(task, full), False)
            cands = []
            for k, c in enumerate(full):
                pick = {fastest[k], *rng.choice(len(c), size=min(4, len(c)), replace=False).tolist()}
                cands.append(c[sorted(pick)])
            got = cell_checks.free_sequence(ev.cell, task, x_b, cands)
            want = _brute(task, ev.cell, x_b, cands)
            if want is None:
                assert got is None
                continue
            assert got is not None
            assert got[0] == pytest.approx(want[0], rel=1e-12)
            np.testing.assert_array_equal(got[1], np.array([cands[k][i] for k, i in enumerate(want[1])]))
            unchecked = cell_checks._least_sequence(_costs(task, cands), False)[1]
            nontrivial += unchecked < want[0] * (1 - 1e-12)  # the fastest combination collides along a move
    assert nontrivial >= 1


def test_mixed_with_paths_finds_the_free_choice_the_conservative_rule_dropped(oven_paths, monkeypatch):
    from robot_placement import evaluate
    from robot_placement.poses import pose_from_vector

    task = oven_paths
    got = evaluate_many(task, BASES)
    no_paths = evaluate_many(dataclasses.replace(task, collision=dataclasses.replace(task.collision, paths=False)),
                             BASES)  # fmt: skip
    assert np.all(np.isfinite(got.time)) and not got.collides.any()
    assert np.all(got.time >= no_paths.time * (1 - 1e-12))  # checking the moves can only cost time
    e = evaluate(task, pose_from_vector(BASES[0]))
    assert e.time == pytest.approx(got.time[0], rel=1e-12)
    # the answer is free: coal directly at the poses and at every 4th path sample (the pool checked them all)
    cell = Evaluator(task).cell
    assert not any(_direct(task, BASES[0], q) for q in e.q)
    for a, b in task.moves:
        samples, _ = cell.path_samples(e.q[a][None], e.q[b][None])
        assert not any(_direct(task, BASES[0], u) for u in samples[::4])
    # the conservative rule (a colliding mixed choice dropped whole) reports these bases as colliding
    monkeypatch.setattr(Evaluator, "_mixed_repair", lambda self, X, sols, options: None)
    old = evaluate_many(task, BASES)
    assert not np.isfinite(old.time).any() and old.collides.all()
