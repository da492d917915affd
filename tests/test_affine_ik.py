"""Taylor models of the closed-form IK (robot_placement/affine.py, affine_ik.py) against brute force.

The references are built here: the arithmetic's rules against the functions sampled densely over the operand's
cell; the joint enclosure against the program solved at random bases and the vertices of its cell (every IK slot
FK-checked by the solver, the slot of the program's branch, the 2 pi wrap nearest the taught joints, written out
below); the proven worst case against the program's largest time (eq. 1 written out) over a 5^6 grid of the box
plus random points, and against the evaluator itself.
"""

from itertools import product

import numpy as np
import pytest

import robot_placement as rp
from robot_placement import affine as af
from robot_placement.affine_ik import (
    applies,
    branch_tests_kept,
    joint_enclosure,
    opw_joints,
    prove_box_affine,
    targets,
    ur_joints,
)
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.held import held_slots
from robot_placement.ik import manipulability_of_frames
from robot_placement.paper import task_path
from robot_placement.poses import targets_in_base
from robot_placement.robustness import Program, certify_box, default_tolerance

DELTA = default_tolerance(False)  # +-5 mm, +-0.5 deg on all six DOFs
DOFS = np.arange(6)


@pytest.fixture(scope="module")
def shipped():
    """The S-800 paper, UR5 cycle and UR10 ceiling tasks at their own bases, with their programs."""
    out = {}
    for name in ("s800_paper", "ur5_cycle", "ur10_ceiling"):
        task = rp.load_task(task_path(name))
        ev = rp.evaluate(task, task.base)
        out[name] = (task, Program(task, ev), np.asarray(ev.base_vector, float))
    return out


def _eps(n: int, k: int, seed: int) -> np.ndarray:
    """The 2^k vertices of [-1, 1]^k, then n uniform random points."""
    rng = np.random.default_rng(seed)
    return np.vstack([np.array(list(product((-1.0, 1.0), repeat=k))), rng.uniform(-1.0, 1.0, (n, k))])


def _held_reference(prog: Program, X: np.ndarray):
    """The program at bases X (M, 6), brute force: every slot solved and FK-checked, the pose's label, nearest wrap.

    Returns (q (M, N, nv) URDF joints, solved (M, N)).
    """
    task, robot = prog.task, prog.robot
    M, N, nv = len(X), len(task.poses), robot.nv
    R, p = targets_in_base(task, X)
    sols = prog.solver.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3))
    S = sols.valid.shape[1]
    u = sols.u.reshape(M, N, S, nv)
    on = sols.valid.reshape(M, N, S) & (sols.branch.reshape(M, N, S) == prog.labels[None, :, None])
    ref = prog.q_ref[None, :, None, :]
    near = u + np.round((ref - u) / (2 * np.pi)) * 2 * np.pi
    dist = np.where(on, np.abs(near - ref).max(axis=-1), np.inf)
    pick = dist.argmin(axis=-1)
    q = np.take_along_axis(near, pick[..., None, None], axis=2)[:, :, 0]
    return q, on.any(axis=-1)


def _paper_times(prog: Program, q: np.ndarray) -> np.ndarray:
    """Eq. 1 written out: the task time of the URDF joints q (M, N, nv) [s]."""
    task = prog.task
    qc = q @ prog.robot.C.T
    a = np.asarray(task.time_model.accel, float)
    t = 0.0
    for i, j in task.moves:
        t = t + np.max(2.0 * np.sqrt(np.abs(qc[:, j] - qc[:, i]) / a), axis=-1)
    return t


# -- the arithmetic ----------------------------------------------------------------------------------------


def _model(c, g, r=0.0):
    """A scalar model of 2 parameters as a batch of one."""
    return af.Affine(np.array([c], float), np.array(g, float)[:, None], np.array([r], float))


def _inside(model: af.Affine, eps: np.ndarray, values: np.ndarray) -> float:
    """The largest |value - model's linear part| / remainder over the samples (<= 1: enclosed)."""
    lin = model.c[0] + eps @ model.g[:, 0]
    return float(np.max(np.abs(values - lin)) / model.r[0])


