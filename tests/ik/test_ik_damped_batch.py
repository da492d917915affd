"""The compiled damped IK (``robot_placement.ik.lm_kernel``, numba) against the Pinocchio one.

The compiled LM repeats the iteration of ``damped.solve_ik`` (Pinocchio's kinematics, ``log6``, ``Jlog6``)
with a Cholesky-type solve of the damped system instead of LAPACK's LU, so the comparisons are to rounding:
the residual and its Jacobian to 1e-12, runs with the same flags and iteration counts, searches with the
same branches and solutions (modulo 2 pi for the non-redundant arms, whose searches may converge on another
representation). A target's solution does not depend on the other targets of a call (bitwise), and
``evaluate_many`` equals ``evaluate`` on the panda (bitwise: both take the compiled path).
The figures are printed (``pytest -s``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.ik import damped, lm_kernel, same_configuration
from robot_placement.poses import pose_from_vector
from robot_placement.robot.robot import Robot


def _load(name: str):
    """The robot; the Panda without its branch tests (ik/panda.py gives it 8): the one-branch redundant arm whose
    damped IK takes the compiled batch path, which these tests are about."""
    robot = rp.load_robot(name)
    if name != "panda":
        return robot
    return Robot(robot.name, robot.model, robot.tip, branch_tests=())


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


def residual_tolerance(r_ref: np.ndarray) -> float:
    """1e-12, widened by 1 / sin(theta) near a rotation error of pi, where log3 amplifies rounding (d theta / d cos)."""
    theta = np.linalg.norm(r_ref[3:]) if len(r_ref) == 6 else 0.0
    return 1e-12 / max(abs(np.sin(theta)), 1e-2) if theta > np.pi / 2 else 1e-12


def test_log6_and_jlog6_match_pinocchio():
    R, p = random_poses(np.random.default_rng(0), 3500)
    v, J = lm_kernel.log6_and_jlog6(R, p)
    v_ref = np.array([pin.log6(pin.SE3(Ri, pi)).vector for Ri, pi in zip(R, p, strict=True)])
    J_ref = np.array([pin.Jlog6(pin.SE3(Ri, pi)) for Ri, pi in zip(R, p, strict=True)])
    ev, eJ = np.abs(v - v_ref).max(), np.abs(J - J_ref).max()
    print(f"\n[log6/Jlog6] poses={len(p)} max |dlog6|={ev:.1e} max |dJlog6|={eJ:.1e}")
    assert ev <= 1e-12 and eJ <= 1e-12


@pytest.mark.parametrize("name", ["panda", "s800", "ur5", "planar2"])
def test_compiled_residual_is_pinocchios(name):
    robot = _load(name)
    rng = np.random.default_rng(1)
    U = in_limit_configurations(robot, rng, 300)
    near = U + rng.standard_normal(U.shape) * 10 ** rng.uniform(-9, -1, (len(U), 1))  # small and large errors
    R, p = targets_of(robot, near)
    r, J = damped.residual_many(robot, U, R, p)
    err = 0.0
    for i in range(len(U)):
        r_ref, J_ref, _ = damped.residual(robot, U[i], pin.SE3(R[i], p[i]))
        e = max(np.abs(r[i] - r_ref).max(), np.abs(J[i] - J_ref).max())
        assert e <= residual_tolerance(r_ref), i
        err = max(err, e)
    print(f"\n[residual {name}] max difference {err:.1e}")


@pytest.mark.parametrize(
    ("kinds", "planar"), [(("RX", "PY", "RU", "PZ", "RY", "PU", "RZ"), False), (("PX", "RY", "RU"), True)]
)
def test_compiled_residual_of_every_joint_kind(kinds, planar):
    rng = np.random.default_rng(6)
    robot = synthetic_robot(kinds, rng, planar)
    U, T = rng.uniform(-2, 2, (100, robot.nv)), rng.uniform(-2, 2, (100, robot.nv))
    R, p = targets_of(robot, T)
    r, J = damped.residual_many(robot, U, R, p)
    for i in range(len(U)):
        r_ref, J_ref, _ = damped.residual(robot, U[i], pin.SE3(R[i], p[i]))
        tol = residual_tolerance(r_ref)
        assert np.abs(r[i] - r_ref).max() <= tol and np.abs(J[i] - J_ref).max() <= tol, i
    assert_runs_agree(robot, R[:40], p[:40], U[:40], min_converged=1)


def assert_runs_agree(robot, R, p, U0, min_converged):
    """solve_ik_many against solve_ik run by run: flags and iterations equal, solutions to 1e-9 rad."""
    runs = damped.solve_ik_many(robot, R, p, U0)
    du = 0.0
    for i in range(len(p)):
        a = damped.solve_ik(robot, pin.SE3(R[i], p[i]), U0[i])
        assert a.converged == runs.converged[i] and a.iterations == runs.iterations[i], i
        if a.converged:
            du = max(du, np.abs(a.u - runs.u[i]).max())
            assert runs.position_error[i] <= damped.POSITION_TOL and runs.rotation_error[i] <= damped.ROTATION_TOL
    assert du <= 1e-9
    assert runs.converged.sum() >= min_converged
    return runs, du


@pytest.mark.parametrize("name", ["panda", "s800", "planar2"])
def test_compiled_runs_are_the_pinocchio_runs(name):
    robot = _load(name)
    rng = np.random.default_rng(2)
    R, p = targets_of(robot, in_limit_configurations(robot, rng, 150))
    U0 = in_limit_configurations(robot, rng, 150)
    runs, du = assert_runs_agree(robot, R, p, U0, min_converged=30)
    print(
        f"\n[runs {name}] {len(p)} runs, same flags and iterations, {runs.converged.sum()} converged, max |du| {du:.1e}"
    )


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


def unreachable_targets(robot, rng, n):
    """Poses inside the reach sphere that the arm cannot take: 1.0 to 1.25 times its farthest sampled tip."""
    R, p = targets_of(robot, in_limit_configurations(robot, rng, 2000))
    o1 = robot.chain.place_p[0]
    d = np.linalg.norm(p - o1, axis=1)
    k = rng.choice(len(p), n)
    scale = rng.uniform(1.0, 1.25, n) * d.max() / d[k]
    return R[k], o1 + (p[k] - o1) * scale[:, None]


def targets_with_far_ones(robot, rng, n_in: int, n_out: int):
    """n_in targets of in-limit configurations, then n_out poses inside the reach sphere the arm cannot take."""
    R1, p1 = targets_of(robot, in_limit_configurations(robot, rng, n_in))
    R2, p2 = unreachable_targets(robot, rng, n_out)
    return np.concatenate([R1, R2]), np.concatenate([p1, p2])


def assert_searches_agree(robot, R, p, warm=None, wanted=None, allowed_misses=0):
    """solve_branches_many against solve_branches target by target; returns (targets solved, max |du|, differing).

    A target agrees when both find the same branches with the same solutions (1e-9 rad; modulo 2 pi: a
    non-redundant arm's search may end on another representation of a solution). One that does not is a run
    on the edge of converging that ended the other way after a rounding-level difference, after which the
    search goes on from other seeds.
    """
    many = damped.solve_branches_many(robot, R, p, warm, wanted)
    solved, du, differ = 0, 0.0, 0
    for i in range(len(p)):
        ref = damped.solve_branches(robot, pin.SE3(R[i], p[i]), None if warm is None else warm[i], wanted)
        d = [many[i][b] - u for b, u in ref.items() if b in many[i]]
        d = [np.where(robot.revolute, np.angle(np.exp(1j * x)), x) for x in d]
        e = max((float(np.abs(x).max()) for x in d), default=0.0)
        if set(ref) != set(many[i]):
            differ += 1
            continue
        if e > 1e-9 and robot.nv <= robot.task_dim:
            # a non-redundant arm near a singularity: two runs that differ in rounding end on two points
            # of the IK's tolerance (1e-9 m / 1e-9 rad) apart along the singular direction; the same
            # solution when the difference is what that tolerance allows there (ik.same_configuration)
            u_ref = np.array([ref[b] for b in ref])  # (B, nv): each branch's solution, and the other search's
            u_many = np.array([many[i][b] for b in ref])[:, None, :]
            if same_configuration(robot, robot.chain.frames(u_ref), u_ref, u_many).all():
                e = 0.0
        if e > 1e-9:
            differ += 1
            continue
        du = max(du, e)
        solved += bool(ref)
    assert differ <= allowed_misses, differ
    return solved, du, differ


def test_panda_compiled_search_is_the_pinocchio_search():
    robot = _load("panda")
    R, p = targets_with_far_ones(robot, np.random.default_rng(3), 300, 40)
    # a run on the edge of converging may end the other way after a rounding-level difference: 1 in 100
    solved, du, differ = assert_searches_agree(robot, R, p, allowed_misses=len(p) // 100)
    print(f"\n[panda] targets={len(p)} solved={solved} max |du|={du:.1e}, searches that differ: {differ}")
    assert solved >= 200  # the six seeds reach most of them (250 of these 300)


@pytest.mark.parametrize("name", ["s800", "ur5", "planar2"])
def test_compiled_search_of_branched_arms(name):
    """Every branch cold; then one branch with warm starts from the neighbouring target (the per-base calls)."""
    robot = _load(name)
    rng = np.random.default_rng(4)
    n = {"s800": 60, "ur5": 40, "planar2": 200}[name]
    U = in_limit_configurations(robot, rng, n)
    R, p = targets_of(robot, U)
    R2, p2 = unreachable_targets(robot, rng, 10)
    solved, du, _ = assert_searches_agree(robot, np.concatenate([R, R2]), np.concatenate([p, p2]))
    branch = robot.branch_of(U[0])
    moved = targets_of(robot, U + rng.standard_normal(U.shape) * 1e-3)  # each target moved a little
    found = damped.solve_branches_many(robot, R, p)
    warm = [dict(f) for f in found]
    solved_w, du_w, _ = assert_searches_agree(robot, *moved, warm=warm, wanted=(branch,))
    print(f"\n[{name} compiled] all branches: {solved} targets (|du| {du:.1e}); one branch warm: {solved_w}")
    assert solved >= 0.9 * n


def test_a_target_alone_is_solved_as_in_a_batch():
    """A target's runs do not depend on the other targets of the call: alone = in a batch = shuffled, bitwise."""
    robot = _load("panda")
    rng = np.random.default_rng(5)
    R, p = targets_with_far_ones(robot, rng, 180, 20)
    batch = damped.solve_branches_many(robot, R, p)
    order = rng.permutation(len(p))
    shuffled = damped.solve_branches_many(robot, R[order], p[order])
    for i in range(0, len(p), 7):
        alone = damped.solve_branches_many(robot, R[i : i + 1], p[i : i + 1])[0]
        other = shuffled[int(np.nonzero(order == i)[0][0])]
        for res in (alone, other):
            assert set(res) == set(batch[i]) and all(np.array_equal(res[b], batch[i][b]) for b in res)
    print(f"\n[independence] {len(range(0, len(p), 7))} targets alone = in a batch of {len(p)} = shuffled")


def test_evaluate_many_equals_evaluate_for_panda():
    robot = _load("panda")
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
