"""Fast core: closed-form IK, batched evaluation, exact wraps and batched kinematics against independent references.

References, none of them the code under test re-read:

* the damped least-squares IK (``robot_placement.ik.solve_branches``, Pinocchio FK and Jacobians), its
  solutions refined by a few Gauss-Newton steps on Pinocchio's residual, for the closed forms;
* ``ik="damped"`` (the generic evaluation path) for the closed-form evaluation;
* ``evaluate`` (one base, one :class:`Evaluation`) for ``evaluate_many`` (arrays);
* dynamic programmes over every wrap combination, and a brute force over ``itertools.product``,
  for the per-lane wrap choice;
* Pinocchio's ``forwardKinematics`` / ``getFrameJacobian`` for the batched kinematics.

A short summary line per check is printed (``pytest -s`` shows the agreement figures).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import zlib

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
import robot_placement.ik as rp_ik
import robot_placement.ik.damped as rp_damped
from robot_placement import wraps
from robot_placement.cli import main
from robot_placement.ik import residual, solve_branches
from robot_placement.objective import Evaluator
from robot_placement.paper import task_path
from robot_placement.robot.robot import Robot

from ..chain_urdf import IRB2400_JOINTS, IRB2400_TOOL, chain_urdf

IRB2400 = IRB2400_JOINTS
# the same arm with axis 6 moved 1 mm off the wrist centre (along y, perpendicular to the axis): not OPW
IRB2400_OFF = [*IRB2400[:5], ((0.085, 0.001, 0), (0, 0, 0), (1, 0, 0))]

# a wrist singularity: the URDF joint (0-based) whose zero puts the arm in one (axes 4 and 6 aligned, or the
# planar arm stretched)
WRIST_ZERO = {"planar2": 1, "s800": 4, "irb2400": 4, "ur5": 4}
NAMED = {"planar2": "down", "s800": "front-up-noflip", "ur5": "sp-ep-wp", "panda": "any"}


def urdf_text(joints, tool, name: str = "irb2400") -> str:
    """A URDF of the chain, links without visuals, limits +-pi."""
    return chain_urdf(joints, tool, name=name)


@pytest.fixture(scope="module")
def urdf_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fast_core_urdf")


@pytest.fixture(scope="module")
def robots(urdf_dir):
    """Robots by name, loaded once (the IRB2400 from a URDF written here)."""
    path = urdf_dir / "irb2400.urdf"
    path.write_text(urdf_text(IRB2400, IRB2400_TOOL))
    cache = {}

    def get(name: str) -> rp.Robot:
        if name not in cache:
            cache[name] = rp.load_robot(path if name == "irb2400" else name)
        return cache[name]

    return get


@functools.cache
def shipped_task(name: str) -> rp.Task:
    return rp.load_task(task_path(name))


@functools.cache
def panda_task() -> rp.Task:
    """Three tool poses of a Panda (example-robot-data) on the damped path: one branch, the damped IK (its own
    closed form, ik/panda.py, is tested in tests/ik/test_ik_panda.py and tests/evaluation/test_redundancy_panda.py);
    these tests are of the damped IK's compiled path for a redundant one-branch arm."""
    loaded = rp.load_robot("panda")
    robot = Robot(loaded.name, loaded.model, loaded.tip, branch_tests=())
    robot._ik = rp_ik.DampedSolver(robot, "the damped path under test")
    qs = [
        [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8],
        [0.6, 0.2, -0.3, -1.8, 0.2, 2.2, 0.3],
        [-0.5, 0.1, 0.4, -2.0, -0.3, 1.8, 1.2],
    ]
    poses = tuple(robot.tip_pose(np.array(q)) for q in qs)
    return rp.Task(robot=robot, poses=poses, time_model=rp.PaperTimeModel(np.deg2rad([100.0] * 7)), name="panda")


@functools.cache
def singular_s800_task() -> rp.Task:
    """The S-800 paper's two poses with its zero configuration (J5 = 0, a wrist singularity) between them."""
    s800 = shipped_task("s800_paper")
    robot = s800.robot
    zero = robot.tip_pose(np.zeros(6))
    return dataclasses.replace(s800, poses=(s800.poses[0], zero, s800.poses[1]), name="s800 singular")


def task_case(name: str) -> rp.Task:
    """Open and cyclic variants of the shipped tasks, the Panda task and the singular S-800 task."""
    base, _, variant = name.partition(":")
    task = {
        "planar2": lambda: shipped_task("planar2_paper"),
        "s800": lambda: shipped_task("s800_paper"),
        "ur5": lambda: shipped_task("ur5_cycle"),
        "panda": panda_task,
        "s800sing": singular_s800_task,
    }[base]()
    if variant:
        task = dataclasses.replace(task, cycle=variant == "cycle")
    return task