def test_rules_enclose_the_functions_over_the_cell():
    """Every rule of affine.py against its function at 4 vertices and 4000 random points of the cell."""
    eps = _eps(4000, 2, seed=3)
    x = _model(0.7, [0.2, -0.1], 0.01)
    y = _model(-0.4, [0.05, 0.15], 0.02)
    xs = 0.7 + eps @ [0.2, -0.1]
    ys = -0.4 + eps @ [0.05, 0.15]
    # the remainders' own share: the samples take the operands' extreme remainders too (both signs)
    for sx, sy in product((-1.0, 1.0), repeat=2):
        X, Y = xs + 0.01 * sx, ys + 0.02 * sy
        cases = {
            "mul": (af.mul(x, y), X * Y),
            "sub": (x - y, X - Y),
            "sin": (af.sin(x), np.sin(X)),
            "cos": (af.cos(y), np.cos(Y)),
            "sqrt": (af.sqrt(x), np.sqrt(X)),
            "reciprocal": (af.reciprocal(y), 1.0 / Y),
            "atan": (af.atan(y * 3.0), np.arctan(3.0 * Y)),
            "asin": (af.asin(y), np.arcsin(Y)),
            "acos": (af.acos(x - 0.2), np.arccos(X - 0.2)),
            "atan2": (af.atan2(y, x), np.arctan2(Y, X)),
            "atan2 across the cut": (af.atan2(y * 0.1, -x), np.arctan2(0.1 * Y, -X)),
            "hypot": (af.hypot(x + 1.0, y), np.hypot(X + 1.0, Y)),
        }
        for name, (m, v) in cases.items():
            assert m.ok()[0], name
            if name.startswith("atan2"):  # continuous through the cut at pi: equal modulo 2 pi
                v = m.c[0] + np.angle(np.exp(1j * (v - m.c[0])))
            assert _inside(m, eps, v) <= 1.0, name


def test_rules_fail_at_their_domain_edges():
    """An operand whose range touches a singular point gives no enclosure (inf remainder), never a value."""
    near_zero = _model(0.05, [0.04, 0.02])  # range [-0.01, 0.11]
    near_one = _model(0.97, [0.02, 0.02])  # range [0.93, 1.01]
    assert not af.sqrt(near_zero).ok()[0]
    assert not af.reciprocal(near_zero).ok()[0]
    assert not af.asin(near_one).ok()[0]
    assert not af.acos(near_one).ok()[0]
    assert not af.atan2(near_zero, near_zero * 0.5).ok()[0]  # around the origin
    assert af.sqrt(near_zero + 0.02).ok()[0] and af.acos(near_one - 0.02).ok()[0]


