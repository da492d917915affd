"""Conservative advancement along paths (robot_placement/motion_bounds.py) against coal called directly.

The reference is built in the test: the links' shapes placed at Pinocchio's own forward kinematics and coal's
``distance`` / ``collide`` called pair by pair (:class:`.test_cell_grid.Direct`), on dense samples of each move.
Asserted:

* the rates bound every pair's distance change between consecutive 0.25 deg samples (the worst-case rates of
  :func:`pair_rates` and the per-move rates of :meth:`Advancement.move_rates`), and the spheres' lower bounds
  are below coal's distances;
* a path check with the advancement calls a move free exactly when every sample is free by the brute force
  (never a colliding move free), while checking far fewer samples with coal;
* with the advancement forced on, ``evaluate_many`` on the five CoBRA tasks gives the same statuses, branches
  and times as every sample checked (poses and paths, ``auto`` and ``mixed``).
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest

from robot_placement.collision import cell_of
from robot_placement.evaluation import Evaluator
from robot_placement.motion_bounds import pair_rates
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec
from .test_cell_grid import Direct

OVEN = COBRA / "bpo24_edge_oven_hard_6.json"
DENSE = math.radians(0.25)


def _region(task, rng: np.random.Generator, n: int) -> np.ndarray:
    lo = np.array([task.bounds[d][0] for d in "xyz"])
    hi = np.array([task.bounds[d][1] for d in "xyz"])
    X = np.zeros((n, 6))
    X[:, :3] = rng.uniform(lo, hi, (n, 3))
    return X


def _pair_distances(direct: Direct, cell, x_b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """coal's distance of every pair of ``cell.pairs`` [m] at one configuration, from the test's own placements."""
    n_obs = len(direct.obstacles)
    placed = direct._placed(x_b, u)
    out = []
    for a, b in cell.pairs:
        first = direct.obstacles[a] if a < n_obs else placed[a - n_obs]
        second = placed[b - n_obs]
        out.append(
            coal.distance(first[0], first[1], second[0], second[1], coal.DistanceRequest(), coal.DistanceResult())
        )
    return np.array(out)


@pytest.fixture(scope="module")
def oven_self():
    task = task_from_dict(cobra_spec(OVEN, {"paths": True, "self": True}))
    return task, cell_of(task), Direct(task)


def test_rates_bound_every_pairs_distance_change_along_a_move(oven_self):
    task, cell, direct = oven_self
    adv = cell.advancement
    W = pair_rates(cell)
    assert W.shape == (len(cell.pairs), task.robot.nv) and np.all(np.isfinite(W))
    rng = np.random.default_rng(3)
    X = _region(task, rng, 6)
    lo, hi = task.robot.urdf_lower, task.robot.urdf_upper
    worst = 0.0
    for x_b in X:
        ua = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3))
        ub = ua + rng.uniform(-0.8, 0.8, task.robot.nv)
        n = int(np.ceil(np.abs(ub - ua).max() / DENSE))
        D = np.array([_pair_distances(direct, cell, x_b, ua + s * (ub - ua)) for s in np.arange(n + 1) / n])
        change = np.abs(np.diff(D, axis=0)).max(axis=0)  # per pair, between consecutive samples [m]
        bound = W @ np.abs(ub - ua) / n
        lb0, rho0 = adv.lower_bounds(x_b[None], ua[None])
        lb1, rho1 = adv.lower_bounds(x_b[None], ub[None])
        local = adv.move_rates((ub - ua)[None], rho0, rho1)[0] / n
        assert np.all(change <= bound + 1e-9)
        assert np.all(change <= local + 1e-9)
        assert np.all(local <= bound + 1e-12)  # the lever arms at the ends only tighten the worst case
        assert np.all(lb0[0] <= D[0] + 1e-9) and np.all(lb1[0] <= D[-1] + 1e-9)
        worst = max(worst, float(np.max(change / np.maximum(local, 1e-300))))
    assert worst > 0.05  # the bound is not vacuous: some pair moves at a fair part of it


def _moves(task, cell, rng, n: int, span: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2n moves with collision-free ends at bases over the region, joints within +-span: n whose middle collides
    and n whose middle is free (chosen with the cell's own check; the test's verdict is the brute force's)."""
    X, UA, UB = [], [], []
    lo, hi = task.robot.urdf_lower, task.robot.urdf_upper
    want = {True: n, False: n}
    while want[True] or want[False]:
        x_b = _region(task, rng, 64)
        ua = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3), (64, task.robot.nv))
        ub = np.clip(ua + rng.uniform(-span, span, ua.shape), lo, hi)
        ends = cell.collides(x_b, ua) | cell.collides(x_b, ub)
        mid = cell.collides(x_b, 0.5 * (ua + ub))
        for k in np.nonzero(~ends)[0]:
            if want[bool(mid[k])]:
                want[bool(mid[k])] -= 1
                X.append(x_b[k]), UA.append(ua[k]), UB.append(ub[k])
    return np.array(X), np.array(UA), np.array(UB)


def _brute_paths(cell, direct, X, UA, UB) -> np.ndarray:
    """Which moves have a colliding sample (the cell's samples, ``path_step`` apart), by coal directly."""
    out = []
    for x_b, ua, ub in zip(X, UA, UB, strict=True):
        n = max(int(np.ceil(np.abs(ub - ua).max() / cell.options.path_step)), 1)
        out.append(any(direct.collides(x_b, ua + (j / n) * (ub - ua)) for j in range(1, n)))
    return np.array(out)


