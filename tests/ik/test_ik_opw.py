"""OPW closed-form IK: detection from URDFs of any frame convention, FK round trips, reach, rejections.

References are independent of the solver: Pinocchio FK and Jacobians of the URDF, the URDF numbers
themselves, and the published OPW parameters of the ABB IRB2400 and KUKA KR6 R700 sixx.
"""

import time

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.ik.opw import OPWParameters, detect_opw, solve_opw

from ..chain_urdf import IRB2400_JOINTS, IRB2400_TOOL, chain_urdf

PI = np.pi
HALF = PI / 2

# ROS-Industrial style arms: (joint origin xyz, origin rpy, axis) for joints 1..6, then the tool origin.
IRB2400 = (IRB2400_JOINTS, IRB2400_TOOL)
KR6_R700 = (
    [
        ((0, 0, 0.4), (0, 0, 0), (0, 0, -1)),
        ((0.025, 0, 0), (0, 0, 0), (0, 1, 0)),
        ((0.315, 0, 0), (0, 0, 0), (0, 1, 0)),
        ((0, 0, 0.035), (0, 0, 0), (-1, 0, 0)),
        ((0.365, 0, 0), (0, 0, 0), (0, 1, 0)),
        ((0.08, 0, 0), (0, 0, 0), (-1, 0, 0)),
    ],
    ((0, 0, 0), (0, HALF, 0)),
)
# IRB2400 geometry with an arm plane offset b = 0.08 (joint 2 moved along its axis), a tilted and shifted
# mounting with axis 1 reversed, reversed axes 2 and 5, and a tool with an offset and a rotation.
IRB2400_B = (
    [
        ((0.2, -0.1, 0.3), (0.1, 0.2, -0.3), (0, 0, -1)),
        ((0.1, 0.08, 0.615), (0, 0, 0), (0, -1, 0)),
        ((0, 0, 0.705), (0, 0, 0), (0, 1, 0)),
        ((0, 0, 0.135), (0, 0, 0), (1, 0, 0)),
        ((0.755, 0, 0), (0, 0, 0), (0, -1, 0)),
        ((0.085, 0, 0), (0, 0, 0), (1, 0, 0)),
    ],
    ((0.03, -0.05, 0.12), (0.4, -0.3, 1.2)),
)
# Staubli TX40-like: a1 = a2 = 0, b = 0.035, c2 = c3 (the folded arm reaches the shoulder), arm up at u = 0.
TX40 = (
    [
        ((0, 0, 0.32), (0, 0, 0), (0, 0, 1)),
        ((0, 0.035, 0), (0, 0, 0), (0, 1, 0)),
        ((0, 0, 0.225), (0, 0, 0), (0, 1, 0)),
        ((0, 0, 0), (0, 0, 0), (0, 0, 1)),
        ((0, 0, 0.225), (0, 0, 0), (0, 1, 0)),
        ((0, 0, 0.065), (0, 0, 0), (0, 0, 1)),
    ],
    ((0, 0, 0), (0, 0, 0)),
)


def urdf_text(joints, tool, types=None) -> str:
    """A URDF string of the chain (links without visuals), joint limits +-3.14159 rad."""
    return chain_urdf(joints, tool, types=types, limit=3.14159)


def load_urdf(path, joints, tool, types=None, tip="tool0"):
    path.write_text(urdf_text(joints, tool, types))
    model = pin.buildModelFromUrdf(str(path))
    return model, model.getFrameId(tip)


def scrambled(model, tip_id, rng):
    """The same arm (same geometry at q = 0, same tip) with random link frames, random axis directions
    (some reversed, none along x, y or z) and joint origins moved along their axes."""
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    tip = pin.updateFramePlacement(model, data, tip_id)
    joints, prev = [], pin.SE3.Identity()
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname().removeprefix("JointModel")
        axis = np.eye(3)["XYZ".index(kind[-1])] if kind in ("RX", "RY", "RZ") else model.joints[j].extract().axis
        a = data.oMi[j].rotation @ axis  # world axis
        W = pin.SE3(pin.exp3(rng.normal(size=3)), data.oMi[j].translation + rng.uniform(-0.3, 0.3) * a)
        X = prev.inverse() * W
        joints.append((X.translation, pin.rpy.matrixToRpy(X.rotation), rng.choice([-1.0, 1.0]) * W.rotation.T @ a))
        prev = W
    X = prev.inverse() * tip
    return joints, (X.translation, pin.rpy.matrixToRpy(X.rotation))


