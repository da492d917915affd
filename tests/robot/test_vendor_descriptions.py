"""The vendors' own descriptions (tests/data/vendor/, xacro-expanded, mesh-free; scripts/vendor_models.py).

Universal Robots (ros-industrial/universal_robot ur_description: UR3/5/10, UR3e/5e/10e/16e, which
write pi/2 as 1.570796327 and carry 2e-11 m offsets), FANUC, KUKA and Motoman arms from their
ROS-Industrial support packages. The references are independent of the closed forms: Pinocchio's
FK of a model built here from the same file, joint values matched by name, and a brute-force
sampling of configurations; tolerances are relative to the arm's reach (its joint origins and tip,
end to end, at the zero pose).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robot_placement as rp
from robot_placement.ik import ClosedFormSolver, IKSolutions, same_configuration, verify
from robot_placement.ik.ur import detect_ur, solve_ur
from robot_placement.kinematics import joint_axis

VENDOR = Path(__file__).resolve().parents[1] / "data" / "vendor"

# file stem -> (IK family the toolkit must choose, number of joints, source package)
ARMS = {
    "ur3": ("ur", 6, "ur_description"),
    "ur5": ("ur", 6, "ur_description"),
    "ur10": ("ur", 6, "ur_description"),
    "ur3e": ("ur", 6, "ur_description"),
    "ur5e": ("ur", 6, "ur_description"),
    "ur10e": ("ur", 6, "ur_description"),
    "ur16e": ("ur", 6, "ur_description"),
    "fanuc_m10ia": ("opw", 6, "fanuc_m10ia_support"),
    "fanuc_m20ia": ("opw", 6, "fanuc_m20ia_support"),
    "fanuc_lrmate200id": ("opw", 6, "fanuc_lrmate200id_support"),
    "kuka_kr6r900sixx": ("opw", 6, "kuka_kr6_support"),
    "kuka_kr10r1100sixx": ("opw", 6, "kuka_kr10_support"),
    "kuka_kr16_2": ("opw", 6, "kuka_kr16_support"),
    "motoman_gp7": ("opw", 6, "motoman_gp7_support"),
    "motoman_mh5": ("opw", 6, "motoman_mh5_support"),
    "kuka_lbr_iiwa_14_r820": ("srs", 7, "kuka_lbr_iiwa_support"),
    "motoman_sia20d": ("srs", 7, "motoman_sia20d_support"),
}
SIX_AXIS = [name for name, (_, nv, _) in ARMS.items() if nv == 6]
UR_ARMS = [name for name, (family, _, _) in ARMS.items() if family == "ur"]
N_ROUND_TRIP = 400
FK_TOL = 1e-9  # relative to the reach (position) and in rad (rotation)


def load(name: str, **kwargs) -> rp.Robot:
    """A vendor copy loaded as a user loads a URDF; it has no meshes, so no warning at all."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return rp.load_robot(VENDOR / f"{name}.urdf", **kwargs)


class Reference:
    """Pinocchio's FK of the whole URDF, built here, with the robot's joint values mapped by joint name."""

    def __init__(self, robot):
        self.model = pin.buildModelFromUrdf(str(robot.urdf_path))
        self.data = self.model.createData()
        self.tip = self.model.getFrameId(robot.tip)
        names = list(robot.model.names)[1:]
        self.index = [self.model.idx_qs[self.model.getJointId(n)] for n in names]
        assert len(set(self.index)) == robot.nv == self.model.nq  # every joint of the file is on the chain
        pin.forwardKinematics(self.model, self.data, np.zeros(self.model.nq))
        pts = [self.data.oMi[j].translation.copy() for j in range(1, self.model.njoints)]
        pts.append(pin.updateFramePlacement(self.model, self.data, self.tip).translation.copy())
        self.reach = float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)))

    def pose(self, u: np.ndarray) -> pin.SE3:
        q = np.zeros(self.model.nq)
        q[self.index] = u
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.tip).copy()

    def sigma_min(self, u: np.ndarray) -> float:
        """Smallest singular value of the tip Jacobian (position rows over the reach), dimensionless."""
        q = np.zeros(self.model.nq)
        q[self.index] = u
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tip, pin.LOCAL_WORLD_ALIGNED).copy()
        J[:3] /= self.reach
        return float(np.linalg.svd(J, compute_uv=False)[-1])


