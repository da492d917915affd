"""The batched damped IK against the scalar one (Pinocchio) and against Pinocchio's SE(3) log.

The batched solver (``robot_placement.ik.damped.solve_branches_many``, used by ``DampedSolver``) repeats the
scalar iteration operation for operation, so the comparisons below are exact where the design makes them so
(kinematics, runs, searches, evaluations) and to 1e-12 against Pinocchio's ``log6`` / ``Jlog6``; the
figures are printed (``pytest -s``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.ik import DampedSolver, damped
from robot_placement.poses import pose_from_vector


def random_poses(rng: np.random.Generator, n: int):
    """Rotations at every angle, many near 0 and near pi (and exactly 0 and pi), translations of every scale."""
    R, p = [], []
    for k in range(n):
        a = rng.standard_normal(3)
        a /= np.linalg.norm(a)
        kind = k % 7
        if kind == 0:
            theta = rng.uniform(0, np.pi)
        elif kind == 1:
            theta = 10 ** rng.uniform(-10, -2)  # near 0, across the series thresholds eps^(1/3), eps^(1/4)
        elif kind == 2:
            theta = np.pi - 10 ** rng.uniform(-10, -1)  # near pi, across the axis-from-diagonal branch
        elif kind == 3:
            theta = rng.uniform(2e-3, 3e-3)  # around the acos / expansion switch (trace = 3 - eps^(1/3))
        else:
            theta = [0.0, np.pi, rng.uniform(np.pi - 0.01, np.pi)][kind - 4]
        Rk = pin.exp3(a * theta) if kind != 5 else 2 * np.outer(a, a) - np.eye(3)  # kind 5: exactly pi
        R.append(Rk)
        p.append(rng.standard_normal(3) * 10 ** rng.uniform(-6, 0))
    return np.array(R), np.array(p)


def in_limit_configurations(robot, rng, n):
    lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
    return rng.uniform(lo, hi, (n, robot.nv))


def targets_of(robot, U):
    f = robot.chain.frames(U)
    return f.tip_R, f.tip_p


def test_log6_and_jlog6_match_pinocchio():
    R, p = random_poses(np.random.default_rng(0), 3500)
    v = damped.log6_batch(R, p)
    J = damped.jlog6_batch(R, p)
    v_ref = np.array([pin.log6(pin.SE3(Ri, pi)).vector for Ri, pi in zip(R, p, strict=True)])
    J_ref = np.array([pin.Jlog6(pin.SE3(Ri, pi)) for Ri, pi in zip(R, p, strict=True)])
    ev, eJ = np.abs(v - v_ref).max(), np.abs(J - J_ref).max()
    exact = np.mean(np.all(v == v_ref, axis=1) & np.all(J == J_ref, axis=(1, 2)))
    print(f"\n[log6/Jlog6] poses={len(p)} max |dlog6|={ev:.1e} max |dJlog6|={eJ:.1e} bitwise equal: {exact:.1%}")
    assert ev <= 1e-12 and eJ <= 1e-12
    # batch shapes pass through
    assert damped.log6_batch(R[:6].reshape(2, 3, 3, 3), p[:6].reshape(2, 3, 3)).shape == (2, 3, 6)
    assert damped.jlog6_batch(R[:6].reshape(3, 2, 3, 3), p[:6].reshape(3, 2, 3)).shape == (3, 2, 6, 6)


@pytest.mark.parametrize("name", ["panda", "s800", "ur5", "planar2"])
def test_batched_residual_is_the_scalar_one(name):
    """Kinematics, log6 and Jlog6 in Pinocchio's operation order: the residual and its Jacobian bitwise."""
    robot = rp.load_robot(name)
    rng = np.random.default_rng(1)
    U = in_limit_configurations(robot, rng, 300)
    near = U + rng.standard_normal(U.shape) * 10 ** rng.uniform(-9, -1, (len(U), 1))  # small and large errors
    R, p = targets_of(robot, near)
    r, J = damped.batch_residual(robot, U, R, p)
    exact = 0
    for i in range(len(U)):
        r_ref, J_ref, _ = damped.residual(robot, U[i], pin.SE3(R[i], p[i]))
        assert np.abs(r[i] - r_ref).max() <= 1e-12 and np.abs(J[i] - J_ref).max() <= 1e-12
        exact += np.array_equal(r[i], r_ref) and np.array_equal(J[i], J_ref)
    print(f"\n[residual {name}] bitwise equal {exact}/{len(U)}")
    assert exact == len(U)