ARMS = ["s800", "irb2400", "kr6_r700", "irb2400_b", "tx40", "scrambled"]


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    d = tmp_path_factory.mktemp("opw_urdf")
    s800 = rp.load_robot("s800")
    out = {"s800": (s800.model, s800.tip_id)}
    urdf_arms = {"irb2400": IRB2400, "kr6_r700": KR6_R700, "irb2400_b": IRB2400_B, "tx40": TX40}
    for name, (joints, tool) in urdf_arms.items():
        out[name] = load_urdf(d / f"{name}.urdf", joints, tool)
    out["scrambled"] = load_urdf(d / "scrambled.urdf", *scrambled(*out["irb2400_b"], np.random.default_rng(7)))
    return out


def fk(model, qs, tip_id):
    """Tip rotations (N, 3, 3) and positions (N, 3) by Pinocchio FK."""
    data = model.createData()
    R, p = np.empty((len(qs), 3, 3)), np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        pin.forwardKinematics(model, data, q)
        M = pin.updateFramePlacement(model, data, tip_id)
        R[i], p[i] = M.rotation, M.translation
    return R, p


def rotation_angle(Ra, Rb):
    """Angle [rad] of Ra^T Rb, accurate for small angles (from the skew part)."""
    D = np.swapaxes(Ra, -1, -2) @ Rb
    w = np.stack([D[..., 2, 1] - D[..., 1, 2], D[..., 0, 2] - D[..., 2, 0], D[..., 1, 0] - D[..., 0, 1]], -1)
    return np.arctan2(0.5 * np.linalg.norm(w, axis=-1), 0.5 * (np.trace(D, axis1=-2, axis2=-1) - 1.0))


def angle_diff(a, b):
    return np.abs(np.angle(np.exp(1j * (a - b))))


def reach(model):
    """Length of the polyline through the joint origins at q = 0 [m]."""
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    pts = np.array([data.oMi[j].translation for j in range(1, model.njoints)])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def min_singular_value(model, qs, tip_id, length):
    """Smallest singular value of the tip Jacobian, linear rows divided by the arm length (dimensionless)."""
    data = model.createData()
    J = np.empty((len(qs), 6, 6))
    for i, q in enumerate(qs):
        J[i] = pin.computeFrameJacobian(model, data, q, tip_id, pin.LOCAL)
    J[:, :3] /= length
    return np.linalg.svd(J, compute_uv=False)[:, -1]


# -- detected parameters against the URDF numbers and the published ones ----------------------------------


