"""Closed-form UR inverse kinematics (robot_placement.ik.ur) against Pinocchio's FK of the URDF.

Robots: example-robot-data's ur5 and ur10, a ROS-style UR3 URDF (joints about y
and x, reversed axes, an elbow offset, a tilted base, a tool frame off axis 6),
and a UR10e URDF generated with random link frames (unaligned joint axes,
random zero pose and axis directions). The only reference is Pinocchio's FK.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.ik.ur import URParameters, detect_ur, solve_ur

N_RANDOM = 2000
POS_TOL = 1e-9  # [m]
ROT_TOL = 1e-9  # [rad]
# Singularity measures (sines of angles, or a length over the arm size) below which
# the configuration's own u need not be recovered to 1e-9 rad: near a pair of
# solutions meeting, a target error of 1e-14 (rounding of the FK and of the URDF's
# rpy) moves the solution by about 1e-14 / measure (seen: 4e-9 rad at sin(theta3) = 6e-6).
SINGULAR = 1e-4

ROBOTS = ("ur5", "ur10", "ros_ur3", "generated_ur10e")
# Published UR DH parameters [m]: d1, a2, a3, d4, d5, d6.
UR5_DH = (0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823)
UR10_DH = (0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922)
UR3_DH = (0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819)
UR10E_DH = (0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655)
UR_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)

_LIMIT = '<limit lower="-6.2832" upper="6.2832" effort="100" velocity="3"/>'


def _joint(name, parent, child, xyz, rpy, axis, kind="revolute"):
    limit = _LIMIT if kind != "fixed" else ""
    axis_tag = f'<axis xyz="{axis}"/>' if axis else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/>{axis_tag}{limit}</joint>'
    )


def _urdf(joints: list[str], links: list[str]) -> str:
    body = "".join(f'<link name="{n}"/>' for n in links) + "".join(joints)
    return f'<?xml version="1.0"?><robot name="test_arm">{body}</robot>'


def ros_ur3_urdf(**changes: tuple) -> str:
    """UR3 in the style of ROS ur_description (joints about y), with reversed axes and offsets.

    Changes from ur_description: a tilted and shifted base, every axis but the elbow's
    reversed, an elbow origin turned by 0.3 rad (zero pose off the DH zero), wrist 3
    about -x of a frame turned by pi/2, and a tool frame off axis 6. ``changes`` replaces
    the (xyz, rpy, axis, kind) of a joint by name, for the rejection tests.
    """
    hp = repr(np.pi / 2)
    spec = {
        "shoulder_pan": ("0.05 -0.03 0.1519", "0.2 -0.1 0.4", "0 0 -1", "revolute"),
        "shoulder_lift": ("0 0.1198 0", f"0 {hp} 0", "0 -1 0", "revolute"),
        "elbow": ("0 -0.0925 0.24365", "0 0.3 0", "0 1 0", "revolute"),
        "wrist_1": ("0 0 0.21325", f"0 {hp} 0", "0 -1 0", "revolute"),
        "wrist_2": ("0 0.08505 0", "0 0 0", "0 0 -1", "revolute"),
        "wrist_3": ("0 0 0.08535", f"0 0 {hp}", "-1 0 0", "revolute"),
        "tool_joint": ("0.012 0.0819 -0.02", "-1.2 0.3 0.5", None, "fixed"),
    }
    spec.update(changes)
    links = ["base_link", "shoulder", "upper_arm", "forearm", "wrist_1_link", "wrist_2_link", "wrist_3_link", "tool"]
    joints = [_joint(n, links[i], links[i + 1], *s) for i, (n, s) in enumerate(spec.items())]
    return _urdf(joints, links)


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha), shape (4, 4)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
    )


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()


def _fmt(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def generated_urdf(dh_values, seed: int = 7) -> tuple[str, dict]:
    """A UR URDF with random joint frames: unaligned axes, random zero pose and axis signs.

    The arm's DH frames at theta0 (random) are placed with a random base pose whose origin
    is its own foot on axis 1; joint i's URDF frame is a random rotation with its origin at a
    random point of axis i, its axis ``signs_i z_{i-1}``; the tool is a random pose in the flange.

    Returns:
        The URDF text and the parameters detect_ur should find (``theta = offsets + signs u``
        with offsets[0] = offsets[5] = 0 moved into the base and flange frames).
    """
    rng = np.random.default_rng(seed)
    d1, a2, a3, d4, d5, d6 = dh_values
    d, a = (d1, 0, 0, d4, d5, d6), (0, a2, a3, 0, 0, 0)
    theta0 = rng.uniform(-np.pi, np.pi, 6)
    signs = rng.choice([-1.0, 1.0], 6)
    base = np.eye(4)
    base[:3, :3] = _random_rotation(rng)
    o = rng.normal(scale=0.2, size=3)
    base[:3, 3] = o - (o @ base[:3, 2]) * base[:3, 2]
    dh_frames = [base]
    for i in range(6):
        dh_frames.append(dh_frames[-1] @ _dh(theta0[i], d[i], a[i], UR_ALPHA[i]))
    tool = np.eye(4)
    tool[:3, :3], tool[:3, 3] = _random_rotation(rng), rng.normal(scale=0.05, size=3)
    links = ["base"] + [f"link{i}" for i in range(1, 7)] + ["tool"]
    joints, parent = [], np.eye(4)
    for i in range(6):
        J = np.eye(4)
        J[:3, :3] = _random_rotation(rng)
        z = dh_frames[i][:3, 2]
        J[:3, 3] = dh_frames[i][:3, 3] + rng.uniform(-0.1, 0.1) * z
        rel = pin.SE3(np.linalg.solve(parent, J))
        axis = signs[i] * J[:3, :3].T @ z
        joints.append(
            _joint(
                f"j{i + 1}",
                links[i],
                links[i + 1],
                _fmt(rel.translation),
                _fmt(pin.rpy.matrixToRpy(rel.rotation)),
                _fmt(axis),
            )
        )
        parent = J
    rel = pin.SE3(np.linalg.solve(parent, dh_frames[6] @ tool))
    joints.append(
        _joint(
            "tool_joint", "link6", "tool", _fmt(rel.translation), _fmt(pin.rpy.matrixToRpy(rel.rotation)), None, "fixed"
        )
    )
    offsets = np.angle(np.exp(1j * theta0))
    offsets[[0, 5]] = 0.0
    # the flange is put at the foot of the tip origin on axis 6: d6 takes the tool's offset along z6
    tool_z = tool[2, 3]
    expected = {
        "dh": (d1, a2, a3, d4, d5, d6 + tool_z),
        "signs": signs,
        "offsets": offsets,
        "T_base_ur": base @ _dh(theta0[0], 0, 0, 0),
        "T_flange_tip": _dh(theta0[5], -tool_z, 0, 0) @ tool,
    }
    return _urdf(joints, links), expected


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    """name -> (Robot, URParameters, expected parameters or None)."""
    out = {}
    for name in ("ur5", "ur10"):
        robot = rp.load_robot(name)
        out[name] = (robot, detect_ur(robot.model, robot.tip_id), None)
    folder = tmp_path_factory.mktemp("urdf")
    (folder / "ros_ur3.urdf").write_text(ros_ur3_urdf())
    text, expected = generated_urdf(UR10E_DH)
    (folder / "generated_ur10e.urdf").write_text(text)
    for name, exp in (("ros_ur3", None), ("generated_ur10e", expected)):
        robot = rp.load_robot(folder / f"{name}.urdf", tip="tool")
        out[name] = (robot, detect_ur(robot.model, robot.tip_id), exp)
    return out


def _targets(robot, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    poses = [robot.tip_pose(u) for u in U]
    return np.array([M.rotation for M in poses]), np.array([M.translation for M in poses])


def _angle_error(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Largest joint difference modulo 2 pi [rad] over the last axis."""
    return np.abs(np.angle(np.exp(1j * (u - v)))).max(axis=-1)