def random_bases(task: rp.Task, M: int, rng, far: int = 3) -> np.ndarray:
    """Bases (x, y, z, w, p, r) [m, rad] around the task's initial base, mostly reachable; the first ``far`` 5 m off."""
    X = np.zeros((M, 6))
    kind = task.robot.name
    if task.planar:
        X[:, :2] = rng.uniform(-0.12, 0.12, (M, 2))
        X[:, 5] = rng.uniform(-np.pi, np.pi, M)
    else:
        lo, hi = {
            "s800": ([-0.5, -0.5, -0.2, -0.1, -0.1, -0.5], [0.5, 0.5, 0.4, 0.1, 0.1, 0.5]),
            "ur5": ([-0.3, -0.3, -0.1, -0.1, -0.1, -0.5], [0.3, 0.3, 0.1, 0.1, 0.1, 0.5]),
            "panda": ([-0.1, -0.1, -0.05, -0.05, -0.05, -0.3], [0.1, 0.1, 0.05, 0.05, 0.05, 0.3]),
        }[kind]
        X = rng.uniform(lo, hi, (M, 6))
    X[:far, 0] += 5.0
    return X


def base_pose(x) -> pin.SE3:
    """The base pose of (x, y, z, w, p, r), R = Rz(r) Ry(p) Rx(w), with Pinocchio (independent of the package)."""
    return pin.SE3(pin.rpy.rpyToMatrix(float(x[3]), float(x[4]), float(x[5])), np.array(x[:3], dtype=float))


def wrapped(a):
    """Angles into (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(a, dtype=float)))


def in_limit_configurations(robot, n: int, rng) -> np.ndarray:
    """n random configurations inside the URDF and controller limits (revolute ranges clipped to +-pi)."""
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    out = []
    while len(out) < n:
        u = rng.uniform(lo, hi, (2 * n, robot.nv))
        out += [x for x in u if robot.within_limits(x)]
    return np.array(out[:n])


def pin_tip(robot, data, u) -> pin.SE3:
    pin.forwardKinematics(robot.model, data, u)
    return pin.updateFramePlacement(robot.model, data, robot.tip_id).copy()


def sigma_min(robot, data, u) -> float:
    """Smallest singular value of Pinocchio's base-aligned tip Jacobian (task rows)."""
    pin.computeJointJacobians(robot.model, data, u)
    pin.updateFramePlacements(robot.model, data)
    J = pin.getFrameJacobian(robot.model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)
    if robot.task_space == "planar":
        J = J[:2]
    return float(np.linalg.svd(J, compute_uv=False).min())


def pose_error(robot, data, u, target: pin.SE3) -> tuple[float, float]:
    M = pin_tip(robot, data, u)
    dp = M.translation - target.translation
    if robot.task_space == "planar":
        return float(np.linalg.norm(dp[:2])), 0.0
    return float(np.linalg.norm(dp)), float(np.linalg.norm(pin.log3(M.rotation.T @ target.rotation)))


def refine(robot, u, target: pin.SE3, steps: int = 8) -> np.ndarray:
    """Gauss-Newton on Pinocchio's residual from a damped solution: the damped IK stops at a 1e-9 m / 1e-9 rad
    pose error, which near a singularity leaves the joints further off; a few Newton steps bring them to rounding."""
    u = np.array(u, dtype=float)
    r, J, _ = residual(robot, u, target)
    for _ in range(steps):
        u_new = u - np.linalg.lstsq(J, r, rcond=None)[0]
        r_new, J_new, _ = residual(robot, u_new, target)
        if not r_new @ r_new < r @ r:
            break
        u, r, J = u_new, r_new, J_new
    return u