# -- the joint enclosure -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "ur10_ceiling"])
@pytest.mark.parametrize("scale", [1.0, 0.25])
def test_enclosure_contains_the_program_at_bases_of_the_cell(shipped, name, scale):
    """The enclosure holds the program's joints at the 64 vertices and 800 random bases of the cell."""
    task, prog, x = shipped[name]
    assert applies(prog)
    h = DELTA * scale
    E = joint_enclosure(prog, x[None], h[None], DOFS)
    assert E.closed[0]
    eps = _eps(800, 6, seed=7)
    q, solved = _held_reference(prog, x + eps * h)
    assert solved.all()  # the enclosure's reach proof: every base of the cell reaches every pose
    lin = E.u_c[0][None] + np.einsum("nak,mk->mna", E.u_g[0], eps)
    excess = np.abs(q - lin) / E.u_rem[0][None]
    assert excess.max() <= 1.0
    assert excess.max() > 0.3  # the remainder is not vacuous: the second-order motion fills a good part of it
    # the controller joints likewise, and the manipulability's lower bound
    qc = q @ prog.robot.C.T
    assert np.all(np.abs(qc - (E.q_c[0][None] + np.einsum("nak,mk->mna", E.q_g[0], eps))) <= E.q_rem[0][None])
    w = manipulability_of_frames(prog.robot, prog.robot.chain.frames(q))
    assert np.all(w >= E.w_low[0][None])
    assert np.all(E.w_low[0] > 0.9 * w.min(axis=0))


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle"])
def test_manipulability_factors_equal_the_determinant(shipped, name):
    """At a tiny cell the enclosed |det J| (the closed form's factors) is the computed manipulability."""
    task, prog, x = shipped[name]
    E = joint_enclosure(prog, x[None], 1e-9 * DELTA[None], DOFS)
    q, _ = _held_reference(prog, x[None])
    w = manipulability_of_frames(prog.robot, prog.robot.chain.frames(q))[0]
    np.testing.assert_allclose(E.w_low[0], w, rtol=1e-6)


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle"])
def test_branch_labels_are_proven_kept_and_a_wrong_label_is_not(shipped, name):
    """The branch tests on the enclosed joints (forward kinematics in Taylor models) keep the program's labels over
    the default box, and agree with the robot's own branch_index at its random bases; a flipped label (each test's
    bit in turn) is never proven."""
    task, prog, x = shipped[name]
    labels = np.asarray(prog.labels)
    E = joint_enclosure(prog, x[None], DELTA[None], DOFS)
    assert E.labels.all() and E.closed[0]
    q, _ = _held_reference(prog, x + _eps(300, 6, seed=13) * DELTA)
    assert np.all(prog.robot.branch_index(q) == labels[None])
    Rw = np.array([P.rotation for P in task.poses])
    pw = np.array([P.translation for P in task.poses])
    R, p = targets(x[None], DELTA[None], DOFS, Rw, pw)
    joints = opw_joints if prog.solver.name == "opw" else ur_joints
    u, _ = joints(prog.solver.params, R, p, held_slots(prog))
    assert branch_tests_kept(prog.robot, u, labels).all()
    for bit in range(len(prog.robot.branch_tests)):
        assert not branch_tests_kept(prog.robot, u, labels ^ (1 << bit)).any()


def _task(robot, q) -> rp.Task:
    """The open task through the tip poses at configurations q (N, 6) [rad], base at the origin."""
    poses = tuple(robot.tip_pose(c) for c in q)
    return rp.Task(robot=robot, poses=poses, time_model=rp.PaperTimeModel(np.full(6, 1.7)), cycle=False)


def _singular_program(robot, joint: int) -> Program:
    """The program through a regular pose and the same pose with ``joint`` (0-based) at 0: singular (base at 0)."""
    q = np.deg2rad([20.0, -40.0, 60.0, 30.0, 50.0, 10.0] if robot.name == "s800" else [10, -70, 80, -100, -90, 20])
    q2 = q.copy()
    q2[joint] = 0.0
    task = _task(robot, [q, q2])
    return Program.taught(task, np.array([q, q2]), robot.branch_names[int(robot.branch_index(q))], 1.0)


@pytest.mark.parametrize(
    ("robot_name", "joint", "why"),
    [("ur5", 2, "elbow stretched: the reach edge"), ("ur5", 4, "wrist singularity"), ("s800", 4, "wrist")],
)
@pytest.mark.parametrize("offset", [0.0, 0.3])
def test_a_cell_around_a_singular_pose_does_not_close(request, robot_name, joint, why, offset):
    """The second pose is singular inside the cell (at its centre, or 0.3 of its half-width off it along x): no
    enclosure of it, and no proof over the box."""
    prog = _singular_program(request.getfixturevalue(robot_name), joint)
    h = DELTA * 0.01
    x = np.zeros(6)
    x[0] = offset * h[0]
    assert applies(prog)
    E = joint_enclosure(prog, x[None], h[None], DOFS)
    assert not E.closed[0], why
    pb = prove_box_affine(prog, x, h, max_cells=256)
    assert not pb.proven, why