def _arm_size(robot) -> float:
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, np.zeros(6))
    pts = [data.oMi[j].translation for j in range(1, 7)] + [robot.tip_pose(np.zeros(6)).translation]
    return float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross is slow on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def fk_and_measures(robot, u: np.ndarray, size: float) -> tuple[pin.SE3, tuple[float, float, float]]:
    """Tip pose of u and its (wrist, shoulder, elbow) singularity measures, from Pinocchio's joint frames.

    wrist: sine of the angle between axes 6 and 2 (sin theta5); shoulder: distance of the
    point where axes 5 and 6 meet from the plane of axes 1 and 2, over the arm size (the
    two theta1 solutions meet there); elbow: sine of the angle between links 2-3 and 3-4
    across the parallel axes (sin theta3, stretched or folded arm).
    """
    M = robot.tip_pose(u)  # also leaves the joint frames of u in robot.data
    oMi = robot.data.oMi
    w = [oMi[j].rotation @ robot.axes[j - 1] for j in range(1, 7)]
    o = [oMi[j].translation for j in range(1, 7)]
    wrist = float(np.linalg.norm(_cross(w[5], w[1])))
    # point of axis 6 nearest axis 5 (they meet)
    dd, c = o[5] - o[4], w[4] @ w[5]
    p5 = o[5] + (c * (dd @ w[4]) - dd @ w[5]) / (1.0 - c * c) * w[5]
    shoulder = abs(float((p5 - o[0]) @ _cross(w[0], w[1]))) / size
    v1, v2 = o[2] - o[1], o[3] - o[2]
    v1, v2 = v1 - (v1 @ w[1]) * w[1], v2 - (v2 @ w[1]) * w[1]
    elbow = abs(float(_cross(v1, v2) @ w[1])) / (np.linalg.norm(v1) * np.linalg.norm(v2))
    return M, (wrist, shoulder, elbow)