def in_limits(robot, n: int, seed: int) -> np.ndarray:
    """n random configurations inside the URDF limits (within (-pi, pi] for wide joints)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi), (n, robot.nv))


def wrapped(d: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * d))


# -- the files ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ARMS)
def test_copy_loads_and_names_its_source(name):
    """Each copy loads without a warning, has the joints of its arm, and names its source and license."""
    family, nv, package = ARMS[name]
    text = (VENDOR / f"{name}.urdf").read_text()
    head = text[: text.index("-->")]
    assert "https://github.com/ros-industrial/" in head and f"package {package}," in head
    assert "License:" in head and "commit " in head and "xacro" in head
    body = text[len(head) :]
    assert "<mesh" not in body and "<visual" not in body
    robot = load(name)
    assert robot.nv == nv and np.all(robot.revolute)
    assert robot.tip == ("link_t" if name == "motoman_mh5" else "tool0")  # the MH5's URDF has no tool0
    assert robot.ik_name == family, robot.ik_note


def test_copies_are_small():
    assert sum(p.stat().st_size for p in VENDOR.glob("*.urdf")) < 100_000


def test_ur_descriptions_are_not_exact_ur_arms():
    """What the issue is about: ur_description's pi/2 is 1.570796327 and its wrist has 2e-11 m offsets."""
    for name in ("ur5e", "ur10e", "ur16e", "ur3e"):
        text = (VENDOR / f"{name}.urdf").read_text()
        assert 'rpy="1.570796327 0 0"' in text and "e-11" in text
    text = (VENDOR / "ur10.urdf").read_text()
    assert 'rpy="1.570796327 0 0"' in text


# -- round trips ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SIX_AXIS)
def test_round_trip_through_the_closed_form(name):
    """Random in-limit u -> Pinocchio FK -> IK: u is among the solutions, every solution reproduces the pose.

    u is found to 1e-7 + 1e-9 / sigma_min rad, sigma_min the smallest singular value of the
    reach-scaled Jacobian at u (Pinocchio's): near a singularity a correct solution can slide along
    the near-null direction by what the 1e-9 pose tolerance allows; elsewhere it is 1e-7 rad.
    """
    robot = load(name)
    ref = Reference(robot)
    U = in_limits(robot, N_ROUND_TRIP, seed=21)
    poses = [ref.pose(u) for u in U]
    R = np.array([M.rotation for M in poses])
    p = np.array([M.translation for M in poses])
    sols = robot.ik.solve_many(R, p)
    assert sols.valid.any(axis=1).all(), "a reachable target got no solution"
    worst_dp = worst_dr = worst_own = 0.0
    for i, M in enumerate(poses):
        for u in sols.u[i][sols.valid[i]]:
            F = ref.pose(u)
            worst_dp = max(worst_dp, float(np.linalg.norm(F.translation - M.translation)) / ref.reach)
            worst_dr = max(worst_dr, float(np.linalg.norm(pin.log3(F.rotation.T @ M.rotation))))
        own = np.abs(wrapped(sols.u[i][sols.valid[i]] - U[i])).max(axis=1).min()
        sigma = ref.sigma_min(U[i])
        assert own <= 1e-7 + FK_TOL / sigma, (i, own, sigma)
        worst_own = max(worst_own, float(own))
    print(f"\n{name}: FK error {worst_dp:.1e} of the reach, {worst_dr:.1e} rad; own u to {worst_own:.1e} rad")
    assert worst_dp <= FK_TOL and worst_dr <= FK_TOL


@pytest.mark.parametrize("name", ["kuka_lbr_iiwa_14_r820", "motoman_sia20d"])
def test_seven_axis_arms_load_and_solve_with_the_srs_closed_form(name):
    """The 7-axis arms get the SRS closed form (arm angle as parameter); it reaches FK targets of random
    configurations (tests/ik/test_ik_srs.py: each configuration found again at its own arm angle)."""
    robot = load(name)
    assert robot.ik_name == "srs" and "Shimizu" in robot.ik_note
    ref = Reference(robot)
    U = in_limits(robot, 5, seed=4) * 0.8
    poses = [ref.pose(u) for u in U]
    sols = robot.ik.solve_many(np.array([M.rotation for M in poses]), np.array([M.translation for M in poses]))
    assert sols.valid.any(axis=1).all()
    for i, M in enumerate(poses):
        for u in sols.u[i][sols.valid[i]]:
            F = ref.pose(u)
            assert np.linalg.norm(F.translation - M.translation) <= FK_TOL * ref.reach
            assert np.linalg.norm(pin.log3(F.rotation.T @ M.rotation)) <= FK_TOL