def synthetic_robot(kinds, rng, planar=False):
    """A chain of the given Pinocchio joint kinds with random placements (prismatic joints, x and y axes)."""
    from robot_placement.robots import Robot

    model, parent = pin.Model(), 0
    for k, kind in enumerate(kinds):
        placement = pin.SE3(pin.exp3(rng.standard_normal(3)), rng.standard_normal(3) * 0.3)
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        if kind == "RU":
            joint = pin.JointModelRevoluteUnaligned(axis)
        elif kind == "PU":
            joint = pin.JointModelPrismaticUnaligned(axis)
        else:
            joint = getattr(pin, "JointModel" + kind)()
        parent = model.addJoint(parent, joint, placement, f"j{k}")
    model.lowerPositionLimit[:], model.upperPositionLimit[:] = -2.0, 2.0
    tool = pin.SE3(pin.exp3(rng.standard_normal(3)), rng.standard_normal(3) * 0.1)
    model.addFrame(pin.Frame("tip", parent, 0, tool, pin.FrameType.OP_FRAME))
    return Robot("synthetic", model, "tip", task_space="planar" if planar else "pose", branch_tests=())


@pytest.mark.parametrize(
    ("kinds", "planar"), [(("RX", "PY", "RU", "PZ", "RY", "PU", "RZ"), False), (("PX", "RY", "RU"), True)]
)
def test_batched_residual_of_every_joint_kind(kinds, planar):
    rng = np.random.default_rng(6)
    robot = synthetic_robot(kinds, rng, planar)
    U, T = rng.uniform(-2, 2, (100, robot.nv)), rng.uniform(-2, 2, (100, robot.nv))
    R, p = targets_of(robot, T)
    r, J = damped.batch_residual(robot, U, R, p)
    for i in range(len(U)):
        r_ref, J_ref, _ = damped.residual(robot, U[i], pin.SE3(R[i], p[i]))
        assert np.array_equal(r[i], r_ref) and np.array_equal(J[i], J_ref), i
    runs = damped.solve_ik_many(robot, R[:40], p[:40], U[:40])
    for i, b in enumerate(runs):
        assert np.array_equal(b.u, damped.solve_ik(robot, pin.SE3(R[i], p[i]), U[i]).u)


@pytest.mark.parametrize("name", ["panda", "s800", "planar2"])
def test_batched_runs_are_the_scalar_runs(name):
    """solve_ik_many: every LM run's iterate, flag, errors and iteration count bitwise those of solve_ik."""
    robot = rp.load_robot(name)
    rng = np.random.default_rng(2)
    R, p = targets_of(robot, in_limit_configurations(robot, rng, 150))
    U0 = in_limit_configurations(robot, rng, 150)
    batch = damped.solve_ik_many(robot, R, p, U0)
    for i, b in enumerate(batch):
        a = damped.solve_ik(robot, pin.SE3(R[i], p[i]), U0[i])
        assert np.array_equal(a.u, b.u) and a.converged == b.converged and a.iterations == b.iterations
        assert a.position_error == b.position_error and a.rotation_error == b.rotation_error
    print(f"\n[runs {name}] {len(batch)} runs bitwise equal, {sum(b.converged for b in batch)} converged")


def unreachable_targets(robot, rng, n):
    """Poses inside the reach sphere that the arm cannot take: 1.0 to 1.25 times its farthest sampled tip."""
    R, p = targets_of(robot, in_limit_configurations(robot, rng, 2000))
    o1 = robot.chain.place_p[0]
    d = np.linalg.norm(p - o1, axis=1)
    k = rng.choice(len(p), n)
    scale = rng.uniform(1.0, 1.25, n) * d.max() / d[k]
    return R[k], o1 + (p[k] - o1) * scale[:, None]


def compare(robot, solver, R, p, warm=None, wanted=None):
    """DampedSolver.solve_many against solve_branches target by target; returns (targets solved, solutions)."""
    sols = solver.solve_many(R, p, warm=warm, wanted=wanted)
    names = robot.branch_names
    solved = found = 0
    for i in range(len(p)):
        ref = rp.ik.solve_branches(robot, pin.SE3(R[i], p[i]), None if warm is None else warm[i], wanted)
        got = {names[s]: sols.u[i, s] for s in np.nonzero(sols.valid[i])[0]}
        if np.linalg.norm(p[i] - robot.chain.place_p[0]) > robot.chain.reach * (1 + 1e-9):
            ref = {}  # the cheap rejection (the scalar search would find nothing either)
        assert set(got) == set(ref), (i, sorted(got), sorted(ref))
        for b, u in ref.items():
            assert np.array_equal(got[b], u), (i, b, np.abs(got[b] - u).max())
        solved += bool(ref)
        found += len(ref)
    return solved, found