# -- detection ---------------------------------------------------------------------


@pytest.mark.parametrize("name, published", [("ur5", UR5_DH), ("ur10", UR10_DH)])
def test_detect_example_robot_data(robots, name, published):
    """The ur_description arms: UR's published DH table, the ROS 'base' frame, tool0 = flange."""
    _, params, _ = robots[name]
    found = (params.d1, params.a2, params.a3, params.d4, params.d5, params.d6)
    np.testing.assert_allclose(found, published, atol=1e-12)
    np.testing.assert_allclose(params.offsets, 0.0, atol=1e-10)
    np.testing.assert_array_equal(params.signs, np.ones(6))
    # ur_description's base_link is UR's base frame turned by pi about z
    np.testing.assert_allclose(params.T_base_ur, np.diag([-1.0, -1.0, 1.0, 1.0]), atol=1e-10)
    np.testing.assert_allclose(params.T_flange_tip, np.eye(4), atol=1e-10)


def test_detect_ros_style(robots):
    """Lengths along the parallel axes are recovered; reversed axes give signs of -1."""
    _, params, _ = robots["ros_ur3"]
    assert isinstance(params, URParameters)
    np.testing.assert_allclose((params.a2, params.a3, params.d4, params.d5), np.take(UR3_DH, [1, 2, 3, 4]), atol=1e-12)
    np.testing.assert_array_equal(params.signs, [-1.0, -1.0, 1.0, -1.0, -1.0, -1.0])
    assert abs(abs(params.offsets[2]) - 0.3) < 1e-12  # the elbow origin turned by 0.3 rad


def test_detect_generated(robots):
    """Every parameter of the randomly framed UR10e, as constructed."""
    _, params, exp = robots["generated_ur10e"]
    found = (params.d1, params.a2, params.a3, params.d4, params.d5, params.d6)
    np.testing.assert_allclose(found, exp["dh"], atol=1e-12)
    np.testing.assert_array_equal(params.signs, exp["signs"])
    np.testing.assert_allclose(_angle_error(params.offsets, exp["offsets"]), 0.0, atol=1e-12)
    np.testing.assert_allclose(params.T_base_ur, exp["T_base_ur"], atol=1e-12)
    np.testing.assert_allclose(params.T_flange_tip, exp["T_flange_tip"], atol=1e-12)