def test_the_branch_cut_is_not_crossed(ur5):
    """A joint at +-pi at the centre (the wrap point of np.arctan2): enclosed continuously, the program's wrap kept."""
    q = np.deg2rad([10.0, -70.0, 80.0, -100.0, -90.0, 179.9])
    qs = np.array([q, np.deg2rad([60.0, -100.0, 100.0, -90.0, -80.0, 0.0])])
    prog = Program.taught(_task(ur5, qs), qs, "taught", 1.0)
    x = np.zeros(6)
    E = joint_enclosure(prog, x[None], DELTA[None], DOFS)
    assert E.closed[0]
    eps = _eps(500, 6, seed=11)
    qr, solved = _held_reference(prog, x + eps * DELTA)
    assert solved.all()
    raw = np.angle(np.exp(1j * qr[:, 0, 5]))  # the closed form's own joint 6, in (-pi, pi]
    assert raw.min() < -3.0 and raw.max() > 3.0  # it jumps by 2 pi inside the cell
    lin = E.u_c[0][None] + np.einsum("nak,mk->mna", E.u_g[0], eps)
    assert np.all(np.abs(qr - lin) <= E.u_rem[0][None])
    assert np.ptp(qr[:, 0, 5]) < 0.1  # the program's does not, nor does the enclosure


# -- the proven worst case ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "ur10_ceiling"])
def test_proven_worst_case_is_never_below_brute_force(shipped, name):
    """The certificate's proven bound at the default box: never below the evaluator's largest time over the 5^6 grid
    plus 2000 random bases of the box (on the program's branch: it may choose other wraps, so at most the held
    program's time), nor below the held program's brute force over the 3^6 grid plus 1000 random bases."""
    task, prog, x = shipped[name]
    cert = certify_box(prog, x, DELTA)
    assert cert.proven and cert.feasible
    rng = np.random.default_rng(5)
    grid5 = np.array(list(product(np.linspace(-1.0, 1.0, 5), repeat=6)))
    X = x + np.vstack([grid5, rng.uniform(-1, 1, (2000, 6))]) * DELTA
    ev = Evaluator(task).evaluate_many(X, branch=prog.pose_branches[0])
    assert np.all(np.isfinite(ev.time))
    assert cert.worst_time >= np.max(ev.time)
    grid3 = np.array(list(product((-1.0, 0.0, 1.0), repeat=6)))
    q, solved = _held_reference(prog, x + np.vstack([grid3, rng.uniform(-1, 1, (1000, 6))]) * DELTA)
    assert solved.all()
    t = _paper_times(prog, q)
    assert cert.worst_time >= t.max()
    assert cert.worst_time <= t.max() * (1 + 1e-3)  # and close to it (the report's refinement: 5e-4)


@pytest.mark.parametrize("robot_name", ["s800", "ur5"])
def test_enclosure_is_sound_at_random_programs_and_cells(request, robot_name):
    """Random two-pose programs (each pose on its own configuration's branch: a mixed program) and random cells
    (a random centre off the taught base, half-widths 5 % to 100 % of the default box): wherever the enclosure
    closes, every base of 64 vertices and 300 random points of the cell reaches every pose and the program's joints
    lie inside it. Random configurations are often near a singularity (the manipulability 1e-4 to 1e-1 of the arm's
    usual), where a wide cell does not close: at least 3 of the 8 close on each arm."""
    from robot_placement.kinematics import sample_configurations

    robot = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(21)
    closed = 0
    trials = 8
    for trial in range(trials):
        q = sample_configurations(robot.urdf_lower * 0.8, robot.urdf_upper * 0.8, 2, 100 + trial)
        prog = Program.taught(_task(robot, q), q, "taught", 1.0)
        h = DELTA * rng.uniform(0.05, 1.0)
        x = rng.uniform(-1.0, 1.0, 6) * h * 0.5
        E = joint_enclosure(prog, x[None], h[None], DOFS)
        if not E.closed[0]:
            continue
        closed += 1
        eps = _eps(300, 6, seed=trial)
        qr, solved = _held_reference(prog, x + eps * h)
        assert solved.all()
        lin = E.u_c[0][None] + np.einsum("nak,mk->mna", E.u_g[0], eps)
        assert np.all(np.abs(qr - lin) <= E.u_rem[0][None])
        w = manipulability_of_frames(robot, robot.chain.frames(qr))
        assert np.all(w >= E.w_low[0][None])
    assert closed >= 3