@pytest.mark.parametrize("span", [0.5, 0.2])  # moves up to 115 and up to 46 samples (no round has 64)
def test_advancement_calls_a_move_free_only_when_every_sample_is_free(span):
    spec = cobra_spec(OVEN, {"paths": True, "path_step_deg": 0.25})
    task = task_from_dict(spec)
    cell, direct = cell_of(task), Direct(task)
    assert cell.advancement.enabled  # boxes only: the advancement runs
    X, UA, UB = _moves(task, cell, np.random.default_rng(11), 5, span)
    q0 = cell.advancement.queries
    got = cell.paths_collide(X, UA, UB)
    want = _brute_paths(cell, direct, X, UA, UB)
    np.testing.assert_array_equal(got, want)
    assert want.sum() >= 5  # the test sees colliding moves (their middles collide) ...
    assert (~want).any()  # ... and free ones
    assert cell.advancement.queries > q0


def test_most_samples_of_free_moves_are_proven_not_checked():
    spec = cobra_spec(OVEN, {"paths": True})
    on, off = task_from_dict(spec), task_from_dict(spec)
    cell_of(off).advancement.enabled = False
    rng = np.random.default_rng(8)
    X = _region(on, rng, 200)
    UA = rng.uniform(-3, 3, (200, 6))
    UB = UA + rng.uniform(-1.5, 1.5, (200, 6))
    direct = Direct(on)
    ends_free = np.array(
        [not (direct.collides(x, a) or direct.collides(x, b)) for x, a, b in zip(X, UA, UB, strict=True)]
    )
    X, UA, UB = X[ends_free], UA[ends_free], UB[ends_free]
    counts = []
    for task in (on, off):
        cell = cell_of(task)
        before = cell.configurations_checked
        hit = cell.paths_collide(X, UA, UB)
        counts.append(cell.configurations_checked - before)
    np.testing.assert_array_equal(hit, cell_of(on).paths_collide(X, UA, UB))
    assert (~hit).sum() >= 20
    assert counts[0] < 0.2 * counts[1]  # every sample of a free move is checked without the advancement


@pytest.mark.parametrize("name", [p.stem for p in sorted(COBRA.glob("*.json"))])
def test_advancement_forced_on_gives_the_answers_of_every_sample(name):
    spec = cobra_spec(COBRA / f"{name}.json", {"self": True, "paths": True}, drop_missing_meshes=True)
    on, off = task_from_dict(spec), task_from_dict(spec)
    cell_of(on).advancement.enabled = True  # also where its gate says it does not pay (the UR10's own pairs)
    cell_of(off).advancement.enabled = False
    rng = np.random.default_rng(5)
    X = _region(on, rng, 120)
    X[60:, 3:] = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], (60, 3))
    at = X
    for branch in ("auto", "mixed"):
        got = Evaluator(on).evaluate_many(at, branch=branch)
        ref = Evaluator(off).evaluate_many(at, branch=branch)
        np.testing.assert_array_equal(got.status, ref.status)
        np.testing.assert_array_equal(got.branch, ref.branch)
        np.testing.assert_array_equal(got.time, ref.time)
        if branch == "auto":
            assert (ref.status != "unreachable").any()  # the test sees bases where the checks decide
        at = at[ref.status == "reachable"][:2]  # mixed where auto finds a free choice (proving that every
        # sequence collides is slow); a task with none among these bases runs auto only
        if not len(at):
            break


def test_far_obstacles_need_no_coal_call_between_the_ends():
    """A box far from every link: the spheres' bounds prove each move whole (no sample, no query)."""
    spec = cobra_spec(OVEN, {"paths": True})
    spec["obstacles"] = [{"name": "far", "box": {"size": [100, 100, 100], "xyz": [20000, 0, 0], "wpr": [0, 0, 0]}}]
    task = task_from_dict(spec)
    cell = cell_of(task)
    rng = np.random.default_rng(2)
    UA = rng.uniform(-2, 2, (20, 6))
    UB = UA + rng.uniform(-1.5, 1.5, (20, 6))
    before, q0 = cell.configurations_checked, cell.advancement.queries
    assert not cell.paths_collide(np.zeros((20, 6)), UA, UB).any()
    checked = cell.configurations_checked - before
    samples, _ = cell.path_samples(UA, UB)
    assert cell.advancement.queries == q0
    assert checked <= len(samples) // 64 + 20  # only the first round (every 64th sample) before the advancement


def test_the_clearance_is_kept_on_proven_stretches():
    """With a clearance the proofs keep it: the same answers as every sample checked, on moves near the boxes."""
    spec = cobra_spec(OVEN, {"paths": True, "clearance_mm": 30})
    on, off = task_from_dict(spec), task_from_dict(spec)
    cell_of(off).advancement.enabled = False
    X, UA, UB = _moves(on, cell_of(on), np.random.default_rng(4), 15, 1.0)
    np.testing.assert_array_equal(cell_of(on).paths_collide(X, UA, UB), cell_of(off).paths_collide(X, UA, UB))