def _model(text: str) -> tuple[pin.Model, int]:
    model = pin.buildModelFromXML(text)
    return model, model.getFrameId("tool")


@pytest.mark.parametrize(
    "changes, reason",
    [
        ({"shoulder_lift": ("0.03 0.1198 0", f"0 {np.pi / 2!r} 0", "0 -1 0", "revolute")}, "axes 1 and 2 do not meet"),
        ({"elbow": ("0 -0.0925 0.24365", "1e-6 0.3 0", "0 1 0", "revolute")}, "axes 2, 3 and 4 are not parallel"),
        ({"wrist_2": ("0 0.08505 0", "0 0 0", "0 0.01 1", "revolute")}, "axis 5 is not perpendicular to axis 4"),
        ({"wrist_3": ("0.001 0 0.08535", f"0 0 {np.pi / 2!r}", "-1 0 0", "revolute")}, "axes 5 and 6 do not meet"),
        ({"wrist_3": ("0 0 0.08535", f"0 0 {np.pi / 2!r}", "0 0 1", "revolute")}, "axis 6 is not perpendicular"),
        ({"wrist_3": ("0 0 0.08535", "0 0 0", "0 1 0", "prismatic")}, "not a revolute joint"),
        ({"elbow": ("0 -0.0925 0", "0 0.3 0", "0 1 0", "revolute")}, "axes 2 and 3 coincide"),
    ],
)
def test_detect_rejects_near_misses(changes, reason):
    """Each structural condition, broken alone, is named in a one-line ValueError."""
    model, tip = _model(ros_ur3_urdf(**changes))
    with pytest.raises(ValueError, match=reason) as err:
        detect_ur(model, tip)
    assert "\n" not in str(err.value)