@pytest.mark.parametrize("name", ["fanuc_m10ia", "fanuc_m20ia", "fanuc_lrmate200id"])
def test_fanuc_j2_j3_option(name):
    """ROS-Industrial FANUC URDFs turn joint 3 about -y: the option gives q3 = u3 - u2, and the IK stays OPW."""
    robot = load(name, controller={"j2_j3_interaction": True})
    expected = np.eye(6)
    expected[2, 1] = -1.0
    np.testing.assert_array_equal(robot.C, expected)
    assert robot.ik_name == "opw"


# -- the family verification -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", UR_ARMS)
def test_ur_descriptions_pass_the_verification_an_absolute_joint_tolerance_fails(name):
    """On the vendor UR arms a correct solution differs from its configuration by more than 1e-7 rad somewhere.

    Brute force over 2000 random configurations: the largest joint difference of the nearest
    valid solution is above 1e-7 rad for some (the old, absolute check would reject the family),
    while every solution's Pinocchio FK reproduces its pose to 1e-9 of the reach; the
    verification accepts the family on 2000 configurations and three seeds.
    """
    robot = load(name)
    ref = Reference(robot)
    U = in_limits(robot, 2000, seed=8)
    f = robot.chain.frames(U)
    sols = robot.ik.solve_many(f.tip_R, f.tip_p)
    own = np.where(sols.valid, np.abs(wrapped(sols.u - U[:, None])).max(axis=2), np.inf).min(axis=1)
    k = int(np.argmax(own))
    assert 1e-7 < own[k] < 1e-4, own[k]
    best = int(np.argmin(np.where(sols.valid[k], np.abs(wrapped(sols.u[k] - U[k])).max(axis=1), np.inf)))
    M, F = ref.pose(U[k]), ref.pose(sols.u[k, best])
    assert np.linalg.norm(F.translation - M.translation) <= FK_TOL * ref.reach
    assert ref.sigma_min(U[k]) < 1e-2  # near a singularity
    for seed in range(3):
        assert verify(robot, robot.ik, n=2000, seed=seed) == ""


def test_same_configuration_is_local_to_the_tip():
    """A joint offset that moves the tip is not the configuration, one along a near-null direction is."""
    robot = load("ur5e")
    rng = np.random.default_rng(2)
    u = in_limits(robot, 1, seed=3)
    u[0, 2] = 1e-3  # elbow almost stretched: one small singular value
    f = robot.chain.frames(u)
    J = robot.chain.jacobians(f)[0].copy()
    J[:3] /= robot.chain.reach
    _, sigma, Vt = np.linalg.svd(J)
    assert sigma[-1] < 1e-2 * sigma[0]
    steps = np.stack(
        [
            1e-8 * Vt[0],  # below 1e-7 rad: the same
            1e-6 * Vt[0],  # moves the tip by 1e-6 of the reach: another configuration
            0.5e-9 / sigma[-1] * Vt[-1],  # along the near-null direction, within what 1e-9 of the pose allows
            20e-9 / sigma[-1] * Vt[-1],  # along it but 20x farther
            1e-6 * rng.normal(size=6),
        ]
    )
    same = same_configuration(robot, f, u, u[:, None] + steps[None])[0]
    np.testing.assert_array_equal(same, [True, False, True, False, False])
    assert np.abs(steps[2]).max() > 1e-7  # beyond an absolute 1e-7 rad test


class _Dropping(ClosedFormSolver):
    """A UR closed form that returns only the elbow-up half of its solutions (e = 0 slots): FK-valid, incomplete."""

    def solve_many(self, R, p, warm=None, wanted=None, checked=True) -> IKSolutions:
        out = super().solve_many(R, p, warm, wanted, checked)
        keep = np.tile([True, False], 4)
        return IKSolutions(out.u, out.valid & keep, out.branch, out.manipulability)