# -- 1. closed-form IK against the damped IK --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "ik_name", "n"),
    [("planar2", "planar2r", 1500), ("s800", "opw", 300), ("irb2400", "opw", 300), ("ur5", "ur", 300)],
)
def test_closed_form_ik_matches_damped_ik(robots, name, ik_name, n):
    """Every solution the damped search finds, the closed form finds: same branch label, same joints mod 2 pi."""
    robot = robots(name)
    assert robot.ik_name == ik_name
    rng = np.random.default_rng(11)
    U = in_limit_configurations(robot, n, rng)
    planted = max(n // 20, 3)  # a few configurations at a wrist singularity, to be skipped (and counted)
    U[:planted, WRIST_ZERO[name]] = 0.0
    data = robot.model.createData()
    targets = [pin_tip(robot, data, u) for u in U]
    R = np.array([T.rotation for T in targets])
    p = np.array([T.translation for T in targets])
    sols = robot.ik.solve_many(R, p)
    S = sols.valid.shape[1]
    assert sols.u.shape == (n, S, robot.nv) and sols.branch.shape == (n, S)
    names = robot.branch_names
    scale = 1e-6 * robot.chain.reach
    skipped_targets = skipped_solutions = compared = damped_missed = 0
    max_raw = max_refined = max_own = 0.0
    for i, target in enumerate(targets):
        valid = np.nonzero(sols.valid[i])[0]
        # every solution the closed form returns reaches the target (Pinocchio FK)
        assert len(valid), f"{name}: no closed-form solution for the FK of u = {U[i]}"
        for s in valid:
            dp, dR = pose_error(robot, data, sols.u[i, s], target)
            assert dp <= 1e-9 and dR <= 1e-9, (name, i, s, dp, dR)
        labels = {names[b] for b in sols.branch[i, valid]}
        if sigma_min(robot, data, U[i]) < scale:
            skipped_targets += 1
            continue
        assert i >= planted, f"{name}: a planted wrist singularity was not singular by sigma_min"
        own = robot.branch_of(U[i])
        assert own in labels, f"{name}: the configuration's branch {own} is not among the closed form's {labels}"
        d_own = min(np.abs(wrapped(sols.u[i, s] - U[i])).max() for s in valid)
        max_own = max(max_own, d_own)
        assert d_own <= 1e-9, f"{name}: u = {U[i]} is not among the closed-form solutions ({d_own:.2e} rad)"
        found = solve_branches(robot, target)
        damped_missed += len(labels - set(found))
        for b, u_d in found.items():
            if sigma_min(robot, data, u_d) < scale:
                skipped_solutions += 1
                continue
            slots = [s for s in valid if names[sols.branch[i, s]] == b]
            assert slots, f"{name}: damped branch {b} of target {i} is missing from the closed form's {labels}"
            raw = min(np.abs(wrapped(sols.u[i, s] - u_d)).max() for s in slots)
            u_r = refine(robot, u_d, target)
            assert robot.branch_of(u_r) == b
            ref = min(np.abs(wrapped(sols.u[i, s] - u_r)).max() for s in slots)
            assert ref <= 1e-9, f"{name}: target {i} branch {b}: closed form {ref:.2e} rad from the damped solution"
            max_raw, max_refined = max(max_raw, raw), max(max_refined, ref)
            compared += 1
    assert skipped_targets >= planted
    print(
        f"\n[IK {name}/{robot.ik_name}] targets={n} skipped singular targets={skipped_targets} "
        f"(planted {planted}) singular damped solutions skipped={skipped_solutions} solutions compared={compared} "
        f"max |du| raw={max_raw:.2e} refined={max_refined:.2e} own config={max_own:.2e} rad; "
        f"closed-form branches the damped search missed={damped_missed}"
    )


# -- 2. evaluate_many against evaluate -----------------------------------------------------------------------


EVAL_CASES = [
    ("planar2:open", 40),
    ("planar2:cycle", 40),
    ("s800:open", 40),
    ("s800:cycle", 40),
    ("ur5:cycle", 40),
    ("ur5:open", 40),
    ("panda:open", 12),
    ("panda:cycle", 12),
]


def check_many_against_single(task: rp.Task, X: np.ndarray, branch: str, ik=None) -> dict:
    evs = rp.evaluate_many(task, X, branch=branch, ik=ik)
    single = dataclasses.replace(task, branch=branch)
    stats = {"bases": len(X), "unreachable": 0, "singular": 0, "max_dt": 0.0}
    assert evs.time.shape == (len(X),) and evs.pose_branches.shape == (len(X), len(task.poses))
    for m, x in enumerate(X):
        try:
            ev = rp.evaluate(single, base_pose(x), ik=ik)
        except rp.UnreachableError:
            assert not evs.reachable[m] and evs.time[m] == np.inf and evs.branch[m] == "", (branch, m)
            assert np.all(evs.limiting_joint[m] == -1)
            stats["unreachable"] += 1
            continue
        assert evs.reachable[m], (branch, m, ev.time)
        assert abs(ev.time - evs.time[m]) <= 1e-9, (branch, m, ev.time, evs.time[m])
        stats["max_dt"] = max(stats["max_dt"], abs(ev.time - evs.time[m]))
        assert ev.branch == evs.branch[m], (branch, m)
        assert ev.ik == evs.ik
        assert tuple(ev.pose_branches) == tuple(evs.pose_branches[m]), (branch, m)
        assert bool(ev.singular_poses) == bool(evs.singular[m]), (branch, m, ev.singular_poses)
        stats["singular"] += bool(ev.singular_poses)
        np.testing.assert_allclose([mv.time for mv in ev.moves], evs.move_times[m], rtol=0, atol=1e-9)
        assert abs(sum(mv.time for mv in ev.moves) - ev.time) <= 1e-12
        if branch == "auto":
            for col, b in enumerate(evs.branch_names):
                t = ev.branch_times.get(b, np.inf)
                assert t == evs.branch_times[m, col] or abs(t - evs.branch_times[m, col]) <= 1e-9, (m, b)
    return stats


@pytest.mark.parametrize(("case", "M"), EVAL_CASES)
def test_evaluate_many_equals_evaluate(case, M):
    task = task_case(case)
    rng = np.random.default_rng(zlib.crc32(case.encode()))
    X = random_bases(task, M, rng)
    for branch in ("auto", "mixed", NAMED[task.robot.name]):
        stats = check_many_against_single(task, X, branch)
        assert stats["unreachable"] >= 3  # the far bases
        assert stats["unreachable"] < M  # and some are reachable
        print(f"\n[many=single {case} {branch} ik={task.robot.ik_name}] {stats}")


@pytest.mark.parametrize("case", ["planar2:open", "s800:cycle", "ur5:cycle"])
def test_batching_does_not_change_the_numbers(case):
    """evaluate_many in batches of 1, 777 and every base at once (and the default) gives the same bits.

    Maps on Dask workers rely on it: a worker's pieces are not the single process's batches.
    """
    task = task_case(case)
    X = random_bases(task, 800, np.random.default_rng(zlib.crc32(case.encode()) + 1))
    ev = Evaluator(task)
    for branch in ("auto", "mixed"):
        ref = ev.evaluate_many(X, branch=branch)
        for chunk in (1, 777, len(X)):
            if chunk == 1 and task.robot.name != "planar2":
                X_small, ref_small = X[:60], ev.evaluate_many(X[:60], branch=branch)  # one base per batch is slow
            else:
                X_small, ref_small = X, ref
            got = ev.evaluate_many(X_small, branch=branch, chunk=chunk)
            for field in ("time", "branch", "pose_branches", "limiting_joint", "move_times", "singular"):
                assert np.array_equal(getattr(got, field), getattr(ref_small, field)), (branch, chunk, field)
    print(f"\n[batching {case}] {len(X)} bases: batches of 1, 777, {len(X)} and the default agree bitwise")


@pytest.mark.parametrize("cycle", [False, True])
def test_evaluate_many_equals_evaluate_at_a_singular_pose(cycle):
    """The S-800's zero configuration (J5 = 0) as the middle pose: flagged singular by both, same time."""
    task = dataclasses.replace(singular_s800_task(), cycle=cycle)
    X = np.zeros((4, 6))
    X[1, 0], X[2, 1], X[3, 0] = 0.01, 0.02, 5.0  # at the singularity, near it (twice), far away
    for branch in ("auto", "mixed", "front-up-noflip"):
        for ik in (None, "damped"):
            evs = rp.evaluate_many(task, X, branch=branch, ik=ik)
            ev = rp.evaluate(dataclasses.replace(task, branch=branch), pin.SE3.Identity(), ik=ik)
            assert ev.singular_poses == (1,), (branch, ik)
            assert evs.singular.tolist() == [True, False, False, False], (branch, ik)
            stats = check_many_against_single(task, X, branch, ik)
            assert stats["singular"] == 1 and stats["unreachable"] == 1
            # the joint angles at the singular pose: J5 = 0 (URDF u5 = 0), the configuration is singular for Pinocchio
            data = task.robot.model.createData()
            assert abs(wrapped(ev.q[1, 4])) < 1e-6 and sigma_min(task.robot, data, ev.q[1]) < 1e-6
    print(f"\n[singular s800 cycle={cycle}] many = single for auto/mixed/named, closed form and damped")


# S-800 paper task, a base where front-up-noflip and front-up-flip take exactly the same time (J4, J6 wrap +-360 deg)
TIE_BASE = [
    0.0006333432237292103,
    -0.015814920546036504,
    -0.17357510320242664,
    0.05080760952548724,
    -0.019316175740266894,
    -0.1799514669389165,
]


def test_mixed_ties_are_decided_by_branch_order():
    """Exact wrist-flip ties under mixed: the same branches whatever the rounding of the base or the solver."""
    task = dataclasses.replace(shipped_task("s800_paper"), branch="mixed")
    x = np.array(TIE_BASE)
    many = rp.evaluate_many(task, x[None])
    single = rp.evaluate(task, rp.poses.pose_from_vector(x))  # the base goes through an SE3 (2e-16 rad change)
    assert abs(many.time[0] - single.time) <= 1e-9
    zero = rp.evaluate_many(task, np.zeros((1, 6)))  # the task's own initial base
    zero_damped = rp.evaluate_many(task, np.zeros((1, 6)), ik="damped")
    assert abs(zero.time[0] - zero_damped.time[0]) <= 1e-9
    assert tuple(many.pose_branches[0]) == tuple(single.pose_branches)
    assert tuple(zero.pose_branches[0]) == tuple(zero_damped.pose_branches[0])


# -- 3. closed-form evaluation against the damped evaluation ---------------------------------------------------


@pytest.mark.parametrize(("case", "M"), [("s800:open", 40), ("planar2:open", 60), ("ur5:cycle", 30), ("s800sing", 4)])
def test_closed_form_evaluation_matches_damped(case, M):
    task = task_case(case)
    if case == "s800sing":
        X = np.zeros((4, 6))
        X[1, 0], X[2, 1], X[3, 0] = 0.01, 0.02, 5.0
    else:
        X = random_bases(task, M, np.random.default_rng(zlib.crc32(case.encode())), far=2)
    for branch in ("auto", "mixed", NAMED[task.robot.name]):
        fast = rp.evaluate_many(task, X, branch=branch)
        ref = rp.evaluate_many(task, X, branch=branch, ik="damped")
        assert fast.ik == task.robot.ik_name != "damped" and ref.ik == "damped"
        assert np.array_equal(fast.reachable, ref.reachable), (branch, np.nonzero(fast.reachable != ref.reachable))
        assert np.array_equal(fast.branch, ref.branch), (branch, np.nonzero(fast.branch != ref.branch))
        ok = fast.reachable
        assert ok.sum() >= min(M - 2, 10)
        dt = np.abs(fast.time[ok] - ref.time[ok])
        assert dt.max() <= 1e-9, (branch, dt.max())
        assert np.array_equal(fast.singular, ref.singular)
        if branch == "auto":  # every branch's time, away from singular bases (labels are conventions there)
            regular = ~fast.singular
            fin = np.isfinite(ref.branch_times[regular])
            assert np.array_equal(np.isfinite(fast.branch_times[regular]), fin)
            assert np.abs(fast.branch_times[regular][fin] - ref.branch_times[regular][fin]).max() <= 1e-9
        assert np.array_equal(fast.pose_branches, ref.pose_branches), branch
        assert np.array_equal(fast.limiting_joint[ok], ref.limiting_joint[ok]), branch
        differ = int(np.any(fast.pose_branches != ref.pose_branches, axis=1).sum())
        print(
            f"\n[closed=damped {case} {branch}] bases={M} reachable={int(ok.sum())} max |dt|={dt.max():.2e} s "
            f"singular={int(fast.singular.sum())} mixed pose-branch labels differing (ties)={differ}"
        )


def test_named_flip_branch_at_exact_wrist_singularity():
    """At J5 = 0 both wrist solutions lie on both families: the flip branch is reachable, as with the damped IK."""
    task = dataclasses.replace(singular_s800_task(), branch="front-up-flip")
    X = np.zeros((1, 6))
    ref = rp.evaluate_many(task, X, ik="damped")
    assert ref.reachable[0] and ref.singular[0]
    fast = rp.evaluate_many(task, X)
    assert fast.reachable[0] and abs(fast.time[0] - ref.time[0]) <= 1e-9


# -- 4. the per-lane wrap choice against exhaustive dynamic programmes and a brute force ------------------------


def closed_form_candidates(task: rp.Task, x, allowed) -> list[np.ndarray] | None:
    """Per pose, every in-limit 2-pi representation (``robot.wrap_candidates``) of every closed-form solution whose
    branch is in ``allowed[k]``; None when a pose has none."""
    robot = task.robot
    targets = [base_pose(x).actInv(P) for P in task.poses]
    sols = robot.ik.solve_many(np.array([T.rotation for T in targets]), np.array([T.translation for T in targets]))
    out = []
    for k in range(len(targets)):
        rows = [
            robot.wrap_candidates(sols.u[k, s])
            for s in np.nonzero(sols.valid[k])[0]
            if robot.branch_names[sols.branch[k, s]] in allowed[k]
        ]
        rows = [r for r in rows if len(r)]
        if not rows:
            return None
        out.append(np.vstack(rows))
    return out


def exact_dp(task: rp.Task, cands: list[np.ndarray]) -> float:
    """The least task time over every combination of candidates: min-plus products of the move-time matrices,
    the cycle closed for every start (no cap)."""
    Q = [task.robot.to_controller(c) for c in cands]
    tm = task.time_model
    C = [tm.joint_times(Q[j][None, :, :] - Q[i][:, None, :]).max(axis=2) for i, j in task.moves]
    D = C[0]  # (start, current)
    for c in C[1 : len(C) - 1 if task.cycle else len(C)]:
        out = np.empty((D.shape[0], c.shape[1]))
        for a in range(0, D.shape[0], 32):
            out[a : a + 32] = (D[a : a + 32, :, None] + c[None]).min(axis=1)
        D = out
    return float((D + C[-1].T).min() if task.cycle else D.min())


def brute_force(task: rp.Task, cands: list[np.ndarray]) -> float:
    Q = [task.robot.to_controller(c) for c in cands]
    idx = np.array(list(itertools.product(*[range(len(q)) for q in Q])))
    total = np.zeros(len(idx))
    for i, j in task.moves:
        total += task.time_model.joint_times(Q[j][idx[:, j]] - Q[i][idx[:, i]]).max(axis=1)
    return float(total.min())


@pytest.fixture
def lane_dp_calls(monkeypatch):
    """Counts the bases that went through along_path's per-lane true-cost DP (a lane that cannot keep its least
    motion in every move): the cases that make the wrap choice non-trivial."""
    from robot_placement.evaluation import wraps as lanes

    calls = [0]
    inner = lanes.lanes_min_dp

    def counting(Vs, *args, **kwargs):  # Vs: per lane, shape (M, N, K)
        calls[0] += Vs[0].shape[0]
        return inner(Vs, *args, **kwargs)

    monkeypatch.setattr(lanes, "lanes_min_dp", counting)
    return calls


@pytest.mark.parametrize(
    ("case", "branches", "M"),
    [
        ("ur5:cycle", "all", 150),
        ("s800:open", ("front-up-noflip", "back-down-noflip"), 200),
        ("s800:cycle", ("front-up-noflip", "back-down-noflip"), 200),
    ],
)
def test_wraps_along_path_equal_exhaustive_dp(case, branches, M, lane_dp_calls):
    """Named branch: evaluate_many's time equals select_wraps over every wrap of every solution of that branch."""
    task = task_case(case)
    robot = task.robot
    X = random_bases(task, M, np.random.default_rng(5), far=1)
    if robot.name == "ur5":
        X[:, :2] *= 1.5  # farther from the poses: more joints wind over the cycle
    branches = robot.branch_names if branches == "all" else branches
    compared = 0
    max_dt = max_dp = 0.0
    for b in branches:
        # the numpy path (its lane programmes counted) and the default (the compiled core where it applies)
        both = [rp.evaluate_many(task, X, branch=b, compiled=False), rp.evaluate_many(task, X, branch=b)]
        for m, x in enumerate(X):
            cands = closed_form_candidates(task, x, [{b}] * len(task.poses))
            if cands is None:
                assert not any(evs.reachable[m] for evs in both), (b, m)
                continue
            _, t_sel = wraps.select_wraps(task.time_model, task.cycle, [robot.to_controller(c) for c in cands])
            t_dp = exact_dp(task, cands)
            assert abs(t_sel - t_dp) <= 1e-12  # select_wraps is exhaustive at these sizes
            for evs in both:
                assert evs.reachable[m], (b, m)
                assert abs(evs.time[m] - t_sel) <= 1e-12, (b, m, evs.time[m], t_sel)
                assert np.all(evs.pose_branches[m] == b)
                max_dt = max(max_dt, abs(evs.time[m] - t_sel))
            max_dp = max(max_dp, abs(t_sel - t_dp))
            compared += 1
    assert compared >= M // 2
    if robot.name == "ur5":
        assert lane_dp_calls[0] > 0, "no base exercised the per-lane true-cost DP: the case is too easy"
    print(
        f"\n[wraps {case}] branches={len(branches)} bases={M} compared={compared} "
        f"max |along_path - select_wraps|={max_dt:.2e} s, |select_wraps - own DP|={max_dp:.2e} s, "
        f"bases through the lane DP={lane_dp_calls[0]}"
    )


@pytest.mark.parametrize(("case", "M"), [("s800:open", 60), ("s800:cycle", 60), ("ur5:cycle", 10)])
def test_wraps_mixed_equals_exact_dp(case, M):
    """Mixed: each pose on any branch; the least time over every slot and wrap of every pose (own exact DP)."""
    task = task_case(case)
    X = random_bases(task, M, np.random.default_rng(6), far=1)
    evs = rp.evaluate_many(task, X, branch="mixed")
    allowed = [set(task.robot.branch_names)] * len(task.poses)
    compared, max_dt = 0, 0.0
    for m, x in enumerate(X):
        cands = closed_form_candidates(task, x, allowed)
        if cands is None:
            assert not evs.reachable[m]
            continue
        t = exact_dp(task, cands)
        assert evs.reachable[m] and abs(evs.time[m] - t) <= 1e-12, (m, evs.time[m], t)
        max_dt = max(max_dt, abs(evs.time[m] - t))
        compared += 1
    assert compared >= M // 2
    print(f"\n[wraps mixed {case}] bases={M} compared={compared} max |dt|={max_dt:.2e} s")


def test_wraps_brute_force_three_pose_cycle():
    """A 3-pose UR5 cycle (32 wraps per pose): itertools.product over every combination, 20 bases."""
    task = dataclasses.replace(shipped_task("ur5_cycle"), poses=shipped_task("ur5_cycle").poses[:3], cycle=True)
    X = random_bases(task, 20, np.random.default_rng(8), far=0)
    compared, max_dt = 0, 0.0
    for b in ("sp-ep-wp", "sn-ep-wn"):
        evs = rp.evaluate_many(task, X, branch=b)
        for m, x in enumerate(X):
            cands = closed_form_candidates(task, x, [{b}] * 3)
            if cands is None:
                assert not evs.reachable[m]
                continue
            t_brute = brute_force(task, cands)
            _, t_sel = wraps.select_wraps(task.time_model, True, [task.robot.to_controller(c) for c in cands])
            assert abs(t_sel - t_brute) <= 1e-12
            assert abs(evs.time[m] - t_brute) <= 1e-12, (b, m, evs.time[m], t_brute)
            max_dt = max(max_dt, abs(evs.time[m] - t_brute))
            compared += 1
    assert compared >= 20
    print(f"\n[wraps brute force ur5 3-pose cycle] compared={compared} max |dt|={max_dt:.2e} s")


# -- 5. batched kinematics against Pinocchio -------------------------------------------------------------------


@pytest.mark.parametrize("name", ["s800", "ur5", "planar2", "panda", "irb2400"])
def test_chain_kinematics_match_pinocchio(robots, name):
    robot = robots(name)
    rng = np.random.default_rng(2)
    lo, hi = np.maximum(robot.urdf_lower, -2 * np.pi), np.minimum(robot.urdf_upper, 2 * np.pi)
    U = rng.uniform(lo, hi, (200, robot.nv))
    f = robot.chain.frames(U.reshape(20, 10, robot.nv))  # any leading shape
    J = robot.chain.jacobians(f)
    assert f.tip_R.shape == (20, 10, 3, 3) and J.shape == (20, 10, 6, robot.nv)
    model, data = robot.model, robot.model.createData()
    err = 0.0
    for i, u in enumerate(U):
        a, b = divmod(i, 10)
        pin.forwardKinematics(model, data, u)
        M = pin.updateFramePlacement(model, data, robot.tip_id)
        pin.computeJointJacobians(model, data, u)
        J_ref = pin.getFrameJacobian(model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)
        errs = [
            np.abs(f.tip_R[a, b] - M.rotation).max(),
            np.abs(f.tip_p[a, b] - M.translation).max(),
            np.abs(J[a, b] - J_ref).max(),
        ]
        for j in range(1, model.njoints):
            errs += [
                np.abs(f.R[a, b, j - 1] - data.oMi[j].rotation).max(),
                np.abs(f.p[a, b, j - 1] - data.oMi[j].translation).max(),
            ]
        assert max(errs) <= 1e-12, (name, i, errs)
        err = max(err, max(errs))
    print(f"\n[kinematics {name}] configurations=200 max error vs Pinocchio={err:.2e}")


# -- 6. cheap rejection on the damped path, and the reach --------------------------------------------------------


@pytest.fixture
def ik_calls(monkeypatch):
    """Counts damped IK searches and runs (Pinocchio and compiled), with the targets' distances from joint 1."""
    calls = {"branches": [], "runs": []}
    search, run = rp_ik.solve_branches, rp_damped.solve_ik
    search_many, run_many = rp_ik.solve_branches_many, rp_damped.solve_ik_many

    def distance(robot, p):
        return float(np.linalg.norm(p - robot.model.jointPlacements[1].translation))

    def counting_search(robot, target, *args, **kwargs):
        calls["branches"].append(distance(robot, target.translation))
        return search(robot, target, *args, **kwargs)

    def counting_run(robot, target, *args, **kwargs):
        calls["runs"].append(distance(robot, target.translation))
        return run(robot, target, *args, **kwargs)

    def counting_search_many(robot, R, p, *args, **kwargs):
        calls["branches"].extend(distance(robot, x) for x in p)
        return search_many(robot, R, p, *args, **kwargs)

    def counting_run_many(robot, R, p, *args, **kwargs):
        calls["runs"].extend(distance(robot, x) for x in p)
        return run_many(robot, R, p, *args, **kwargs)

    monkeypatch.setattr(rp_ik, "solve_branches", counting_search)
    monkeypatch.setattr(rp_damped, "solve_ik", counting_run)
    monkeypatch.setattr(rp_ik, "solve_branches_many", counting_search_many)
    monkeypatch.setattr(rp_damped, "solve_ik_many", counting_run_many)
    return calls


@pytest.mark.parametrize(("case", "ik"), [("panda:open", None), ("s800:open", "damped")])
def test_far_pose_rejected_without_ik(case, ik, ik_calls):
    task = task_case(case)
    robot = task.robot
    reach = robot.chain.reach
    o1 = robot.model.jointPlacements[1].translation  # joint 1's origin (base at the world origin below)
    out = (task.poses[0].translation - o1) / np.linalg.norm(task.poses[0].translation - o1)
    far = pin.SE3(task.poses[0].rotation, o1 + 1.2 * reach * out)  # 20 % beyond the reach
    one_far = dataclasses.replace(task, poses=(task.poses[0], far), cycle=False, branch="auto")
    with pytest.raises(rp.UnreachableError) as e:
        rp.evaluate(one_far, pin.SE3.Identity(), ik=ik)
    assert e.value.pose_index == 1 and e.value.reason == "out of reach"
    assert ik_calls["branches"] and max(ik_calls["branches"]) < reach  # only the near pose was searched
    assert not ik_calls["runs"] or max(ik_calls["runs"]) < reach
    X = np.zeros((5, 6))
    X[:, 0] = np.linspace(-0.02, 0.02, 5)
    far2 = pin.SE3(far.rotation, o1 - 1.2 * reach * out)
    all_far = dataclasses.replace(one_far, poses=(far, far2))
    n_search, n_run = len(ik_calls["branches"]), len(ik_calls["runs"])
    evs = rp.evaluate_many(all_far, X, ik=ik)
    assert not evs.reachable.any() and np.all(evs.time == np.inf)
    assert len(ik_calls["branches"]) == n_search and len(ik_calls["runs"]) == n_run, "an IK ran for a far pose"
    evs = rp.evaluate_many(one_far, X, ik=ik)
    assert not evs.reachable.any()
    assert max(ik_calls["branches"][n_search:]) < reach and len(ik_calls["branches"]) - n_search == len(X)
    print(f"\n[reject {case} ik={ik}] searches={len(ik_calls['branches'])} IK runs={len(ik_calls['runs'])}, none far")


@pytest.mark.parametrize("name", ["planar2", "s800", "ur5", "panda", "irb2400"])
def test_reach_bounds_the_tip_distance(robots, name):
    robot = robots(name)
    rng = np.random.default_rng(4)
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    U = rng.uniform(lo, hi, (5000, robot.nv))
    data = robot.model.createData()
    o1 = robot.model.jointPlacements[1].translation
    d = np.array([pin_tip(robot, data, u).translation - o1 for u in U])
    if robot.task_space == "planar":
        d = d[:, :2]
    dist = np.linalg.norm(d, axis=1).max()
    assert dist <= robot.chain.reach
    if name == "planar2":
        assert abs(robot.chain.reach - 0.2) <= 1e-12
        assert dist >= 0.99 * robot.chain.reach
    print(f"\n[reach {name}] reach={robot.chain.reach:.6f} m sampled max={dist:.6f} m ({dist / robot.chain.reach:.1%})")


# -- 7. the solver choice -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "expected"), [("planar2", "planar2r"), ("s800", "opw"), ("ur5", "ur"), ("ur10", "ur"), ("panda", "panda")]
)
def test_solver_choice(name, expected):
    robot = rp.load_robot(name)
    assert robot.ik_name == expected
    assert robot.ik_note
    if name == "panda":  # a 7-joint arm that is not SRS: He & Liu's closed form with q7 as parameter
        assert "He & Liu" in robot.ik_note