def test_detect_rejects_other_arms(s800, planar2):
    """An OPW arm (spherical wrist), a 2-joint and a 7-joint model, a tip before joint 6."""
    with pytest.raises(ValueError, match="axes 2, 3 and 4 are not parallel"):
        detect_ur(s800.model, s800.tip_id)
    with pytest.raises(ValueError, match="2 joints"):
        detect_ur(planar2.model, planar2.tip_id)
    model = pin.Model()
    parent = 0
    for j in range(7):
        parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])), f"j{j}")
    model.addFrame(pin.Frame("tip", parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match="7 joints"):
        detect_ur(model, model.getFrameId("tip"))
    model, _ = _model(ros_ur3_urdf())
    with pytest.raises(ValueError, match="after joint 6"):
        detect_ur(model, model.getFrameId("wrist_2_link"))


# -- solutions -----------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_random_targets(robots, name):
    """FK of random u: every valid solution reaches the target, u is among them, they are distinct."""
    robot, params, _ = robots[name]
    size = _arm_size(robot)
    rng = np.random.default_rng(11)
    U = rng.uniform(-np.pi, np.pi, (N_RANDOM, 6))
    R, p = _targets(robot, U)
    u, valid = solve_ur(params, R, p)
    assert u.shape == (N_RANDOM, 8, 6) and valid.shape == (N_RANDOM, 8) and valid.dtype == bool
    assert np.all(u[valid] > -np.pi) and np.all(u[valid] <= np.pi)
    max_dp = max_dr = max_own = 0.0
    skipped = {"wrist": 0, "shoulder": 0, "elbow": 0}
    for i in range(N_RANDOM):
        near = False
        for k in np.flatnonzero(valid[i]):
            M, measures = fk_and_measures(robot, u[i, k], size)
            max_dp = max(max_dp, float(np.linalg.norm(M.translation - p[i])))
            max_dr = max(max_dr, float(np.linalg.norm(pin.log3(M.rotation.T @ R[i]))))
            near = near or min(measures) < SINGULAR
        own = fk_and_measures(robot, U[i], size)[1]
        if min(own) < SINGULAR:
            skipped[("wrist", "shoulder", "elbow")[int(np.argmin(own))]] += 1
            continue
        err = _angle_error(u[i][valid[i]], U[i])
        assert err.min() <= 1e-9, f"target {i}: own u not among the solutions ({err.min():.2e} rad)"
        max_own = max(max_own, float(err.min()))
        if not near:
            sols = u[i][valid[i]]
            gaps = _angle_error(sols[:, None], sols[None])[np.triu_indices(len(sols), 1)]
            assert gaps.size == 0 or gaps.min() > 1e-6, f"target {i}: two solutions coincide"
    print(f"\n{name}: max FK error {max_dp:.1e} m, {max_dr:.1e} rad; own u to {max_own:.1e} rad; skipped {skipped}")
    assert max_dp <= POS_TOL and max_dr <= ROT_TOL


def _theta_to_u(params: URParameters, theta: np.ndarray) -> np.ndarray:
    return (theta - params.offsets) * params.signs


@pytest.mark.parametrize("name", ROBOTS)
def test_singular_targets(robots, name):
    """Wrist-singular (theta5 = 0, pi), stretched and folded elbow, shoulder-boundary configurations."""
    robot, params, _ = robots[name]
    rng = np.random.default_rng(5)
    theta = rng.uniform(-np.pi, np.pi, (5, 60, 6))
    theta[0, :, 4] = 0.0
    theta[1, :, 4] = np.pi
    theta[2, :, 2] = 0.0
    theta[3, :, 2] = np.pi
    # shoulder boundary: the wrist point in the plane of axes 1 and 2, a2 c2 + a3 c23 + d5 s234 = 0
    theta[4, :, 1] = np.pi / 2
    theta[4, :, 2] = rng.uniform(-0.1, 0.1, 60)
    reach = params.a2 * np.cos(theta[4, :, 1]) + params.a3 * np.cos(theta[4, :, 1] + theta[4, :, 2])
    theta[4, :, 3] = np.arcsin(-reach / params.d5) - theta[4, :, 1] - theta[4, :, 2]
    U = _theta_to_u(params, theta.reshape(-1, 6))
    R, p = _targets(robot, U)
    u, valid = solve_ur(params, R, p)
    assert valid.any(axis=1).all(), "a reachable singular target has no solution"
    for i in range(len(U)):
        for k in np.flatnonzero(valid[i]):
            M = robot.tip_pose(u[i, k])
            assert np.linalg.norm(M.translation - p[i]) <= POS_TOL
            assert np.linalg.norm(pin.log3(M.rotation.T @ R[i])) <= ROT_TOL


@pytest.mark.parametrize("name", ROBOTS)
def test_far_targets(robots, name):
    """Targets beyond the reach have no solution."""
    robot, params, _ = robots[name]
    rng = np.random.default_rng(3)
    R, p = _targets(robot, rng.uniform(-np.pi, np.pi, (200, 6)))
    direction = rng.normal(size=(200, 3))
    far = 3.0 * _arm_size(robot) * direction / np.linalg.norm(direction, axis=1, keepdims=True)
    _, valid = solve_ur(params, R, far)
    assert not valid.any()


def test_vectorized(robots):
    """10^4 targets in one call; an empty batch."""
    robot, params, _ = robots["ur5"]
    rng = np.random.default_rng(17)
    U = rng.uniform(-np.pi, np.pi, (10_000, 6))
    R, p = _targets(robot, U)
    start = time.perf_counter()
    u, valid = solve_ur(params, R, p)
    elapsed = time.perf_counter() - start
    print(f"\nsolve_ur: 10^4 targets in {elapsed * 1e3:.1f} ms")
    assert u.shape == (10_000, 8, 6) and valid.shape == (10_000, 8)
    own = np.where(valid, _angle_error(u, U[:, None]), np.inf).min(axis=1)
    assert np.mean(own <= 1e-9) > 0.999
    assert elapsed < 1.0
    u0, valid0 = solve_ur(params, np.zeros((0, 3, 3)), np.zeros((0, 3)))
    assert u0.shape == (0, 8, 6) and valid0.shape == (0, 8)