@pytest.mark.parametrize(
    "name, expected, signs, offsets",
    [
        # ABB IRB2400 and KUKA KR6 R700 sixx: the published OPW parameters, offsets and sign corrections
        ("irb2400", (0.1, -0.135, 0.0, 0.615, 0.705, 0.755, 0.085), [1, 1, 1, 1, 1, 1], [0, 0, -HALF, 0, 0, 0]),
        ("kr6_r700", (0.025, -0.035, 0.0, 0.4, 0.315, 0.365, 0.08), [-1, 1, 1, -1, 1, -1], [0, -HALF, 0, 0, 0, 0]),
        # from the URDF: J2 at x = 0.25, upper arm 0.72 up, forearm 0.27 above axis 3 and 0.9 long, tool 0.2
        ("s800", (0.25, -0.27, 0.0, 0.0, 0.72, 0.9, 0.2), [1, 1, -1, -1, 1, -1], [0, 0, HALF, 0, 0, 0]),
        ("tx40", (0.0, 0.0, 0.035, 0.32, 0.225, 0.225, 0.065), [1, 1, 1, 1, 1, 1], [0, 0, 0, 0, 0, 0]),
    ],
)
def test_detected_parameters(arms, name, expected, signs, offsets):
    params = detect_opw(*arms[name])
    got = (params.a1, params.a2, params.b, params.c1, params.c2, params.c3, params.c4)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_array_equal(params.signs, signs)
    np.testing.assert_allclose(angle_diff(params.offsets, np.array(offsets)), 0, atol=1e-12)
    if name != "s800":  # ROS-I URDFs: base on axis 1, tool0 is the OPW flange
        np.testing.assert_allclose(params.T_base_opw, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(params.T_flange_tip, np.eye(4), atol=1e-12)


def test_frame_conventions_do_not_matter(arms):
    """Random link frames and axis directions give the same geometry; only signs and offsets change."""
    p0, p1 = detect_opw(*arms["irb2400_b"]), detect_opw(*arms["scrambled"])
    lengths = [(p.a1, p.a2, p.b, p.c1, p.c2, p.c3, p.c4) for p in (p0, p1)]
    np.testing.assert_allclose(lengths[1], lengths[0], atol=1e-12)
    np.testing.assert_allclose(p0.b, 0.08, atol=1e-12)
    np.testing.assert_allclose(p1.T_base_opw, p0.T_base_opw, atol=1e-12)


# -- round trips: random configurations -> Pinocchio FK -> solve_opw ---------------------------------------


@pytest.mark.parametrize("name", ARMS)
def test_round_trip(arms, name):
    model, tip_id = arms[name]
    params = detect_opw(model, tip_id)
    rng = np.random.default_rng(ARMS.index(name))
    n = 2000
    U = rng.uniform(-PI, PI, (n, 6))
    R, p = fk(model, U, tip_id)
    u, valid = solve_opw(params, R, p)
    assert u.shape == (n, 8, 6) and valid.shape == (n, 8) and valid.dtype == bool

    # (1) every valid solution reaches the target (Pinocchio FK), and lies in (-pi, pi]
    rows, cols = np.nonzero(valid)
    Rs, ps = fk(model, u[rows, cols], tip_id)
    assert np.max(np.linalg.norm(ps - p[rows], axis=1)) <= 1e-9
    assert np.max(rotation_angle(Rs, R[rows])) <= 1e-9
    assert np.all((u[valid] > -PI) & (u[valid] <= PI))
    assert np.all(np.isnan(u[~valid]))

    # (2) u itself is among the solutions, away from singularities (smallest singular value of J < 1e-6)
    regular = min_singular_value(model, U, tip_id, reach(model)) >= 1e-6
    assert regular.sum() >= n - 10, f"{n - regular.sum()} singular configurations"
    dist = np.where(valid, angle_diff(u, U[:, None, :]).max(axis=2), np.inf)  # (n, 8)
    assert np.max(dist.min(axis=1)[regular]) <= 1e-9

    # (3) the valid solutions are distinct
    d = angle_diff(u[:, :, None, :], u[:, None, :, :]).max(axis=3)  # (n, 8, 8)
    both = valid[:, :, None] & valid[:, None, :] & ~np.eye(8, dtype=bool)
    assert np.min(np.where(both, d, np.inf)[regular]) > 1e-6


def test_singular_configurations_reach_the_target(arms):
    """At the wrist, elbow and shoulder singularities the solutions still reproduce the pose (IRB2400, whose
    OPW angles are the URDF ones but th3 = u3 + pi/2)."""
    model, tip_id = arms["irb2400"]
    params = detect_opw(model, tip_id)
    a1, a2, c2, c3 = 0.1, -0.135, 0.705, 0.755
    k, psi3 = np.hypot(a2, c3), np.arctan2(a2, c3)
    rng = np.random.default_rng(11)
    U = rng.uniform(-PI, PI, (600, 6))
    U[:200, 4] = rng.choice([0.0, PI], 200)  # sin(th5) = 0
    U[200:400, 2] = rng.choice([0.0, PI], 200) - psi3 - HALF  # beta = th3 + psi3 in {0, pi}
    beta = rng.uniform(-2.0, 2.0, 200)  # wrist centre on axis 1: c2 sin th2 + k sin(th2 + beta) = -a1
    U[400:, 2] = beta - psi3 - HALF
    A, B = c2 + k * np.cos(beta), k * np.sin(beta)
    U[400:, 1] = np.arcsin(-a1 / np.hypot(A, B)) - np.arctan2(B, A)
    R, p = fk(model, U, tip_id)
    u, valid = solve_opw(params, R, p)
    assert valid.any(axis=1).all()
    rows, cols = np.nonzero(valid)
    Rs, ps = fk(model, u[rows, cols], tip_id)
    assert np.max(np.linalg.norm(ps - p[rows], axis=1)) <= 1e-9
    assert np.max(rotation_angle(Rs, R[rows])) <= 1e-9


# -- reach ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ARMS)
def test_far_targets_have_no_solution(arms, name):
    model, tip_id = arms[name]
    rng = np.random.default_rng(5)
    d = rng.normal(size=(100, 3))
    p = 3.0 * reach(model) * d / np.linalg.norm(d, axis=1, keepdims=True)
    R = np.array([pin.exp3(w) for w in rng.normal(size=(100, 3))])
    u, valid = solve_opw(detect_opw(model, tip_id), R, p)
    assert not valid.any() and np.isnan(u).all()


def test_wrist_centre_inside_the_b_cylinder_has_no_solution(arms):
    """TX40-like arm: the wrist centre never comes closer than b = 0.035 m to axis 1 (the base z axis)."""
    model, tip_id = arms["tx40"]
    z = np.linspace(0.2, 0.7, 11)
    p = np.stack([np.full_like(z, 0.01), np.zeros_like(z), z + 0.065], axis=1)  # tool0 0.065 m above the centre
    _, valid = solve_opw(detect_opw(model, tip_id), np.broadcast_to(np.eye(3), (len(z), 3, 3)), p)
    assert not valid.any()


def test_vectorized_batch(arms):
    """10^4 targets in one call: fast (no loop over targets) and the same as solving them one by one."""
    model, tip_id = arms["irb2400_b"]
    params = detect_opw(model, tip_id)
    U = np.random.default_rng(2).uniform(-PI, PI, (10_000, 6))
    R, p = fk(model, U, tip_id)
    solve_opw(params, R[:10], p[:10])  # warm-up
    t0 = time.perf_counter()
    u, valid = solve_opw(params, R, p)
    elapsed = time.perf_counter() - t0
    assert u.shape == (10_000, 8, 6) and valid.shape == (10_000, 8)
    assert elapsed < 0.5, f"{elapsed:.3f} s for 10^4 targets"
    for i in (0, 4321, 9999):
        ui, vi = solve_opw(params, R[i : i + 1], p[i : i + 1])
        np.testing.assert_array_equal(vi[0], valid[i])
        np.testing.assert_allclose(ui[0][vi[0]], u[i][valid[i]], atol=1e-12)


def test_bad_shapes():
    params = OPWParameters(0.1, 0.0, 0.0, 0.5, 0.5, 0.5, 0.1, np.zeros(6), np.ones(6), np.eye(4), np.eye(4))
    with pytest.raises(ValueError, match="shape"):
        solve_opw(params, np.eye(3), np.zeros(3))


# -- arms outside the family ----------------------------------------------------------------------------------


def test_ur5_is_rejected():
    robot = rp.load_robot("ur5")
    with pytest.raises(ValueError, match="joints 3 and 4 are not perpendicular.*UR-type"):
        detect_opw(robot.model, robot.tip_id)


def _modified(joint, xyz=None, rpy=None):
    joints = list(IRB2400[0])
    old = joints[joint - 1]
    joints[joint - 1] = (xyz or old[0], rpy or old[1], old[2])
    return joints


@pytest.mark.parametrize(
    "joints, match",
    [
        (_modified(5, xyz=(0.755, 0, 0.01)), "axes of joints 4 and 5 do not intersect"),  # 10 mm skew wrist
        (_modified(6, xyz=(0.085, 0, 0.01)), "axis of joint 6 misses"),
        (_modified(2, rpy=(0.2, 0, 0)), "joints 1 and 2 are not perpendicular"),
        (_modified(3, rpy=(0, 0, 0.1)), "joints 2 and 3 are not parallel"),
        (_modified(5, rpy=(0, 0, 0.3)), "joints 4 and 5 are not perpendicular"),
    ],
)
def test_non_opw_geometry_is_rejected(tmp_path, joints, match):
    model, tip_id = load_urdf(tmp_path / "arm.urdf", joints, IRB2400[1])
    with pytest.raises(ValueError, match=match):
        detect_opw(model, tip_id)


@pytest.mark.parametrize("n", [2, 7])
def test_wrong_number_of_joints_is_rejected(tmp_path, n):
    joints = [((0, 0, 0.3), (0, 0, 0), (0, 1, 0))] * n
    model, tip_id = load_urdf(tmp_path / "arm.urdf", joints, ((0, 0, 0.1), (0, 0, 0)))
    with pytest.raises(ValueError, match="exactly 6 revolute joints"):
        detect_opw(model, tip_id)


def test_prismatic_joint_and_early_tip_are_rejected(tmp_path):
    types = ["revolute", "revolute", "prismatic", "revolute", "revolute", "revolute"]
    model, tip_id = load_urdf(tmp_path / "p.urdf", *IRB2400, types=types)
    with pytest.raises(ValueError, match="joint 3 .* is not a revolute joint"):
        detect_opw(model, tip_id)
    model, tip_id = load_urdf(tmp_path / "t.urdf", *IRB2400, tip="link_5")
    with pytest.raises(ValueError, match="moves with joint 5"):
        detect_opw(model, tip_id)