def test_near_opw_urdf_falls_back_to_damped(urdf_dir, robots):
    path = urdf_dir / "irb2400_off.urdf"
    path.write_text(urdf_text(IRB2400_OFF, IRB2400_TOOL, name="irb2400_off"))
    robot = rp.load_robot(path)
    assert robots("irb2400").ik_name == "opw"
    assert robot.ik_name == "damped"
    note = robot.ik_note
    assert "opw" in note and "joint 6" in note and "1 mm" in note, note
    print(f"\n[near OPW] note: {note}")


# -- 8. the command line ------------------------------------------------------------------------------------


def test_cli_evaluate_reports_the_solver(capsys):
    path = str(task_path("s800_paper"))
    assert main(["evaluate", path, "--json"]) == 0
    fast = json.loads(capsys.readouterr().out)
    assert main(["evaluate", path, "--json", "--ik", "damped"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert fast["ik"] == "opw" and ref["ik"] == "damped"
    assert abs(fast["time"] - ref["time"]) <= 1e-9 + 1e-15  # both rounded to 1e-9 s
    assert fast["branch"] == ref["branch"]
    assert [m["limiting_joint"] for m in fast["moves"]] == [m["limiting_joint"] for m in ref["moves"]]
    print(f"\n[cli] opw {fast['time']} s, damped {ref['time']} s, branch {fast['branch']}")