def test_panda_batch_equals_scalar():
    robot = rp.load_robot("panda")
    rng = np.random.default_rng(3)
    R1, p1 = targets_of(robot, in_limit_configurations(robot, rng, 300))
    R2, p2 = unreachable_targets(robot, rng, 40)
    R, p = np.concatenate([R1, R2]), np.concatenate([p1, p2])
    solved, _ = compare(robot, robot.ik, R, p)
    print(f"\n[panda] targets={len(p)} solved={solved}: same branches, joint values bitwise equal")
    assert solved >= 200  # the six seeds reach most of them (250 of these 300), the same ones in both paths


@pytest.mark.parametrize("name", ["s800", "ur5", "planar2"])
def test_forced_damped_batch_equals_scalar(name):
    """Every branch cold; then one branch with warm starts from the neighbouring target (the per-base calls)."""
    robot = rp.load_robot(name)
    solver = DampedSolver(robot)
    rng = np.random.default_rng(4)
    n = {"s800": 60, "ur5": 40, "planar2": 200}[name]
    U = in_limit_configurations(robot, rng, n)
    R, p = targets_of(robot, U)
    R2, p2 = unreachable_targets(robot, rng, 10)
    solved, found = compare(robot, solver, np.concatenate([R, R2]), np.concatenate([p, p2]))
    branch = robot.branch_of(U[0])
    moved = targets_of(robot, U + rng.standard_normal(U.shape) * 1e-3)  # each target moved a little
    solved_w, _ = compare(robot, solver, *moved, warm=solutions_by_branch(robot, solver, R, p), wanted=(branch,))
    print(f"\n[{name} damped] all branches: {solved} targets, {found} solutions; one branch warm: {solved_w}")
    assert solved >= 0.9 * n


def solutions_by_branch(robot, solver, R, p):
    """Per target, branch name -> solution (the warm starts of the next base's search)."""
    sols = solver.solve_many(R, p)
    return [{robot.branch_names[s]: sols.u[i, s] for s in np.nonzero(sols.valid[i])[0]} for i in range(len(p))]


def test_a_target_alone_is_solved_as_in_a_batch():
    """The batched driver (numpy pool only, no scalar tail) gives a target the same solutions in any company."""
    robot = rp.load_robot("panda")
    rng = np.random.default_rng(5)
    R1, p1 = targets_of(robot, in_limit_configurations(robot, rng, 180))
    R2, p2 = unreachable_targets(robot, rng, 20)
    R, p = np.concatenate([R1, R2]), np.concatenate([p1, p2])
    batch = damped.solve_branches_many(robot, R, p)
    order = rng.permutation(len(p))
    shuffled = damped.solve_branches_many(robot, R[order], p[order], speculation=3, scalar_below=1)
    for i in range(0, len(p), 7):
        alone = damped.solve_branches_many(robot, R[i : i + 1], p[i : i + 1], scalar_below=0)[0]
        other = shuffled[int(np.nonzero(order == i)[0][0])]
        for res in (alone, other):
            assert set(res) == set(batch[i]) and all(np.array_equal(res[b], batch[i][b]) for b in res)
    print(f"\n[independence] {len(range(0, len(p), 7))} targets alone = in a batch of {len(p)} = shuffled")


def test_evaluate_many_equals_evaluate_for_panda():
    robot = rp.load_robot("panda")
    cfg = [np.array([0, -0.3, 0, -2.2, 0, 2.0, 0.8]), np.array([0.5, -0.1, 0.2, -2.0, 0.1, 1.9, 0.5])]
    task = rp.Task(
        robot=robot,
        poses=tuple(robot.tip_pose(c) for c in cfg),
        time_model=rp.PaperTimeModel(np.full(7, 1.0)),
        bounds={"x": (-0.3, 0.3), "y": (-0.3, 0.3)},
    )
    g = np.linspace(-0.3, 0.3, 6)
    X = np.zeros((len(g) ** 2 + 2, 6))
    X[: len(g) ** 2, :2] = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    X[-2:, :2] = [[1.2, 0.0], [0.0, -0.9]]  # out of reach
    evs = rp.evaluate_many(task, X, ik="damped")
    reached = 0
    for m, x in enumerate(X):
        try:
            ev = rp.evaluate(task, pose_from_vector(x), ik="damped")
        except rp.UnreachableError:
            assert not evs.reachable[m] and evs.time[m] == np.inf
            continue
        reached += 1
        assert evs.reachable[m] and evs.time[m] == ev.time
        assert evs.branch[m] == ev.branch and tuple(evs.pose_branches[m]) == ev.pose_branches
        assert np.array_equal(evs.move_times[m], [mv.time for mv in ev.moves])
        assert bool(evs.singular[m]) == bool(ev.singular_poses)
    print(f"\n[evaluate panda] {len(X)} bases, {reached} reachable: evaluate_many == evaluate")
    assert reached >= 20