def test_verification_rejects_wrong_or_incomplete_closed_forms():
    """Parameters off by 1e-4 m, and a closed form missing half its solutions, are rejected by verify()."""
    robot = load("ur5e")
    params = detect_ur(robot.model, robot.tip_id)
    assert verify(robot, ClosedFormSolver(robot, "ur", params, solve_ur)) == ""
    from dataclasses import replace

    for wrong in (replace(params, d5=params.d5 + 1e-4), replace(params, a3=params.a3 - 1e-4)):
        problem = verify(robot, ClosedFormSolver(robot, "ur", wrong, solve_ur))
        assert "were not among its solutions" in problem
    problem = verify(robot, _Dropping(robot, "ur", params, solve_ur))
    assert "were not among its solutions" in problem
    n = int(problem.split()[0])
    assert n > 50  # about half of them


@pytest.mark.parametrize(
    "name, old, new",
    [
        ("ur5e", 'xyz="0 -0.0997 -2.044881182297852e-11"', 'xyz="0.0001 -0.0997 -2.044881182297852e-11"'),
        ("fanuc_m10ia", 'xyz="0.640 0 0"', 'xyz="0.640 0.0001 0"'),
        ("kuka_kr6r900sixx", '<axis xyz="-1 0 0"/>', '<axis xyz="-1 0.0001 0"/>'),
    ],
)
def test_slightly_perturbed_arms_fall_back_to_the_damped_ik(tmp_path, name, old, new):
    """A 1e-4 m offset (or a 1e-4 rad axis tilt) breaks the family: damped IK, the reason kept, and correct FK."""
    text = (VENDOR / f"{name}.urdf").read_text()
    assert text.count(old) >= 1
    path = tmp_path / f"{name}_off.urdf"
    path.write_text(text.replace(old, new, 1))
    robot = rp.load_robot(path)
    assert robot.ik_name == "damped", robot.ik_note
    assert "no closed form fits" in robot.ik_note and ARMS[name][0] in robot.ik_note
    ref = Reference(robot)
    u = in_limits(robot, 1, seed=5)[0] * 0.5
    M = ref.pose(u)
    sols = robot.ik.solve_many(M.rotation[None], M.translation[None])
    assert sols.valid.any()
    for v in sols.u[0][sols.valid[0]]:
        assert np.linalg.norm(ref.pose(v).translation - M.translation) <= FK_TOL * ref.reach


# -- branch labels ---------------------------------------------------------------------------------------------


def _wrist_point_side(ref: Reference, u: np.ndarray) -> float:
    """Side of the point where axes 5 and 6 meet, relative to the plane of axes 1 and 2 (Pinocchio's frames)."""
    ref.pose(u)
    oMi = ref.data.oMi
    j = [ref.model.getJointId(ref.model.names[k]) for k in range(1, 7)]  # joints 1..6 of the file, in chain order
    axes = [oMi[k].rotation @ joint_axis(ref.model.joints[k]) for k in j]
    o = [oMi[k].translation for k in j]
    d, c = o[5] - o[4], axes[4] @ axes[5]
    p5 = o[5] + (c * (d @ axes[4]) - d @ axes[5]) / (1.0 - c * c) * axes[5]
    return float((p5 - o[0]) @ np.cross(axes[0], axes[1]))


@pytest.mark.parametrize("name", UR_ARMS)
def test_ur_shoulder_labels_follow_the_wrist_point(name):
    """The default shoulder label of every solution is the side of the point where axes 5 and 6 meet.

    That is the side the UR closed form's two shoulder solutions differ by, so each solution slot
    keeps one label (the label map of the fast path is learnt) whatever joint origin the URDF puts
    there (ur_description: joint 5's; example-robot-data: joint 6's).
    """
    robot = load(name)
    assert robot.ik.label_map is not None
    ref = Reference(robot)
    U = in_limits(robot, 300, seed=12)
    f = robot.chain.frames(U)
    sols = robot.ik.solve_many(f.tip_R, f.tip_p)
    agree = disagree = 0
    for i in range(len(U)):
        for s in np.flatnonzero(sols.valid[i]):
            side = _wrist_point_side(ref, sols.u[i, s])
            if abs(side) < 1e-6 * ref.reach:
                continue  # on the plane: either label
            positive = robot.branch_names[sols.branch[i, s]].startswith("sp")
            agree += positive == (side > 0)
            disagree += positive != (side > 0)
    assert min(agree, disagree) == 0 and agree + disagree > 1000, (agree, disagree)
