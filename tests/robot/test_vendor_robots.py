"""Robot models as users have them (ROS-Industrial URDFs, package:// meshes, no data file) and mount presets.

The central check builds a ROS-Industrial-style URDF (axes about y and x, meshes that do not
exist, no data file) and compares the package's times with an independent computation written
here from the URDF's XML: forward kinematics with numpy, IK by multi-start least squares
(``scipy.optimize.least_squares``), every 2-pi wrap inside the limits, the branch tests as
docs/task-format.md defines them, and the paper's eq. 1-2.
"""

from __future__ import annotations

import itertools
import json
import struct
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import least_squares

import robot_placement as rp
from robot_placement import robots
from robot_placement.cli import main
from robot_placement.mounts import MOUNTS, apply_mount
from robot_placement.poses import pose_from_mm_deg, pose_to_mm_deg, vector_from_mm_deg
from robot_placement.robot import MeshNotFoundWarning, RobotDataMissingError, default_branch_tests, j2_j3_matrix
from robot_placement.robot.branches import branch_value
from robot_placement.task import task_from_dict

ROOT = Path(__file__).resolve().parents[2]
TASKS = ROOT / "robot_placement" / "tasks"

# -- a ROS-Industrial-style URDF: base_link, link_1..6, tool0, axes z y y x y x, meshes as package:// ----

JOINTS = [  # name, parent, child, xyz [m], rpy [rad], axis, lower, upper [rad], velocity [rad/s]
    ("joint_1", "base_link", "link_1", "0 0 0", "0 0 0", "0 0 1", -2.9671, 2.9671, 2.618),
    ("joint_2", "link_1", "link_2", "0.15 0 0.45", "0 0 0", "0 1 0", -1.7453, 1.9199, 2.618),
    ("joint_3", "link_2", "link_3", "0 0 0.6", "0 0 0", "0 1 0", -1.2217, 1.4835, 2.618),
    ("joint_4", "link_3", "link_4", "0 0 0.12", "0 0 0", "1 0 0", -3.4907, 3.4907, 6.2832),
    ("joint_5", "link_4", "link_5", "0.62 0 0", "0 0 0", "0 1 0", -2.0944, 2.0944, 6.2832),
    ("joint_6", "link_5", "link_6", "0.1 0 0", "0 0 0", "1 0 0", -6.9813, 6.9813, 7.854),
]
TOOL0 = ("joint_6-tool0", "link_6", "tool0", "0 0 0", "0 1.5707963267948966 0")


def rosi_urdf(joints=JOINTS, package: str = "fake_support", velocity=None) -> str:
    """A URDF as ROS-Industrial writes them (xacro expanded): visuals and collisions as package:// meshes."""
    links = ["base_link"] + [j[2] for j in joints]
    out = ['<?xml version="1.0"?>', '<robot name="rosi_arm">']
    for link in links:
        out.append(
            f'  <link name="{link}"><visual><geometry><mesh filename="package://{package}/meshes/visual/{link}.dae"/>'
            f'</geometry></visual><collision><geometry><mesh filename="package://{package}/meshes/collision/'
            f'{link}.stl"/></geometry></collision></link>'
        )
    out += ['  <link name="tool0"/>', '  <link name="base"/>']
    for k, (name, parent, child, xyz, rpy, axis, lo, hi, vel) in enumerate(joints):
        v = vel if velocity is None else velocity[k]
        out.append(
            f'  <joint name="{name}" type="revolute"><origin xyz="{xyz}" rpy="{rpy}"/><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="{axis}"/><limit lower="{lo}" upper="{hi}" effort="0" velocity="{v}"/>'
            "</joint>"
        )
    name, parent, child, xyz, rpy = TOOL0
    out.append(
        f'  <joint name="{name}" type="fixed"><origin xyz="{xyz}" rpy="{rpy}"/><parent link="{parent}"/>'
        f'<child link="{child}"/></joint>'
    )
    # the ROS base_link -> vendor world frame, last in the file (as in ROS-Industrial's URDFs)
    out.append(
        '  <joint name="base_link-base" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="base_link"/>'
        '<child link="base"/></joint>'
    )
    out.append("</robot>")
    return "\n".join(out) + "\n"


# -- the independent computation ------------------------------------------------------------------------


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _rpy(r, p, y):
    return _rot([0, 0, 1], y) @ _rot([0, 1, 0], p) @ _rot([1, 0, 0], r)


class XmlChain:
    """The chain base_link -> tip read from the URDF's XML (no Pinocchio)."""

    def __init__(self, urdf_text: str, tip: str = "tool0"):
        root = ET.fromstring(urdf_text)
        by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
        chain, link = [], tip
        while link in by_child:
            chain.append(by_child[link])
            link = by_child[link].find("parent").get("link")
        self.steps = []  # (R_origin, p_origin, axis or None)
        self.lower, self.upper = [], []
        for j in reversed(chain):
            o = j.find("origin")
            xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
            rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
            axis = None
            if j.get("type") == "revolute":
                axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
                lim = j.find("limit")
                self.lower.append(float(lim.get("lower")))
                self.upper.append(float(lim.get("upper")))
            self.steps.append((_rpy(*rpy), xyz, axis))
        self.lower, self.upper = np.array(self.lower), np.array(self.upper)
        self.nv = len(self.lower)

    def fk(self, u):
        """(tip R, tip p, joint frame origins (nv, 3), joint axes in the base frame (nv, 3))."""
        R, p, k = np.eye(3), np.zeros(3), 0
        origins, axes = [], []
        for Ro, po, axis in self.steps:
            p = p + R @ po
            R = R @ Ro
            if axis is not None:
                origins.append(p.copy())
                axes.append(R @ axis / np.linalg.norm(axis))
                R = R @ _rot(axis, u[k])
                k += 1
        return R, p, np.array(origins), np.array(axes)

    def ik_all(self, R_t, p_t, seeds: int = 24):
        """Every IK solution (mod 2 pi) by multi-start least squares, each wrapped into (-pi, pi]."""

        def residual(u):
            R, p, _, _ = self.fk(u)
            return np.concatenate([p - p_t, (R - R_t).ravel()])

        rng = np.random.default_rng(7)
        found = []
        for u0 in rng.uniform(-np.pi, np.pi, (seeds, self.nv)):
            sol = least_squares(residual, u0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400)
            if np.linalg.norm(residual(sol.x)) > 1e-10:
                continue
            u = np.angle(np.exp(1j * sol.x))
            if not any(np.allclose(np.angle(np.exp(1j * (u - v))), 0, atol=1e-6) for v in found):
                found.append(u)
        return found

    def wraps(self, u):
        """Every 2-pi equivalent of u inside the URDF limits, shape (K, nv)."""
        per = []
        for j in range(self.nv):
            k = np.arange(-3, 4)
            v = u[j] + 2 * np.pi * k
            per.append(v[(v >= self.lower[j] - 1e-9) & (v <= self.upper[j] + 1e-9)])
        return np.array(list(itertools.product(*per))).reshape(-1, self.nv)

    def branch(self, u):
        """The default tests of docs/task-format.md: shoulder [1, 2] point 5, elbow [2, 3] point 5, sin(u5)."""
        _, _, o, z = self.fk(u)
        c = o[4]
        shoulder = (c - o[0]) @ np.cross(z[0], z[1])
        elbow = np.cross(o[2] - o[1], c - o[2]) @ z[1]
        return (shoulder < 0, elbow < 0, np.sin(u[4]) < 0)


def move_time(dq, accel):
    """Eq. 1-2: the slowest joint of a bang-bang move."""
    return float(np.max(2 * np.sqrt(np.abs(dq) / accel)))


def least_time(candidates, accel, cycle=False):
    """The least task time over one candidate (a row) per pose: a dynamic programme over the poses."""
    starts = range(len(candidates[0])) if cycle else [None]
    best = np.inf
    for s in starts:
        first = candidates[0] if s is None else candidates[0][s : s + 1]
        cost = np.zeros(len(first))
        prev = first
        for cand in candidates[1:]:
            cost = np.array([min(cost[i] + move_time(c - prev[i], accel) for i in range(len(prev))) for c in cand])
            prev = cand
        if cycle:
            cost = cost + np.array([move_time(first[0] - c, accel) for c in prev])
        best = min(best, float(cost.min()))
    return best


def independent_times(chain: XmlChain, poses, base: pin.SE3, accel, cycle=False):
    """(auto, mixed) task times [s] at a base: auto = the best single branch, mixed = any solution per pose."""
    B_inv = base.inverse()
    sols = []
    for T in poses:
        Tb = B_inv * T
        sols.append([u for u in chain.ik_all(Tb.rotation, Tb.translation) if len(chain.wraps(u))])
    mixed = least_time([np.concatenate([chain.wraps(u) for u in s]) for s in sols], accel, cycle)
    auto = np.inf
    for label in itertools.product((False, True), repeat=3):
        per_pose = [[u for u in s if chain.branch(u) == label] for s in sols]
        if all(len(p) == 1 for p in per_pose):
            auto = min(auto, least_time([chain.wraps(p[0]) for p in per_pose], accel, cycle))
    return auto, mixed, sols


def _pose_lines(chain, base, configs_deg):
    out = []
    for c in configs_deg:
        R, p, _, _ = chain.fk(np.deg2rad(c))
        xyz, wpr = pose_to_mm_deg(base * pin.SE3(R, p))
        out.append({"xyz": [float(v) for v in xyz], "wpr": [float(v) for v in wpr]})
    return out


CONFIGS = [(0, 20, 0, 0, 60, 0), (40, 10, -10, 20, 50, -20), (-35, 30, 10, -15, 45, 10), (-70, 0, 20, 0, 70, 30)]
ACCEL_DEG = [100, 90, 110, 200, 200, 250]


@pytest.fixture(scope="module")
def rosi(tmp_path_factory):
    """A task on the ROS-Industrial-style URDF (no data file, missing meshes), its XML chain and its file."""
    tmp = tmp_path_factory.mktemp("rosi")
    text = rosi_urdf()
    (tmp / "rosi_arm.urdf").write_text(text)
    chain = XmlChain(text)
    spec = {
        "robot": "rosi_arm.urdf",
        "poses": _pose_lines(chain, pin.SE3.Identity(), CONFIGS),
        "time_model": {"accel": ACCEL_DEG},
        "base": {"mount": "floor", "bounds": {"x": [-250, 250], "y": [-250, 250], "r": [-30, 30]}},
    }
    import yaml

    path = tmp / "task.yaml"
    path.write_text(yaml.safe_dump(spec))
    with pytest.warns(MeshNotFoundWarning) as record:
        task = rp.load_task(path)
    return task, chain, path, record


def test_rosi_urdf_loads_with_one_warning_and_no_visual_model(rosi):
    task, _, _, record = rosi
    mesh = [w for w in record if issubclass(w.category, MeshNotFoundWarning)]
    assert len(mesh) == 1
    message = str(mesh[0].message)
    assert "package://fake_support/meshes/visual/" in message and "robot_package_dirs" in message
    assert "ROS_PACKAGE_PATH" in message and "\n" not in message
    robot = task.robot
    assert robot.visual_model is None or robot.visual_model.ngeoms == 0
    assert robot.tip == "tool0"  # not the URDF's last frame, 'base', which no joint moves
    assert robot.ik_name == "opw", robot.ik_note
    np.testing.assert_allclose(robot.velocity_limit, [j[8] for j in JOINTS])
    assert task.free == ("x", "y", "r")


def test_rosi_times_match_an_independent_computation(rosi):
    """evaluate (auto and mixed) and optimize against FK from the XML, least-squares IK and eq. 1-2: 1e-6 s."""
    task, chain, _, _ = rosi
    accel = np.deg2rad(ACCEL_DEG)
    poses = task.poses
    bases = [pose_from_mm_deg([0, 0, 0]), pose_from_mm_deg([123.4, -56.7, 8.9], [1, 2, 3])]
    result = rp.optimize(task, "minimax")
    bases.append(result.base)
    worst = 0.0
    for base in bases:
        auto, mixed, sols = independent_times(chain, poses, base, accel)
        ours = rp.evaluate(task, base)
        mixed_task = task_from_dict_like(task, branch="mixed")
        ours_mixed = rp.evaluate(mixed_task, base)
        # the multi-start found as many solutions as the closed form (a check of the seeds, not of the times)
        R = np.array([(base.inverse() * T).rotation for T in poses])
        p = np.array([(base.inverse() * T).translation for T in poses])
        found = task.robot.ik.solve_many(R, p)
        in_limits = [sum(len(task.robot.wrap_candidates(u)) > 0 for u in found.u[i][found.valid[i]]) for i in range(4)]
        assert [len(s) for s in sols] == in_limits
        assert ours.time == pytest.approx(auto, abs=1e-6)
        assert ours_mixed.time == pytest.approx(mixed, abs=1e-6)
        worst = max(worst, abs(ours.time - auto), abs(ours_mixed.time - mixed))
    assert result.optimal.time == pytest.approx(rp.evaluate(task, result.base).time, abs=1e-12)
    assert result.optimal.time < result.initial.time
    print(f"largest difference to the independent computation: {worst:.2e} s")


def task_from_dict_like(task, **changes):
    import dataclasses

    return dataclasses.replace(task, **changes)


def test_default_branch_tests_and_closed_forms_do_not_depend_on_the_axis_direction(tmp_path):
    """The S-800 and the UR10 rewritten with every joint about y or x: same solver, same branch of every u."""
    rng = np.random.default_rng(3)
    for name, axis in (("s800", "y"), ("ur10", "x")):
        robot = rp.load_robot(name)
        path = tmp_path / f"{name}_{axis}.urdf"
        path.write_text(urdf_with_axes(robot, axis))
        other = rp.load_robot(path, tip="tool0")
        assert other.ik_name == robot.ik_name, other.ik_note
        assert default_branch_tests(other.model) == default_branch_tests(robot.model)
        u = rng.uniform(robot.urdf_lower / 2, robot.urdf_upper / 2, (200, 6))
        if name == "s800":  # its data file's tests, on the turned model
            other.branch_tests = robot.branch_tests
        np.testing.assert_array_equal(other.branch_index(u), robot.branch_index(u))
        for q in u[:20]:
            assert other.tip_pose(q).isApprox(robot.tip_pose(q), 1e-12)


def _origin(p, rpy) -> str:
    return f'<origin xyz="{" ".join(repr(float(v)) for v in p)}" rpy="{" ".join(repr(float(v)) for v in rpy)}"/>'


def urdf_with_axes(robot, axis: str) -> str:
    """The robot's chain as a URDF whose every joint turns about +axis (the joint frames turned to make it so)."""
    target = np.eye(3)["xyz".index(axis)]
    lines = ['<?xml version="1.0"?>', '<robot name="turned">', '  <link name="base_link"/>']
    prev_Q = np.eye(3)
    chain = robot.chain
    for j in range(robot.nv):
        a = chain.axes[j] / np.linalg.norm(chain.axes[j])
        v = np.cross(a, target)
        if np.linalg.norm(v) < 1e-12:
            Q = np.eye(3) if a @ target > 0 else _rot(np.eye(3)[(("xyz".index(axis)) + 1) % 3], np.pi)
        else:
            Q = _rot(v, np.arccos(np.clip(a @ target, -1, 1)))  # Q a = target
        Q = Q.T  # frame j' = frame j * Q, so that the axis in j' is Q^T a = target
        R = prev_Q.T @ chain.place_R[j] @ Q
        p = prev_Q.T @ chain.place_p[j]
        rpy = pin.rpy.matrixToRpy(R)
        lo, hi = robot.urdf_lower[j], robot.urdf_upper[j]
        lines.append(f'  <link name="l{j + 1}"/>')
        lines.append(
            f'  <joint name="j{j + 1}" type="revolute"><parent link="{"base_link" if j == 0 else f"l{j}"}"/>'
            f'<child link="l{j + 1}"/>{_origin(p, rpy)}<axis xyz="{" ".join(repr(float(t)) for t in target)}"/>'
            f'<limit lower="{float(lo)!r}" upper="{float(hi)!r}" effort="0" velocity="1"/></joint>'
        )
        prev_Q = Q
    R = prev_Q.T @ chain.tip_R
    p = prev_Q.T @ chain.tip_p
    rpy = pin.rpy.matrixToRpy(R)
    lines.append('  <link name="tool0"/>')
    lines.append(
        f'  <joint name="tool" type="fixed"><parent link="l{robot.nv}"/><child link="tool0"/>{_origin(p, rpy)}</joint>'
    )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


# -- package:// meshes ------------------------------------------------------------------------------------


def tiny_stl(path: Path) -> None:
    """A binary STL of one tetrahedron (4 triangles, 10 cm)."""
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = bytearray(b"tiny tetrahedron".ljust(80, b" ")) + struct.pack("<I", len(faces))
    for f in faces:
        a, b, c = v[list(f)]
        n = np.cross(b - a, c - a)
        data += struct.pack("<12fH", *(n / np.linalg.norm(n)), *a, *b, *c, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(bytes(data))


MESH_URDF = """<?xml version="1.0"?>
<robot name="meshy">
  <link name="base_link"><visual><geometry><mesh filename="package://my_support/meshes/base.stl"/></geometry>
  </visual></link>
  <link name="link_1"><visual><geometry><mesh filename="meshes_rel/link_1.stl"/></geometry></visual></link>
  <link name="link_2"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute"><parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="0" velocity="2"/></joint>
  <joint name="joint_2" type="revolute"><parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="0" velocity="2"/></joint>
  <joint name="tool" type="fixed"><parent link="link_2"/><child link="tool0"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


@pytest.fixture
def meshy(tmp_path):
    """robot/meshy.urdf; pkgs/my_support/meshes/base.stl (package://); meshes_rel/link_1.stl in a package dir."""
    (tmp_path / "robot").mkdir()
    urdf = tmp_path / "robot" / "meshy.urdf"
    urdf.write_text(MESH_URDF)
    tiny_stl(tmp_path / "pkgs" / "my_support" / "meshes" / "base.stl")
    tiny_stl(tmp_path / "pkgs" / "meshes_rel" / "link_1.stl")
    return urdf


def _mesh_paths(robot):
    return sorted(Path(g.meshPath).name for g in robot.visual_model.geometryObjects)


def test_package_meshes_through_robot_package_dirs(meshy, tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshNotFoundWarning)
        robot = rp.load_robot(meshy, package_dirs=[tmp_path / "pkgs"])
        assert robot.package_dirs[0] == str(tmp_path / "pkgs")
        assert _mesh_paths(robot) == ["base.stl", "link_1.stl"]
        # the task key, relative to the task file
        poses = [{"xyz": list(pose_to_mm_deg(robot.tip_pose(np.array(q)))[0])} for q in ((0.3, 0.4), (-0.2, 0.1))]
        spec = {
            "robot": "robot/meshy.urdf",
            "robot_package_dirs": ["pkgs"],
            "poses": poses,
            "time_model": {"accel": 90},
        }
        task = task_from_dict(spec, base_dir=tmp_path)
    assert _mesh_paths(task.robot) == ["base.stl", "link_1.stl"]


def test_package_meshes_through_ros_package_path(meshy, tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"/nonexistent:{tmp_path / 'pkgs'}")
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshNotFoundWarning)
        robot = rp.load_robot(meshy)
    assert _mesh_paths(robot) == ["base.stl", "link_1.stl"]
    assert robot.ik_name in ("damped", "planar2r")


def test_missing_meshes_one_warning_and_one_cli_line(meshy, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.warns(MeshNotFoundWarning) as record:
        robot = rp.load_robot(meshy)
    assert len(record) == 1 and robot.visual_model is None
    assert "'my_support'" in str(record[0].message)
    tip = robot.tip_pose(np.array([0.3, 0.4]))
    poses = [tip, robot.tip_pose(np.array([-0.2, 0.1]))]
    lines = "".join(
        f"  - {{xyz: {list(map(float, a))}, wpr: {list(map(float, b))}}}\n" for a, b in map(pose_to_mm_deg, poses)
    )
    task = tmp_path / "task.yaml"
    task.write_text(f"robot: robot/meshy.urdf\ntip: tool0\nposes:\n{lines}time_model: {{accel: 90}}\n")
    capsys.readouterr()
    code = main(["evaluate", str(task), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err.count("\n") == 1 and err.startswith("robot-placement: warning: ") and "mesh" in err
    assert json.loads(out)["time"] > 0


# -- missing data ---------------------------------------------------------------------------------------


def test_missing_accelerations_name_the_keys(rosi, tmp_path, capsys):
    task, _, path, _ = rosi
    text = path.read_text().replace("time_model:", "unused_time_model:")
    import yaml

    spec = yaml.safe_load(text)
    spec.pop("unused_time_model")
    bad = path.parent / "no_accel.yaml"
    bad.write_text(yaml.safe_dump(spec))
    with pytest.warns(MeshNotFoundWarning), pytest.raises(RobotDataMissingError) as e:
        rp.load_task(bad)
    message = str(e.value)
    assert "robot 'rosi_arm' has no default accelerations" in message
    assert "time_model.accel (deg/s^2)" in message and "accel_deg_s2" in message and "rosi_arm.yaml" in message
    assert isinstance(e.value, rp.TaskError)
    code = main(["evaluate", str(bad)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 2 and "time_model.accel (deg/s^2)" in err  # the warning, the error


def test_missing_velocity_limits_name_the_joints(tmp_path):
    path = tmp_path / "slow.urdf"
    path.write_text(rosi_urdf(velocity=[2.6, 0, 2.6, 6, 6, 0]))
    with pytest.warns(MeshNotFoundWarning):
        robot = rp.load_robot(path)
    with pytest.raises(RobotDataMissingError, match=r"joint\(s\) joint_2, joint_6") as e:
        robot.require_velocity()
    assert "velocity_deg_s" in str(e.value) and "deg/s" in str(e.value) and "slow.yaml" in str(e.value)
    (tmp_path / "slow.yaml").write_text(
        "velocity_deg_s: [150, 150, 150, 360, 360, 450]\naccel_deg_s2: [90, 90, 90, 90, 90, 90]\n"
    )
    with pytest.warns(MeshNotFoundWarning):
        robot = rp.load_robot(path)
    np.testing.assert_allclose(robot.require_velocity(), np.deg2rad([150, 150, 150, 360, 360, 450]))
    np.testing.assert_allclose(robot.require_accel(), np.deg2rad([90] * 6))


def test_erd_robot_missing_accelerations():
    robot = rp.load_robot("ur10")
    with pytest.raises(RobotDataMissingError, match=r"give time_model.accel \(deg/s\^2\) in the task"):
        robot.require_accel()
    assert robot.require_velocity().shape == (6,)


# -- the J2/J3 interaction ------------------------------------------------------------------------------


def test_j2_j3_option_equals_the_s800_matrix(tmp_path):
    """controller: {j2_j3_interaction: true} in the data file gives today's matrix: same C, same evaluation."""
    data_dir = robots.data_dir()
    text = (data_dir / "fanuc_s800.yaml").read_text()
    start, end = text.index("  matrix:"), text.index("  # Typical")
    (tmp_path / "s800opt.yaml").write_text(text[:start] + "  j2_j3_interaction: true\n" + text[end:])
    (tmp_path / "s800opt.urdf").write_text((data_dir / "fanuc_s800.urdf").read_text())
    matrix = rp.load_robot("s800")
    option = rp.load_robot(tmp_path / "s800opt.urdf")
    np.testing.assert_array_equal(option.C, matrix.C)
    np.testing.assert_array_equal(option.lower, matrix.lower)
    np.testing.assert_array_equal(option.upper, matrix.upper)
    base = rp.load_task(rp.paper.task_path("s800_paper"))
    for b in ([0, 0, 0, 0, 0, 0], [357.1, -423.2, 754.7, 0, 0, 0], [100, 200, 300, 5, -4, 20]):
        T = pose_from_mm_deg(b[:3], b[3:])
        a = rp.evaluate(base, T, gradient=True)
        o = rp.evaluate(task_from_dict_like(base, robot=option), T, gradient=True)
        assert o.time == pytest.approx(a.time, abs=1e-12) and o.branch == a.branch
        np.testing.assert_allclose(o.gradient, a.gradient, atol=1e-12)
        for ma, mo in zip(a.moves, o.moves, strict=True):
            np.testing.assert_allclose(mo.dq, ma.dq, atol=1e-12)


def test_j2_j3_option_in_a_task_and_its_sign(rosi, tmp_path):
    task, _, path, _ = rosi
    import yaml

    spec = yaml.safe_load(path.read_text())
    limits = {"lower_deg": [-170, -100, -80, -200, -120, -400], "upper_deg": [170, 110, 95, 200, 120, 400]}
    by_option = dict(spec, controller={"j2_j3_interaction": True, **limits})
    C = np.eye(6)
    C[2, 1] = 1.0  # joints 2 and 3 both about +y: q3 = u3 + u2 (abb_driver's J23_coupled: joints[2] += joints[1])
    by_matrix = dict(spec, controller={"matrix": C.tolist(), **limits})
    with pytest.warns(MeshNotFoundWarning):
        a = task_from_dict(by_option, base_dir=path.parent)
    with pytest.warns(MeshNotFoundWarning):
        b = task_from_dict(by_matrix, base_dir=path.parent)
    np.testing.assert_array_equal(a.robot.C, C)
    ea, eb = rp.evaluate(a), rp.evaluate(b)
    assert ea.time == pytest.approx(eb.time, abs=1e-12)
    for ma, mb, m0 in zip(ea.moves, eb.moves, rp.evaluate(task).moves, strict=True):
        np.testing.assert_allclose(ma.dq, mb.dq, atol=1e-12)
        assert ma.dq[2] == pytest.approx(m0.dq[2] + m0.dq[1], abs=1e-9)  # the coupling: dq3 = du3 + du2
    # ROS-Industrial FANUC URDFs turn joint 3 about -y: q3 = u3 - u2, as the S-800's matrix
    flipped = [j if j[0] != "joint_3" else (*j[:5], "0 -1 0", *j[6:]) for j in JOINTS]
    fanuc = tmp_path / "fanuc_like.urdf"
    fanuc.write_text(rosi_urdf(flipped))
    with pytest.warns(MeshNotFoundWarning):
        robot = rp.load_robot(fanuc, controller={"j2_j3_interaction": True})
    assert robot.C[2, 1] == -1.0
    # without limits the controller range is the URDF box's image (no limit beyond the URDF's)
    assert np.rad2deg(robot.upper[2]) == pytest.approx(np.rad2deg(1.4835 + 1.7453))
    with pytest.raises(rp.RobotNotFoundError, match="not both"):
        j2_j3_both = {"j2_j3_interaction": True, "matrix": C.tolist()}
        with pytest.warns(MeshNotFoundWarning):
            rp.load_robot(fanuc, controller=j2_j3_both)
    planar = rp.load_robot("planar2").model
    with pytest.raises(rp.RobotNotFoundError, match="at least 3 joints"):
        j2_j3_matrix(planar, "planar2")


# -- mounts and the shipped tasks ---------------------------------------------------------------------------


def test_mount_presets():
    assert set(MOUNTS) == {"floor", "wall", "ceiling", "free"}
    assert apply_mount({"mount": "floor"})["free"] == ["x", "y", "r"]
    wall = apply_mount({"mount": "wall", "initial": {"xyz": [0, 500, 800]}})
    assert wall["initial"] == {"xyz": [0, 500, 800], "wpr": [90.0, 0.0, 0.0]} and wall["free"] == ["x", "z", "p"]
    R = pose_from_mm_deg([0, 0, 0], wall["initial"]["wpr"]).rotation
    np.testing.assert_allclose(R[:, 2], [0, -1, 0], atol=1e-15)  # the base's z axis horizontal
    # P turns the base about its own z axis (the wall's normal) on that wall
    for t in (0.3, -0.7):
        turned = pose_from_mm_deg([0, 0, 0], [90, np.rad2deg(t), 0]).rotation
        np.testing.assert_allclose(turned, R @ pin.rpy.rpyToMatrix(0, 0, -t), atol=1e-12)
    ceiling = apply_mount({"mount": "ceiling"})
    np.testing.assert_allclose(
        pose_from_mm_deg([0, 0, 0], ceiling["initial"]["wpr"]).rotation[:, 2], [0, 0, -1], atol=1e-15
    )
    assert apply_mount({"mount": "free"})["free"] == list("xyzwpr")
    # explicit keys override the preset
    mine = apply_mount({"mount": "ceiling", "initial": {"xyz": [1, 2, 3], "wpr": [170, 0, 0]}, "free": ["x"]})
    assert mine["initial"]["wpr"] == [170, 0, 0] and mine["free"] == ["x"]
    with pytest.raises(rp.TaskError, match="floor, wall, ceiling, free"):
        apply_mount({"mount": "roof"})
    with pytest.raises(rp.TaskError, match="planar"):
        apply_mount({"mount": "wall"}, planar=True)
    planar = task_from_dict(
        {"robot": "planar2", "poses": [{"xy": [70, 100]}, {"xy": [20, 50]}], "base": {"mount": "floor"}}
    )
    assert planar.free == ("x", "y", "r")


@pytest.mark.parametrize("name", ["ur10_ceiling", "abb_irb2400_floor"])
def test_shipped_mount_tasks_end_to_end_through_the_cli(name, tmp_path, capsys):
    path = str(TASKS / f"{name}.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshNotFoundWarning)
        task = rp.load_task(path)
    assert task.free == ("x", "y", "r")
    capsys.readouterr()
    assert main(["evaluate", path, "--json", "--gradient"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert main(["optimize", path, "--json"]) == 0
    opt = json.loads(capsys.readouterr().out)
    out = tmp_path / "map.png"
    assert main(["map", path, "--n", "6", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000 and "wrote" in capsys.readouterr().out
    initial, best = ev["base"], opt["optimal"]["base"]
    if name == "ur10_ceiling":
        assert initial["wpr"] == [180.0, 0.0, 0.0] or abs(abs(initial["wpr"][0]) - 180) < 1e-9
        assert best["xyz"][2] == pytest.approx(2000.0) and abs(abs(best["wpr"][0]) - 180) < 1e-6
        assert task.robot.ik_name == "ur"
    else:
        assert task.robot.ik_name == "opw" and task.robot.C[2, 1] == 1.0
        assert best["xyz"][2] == pytest.approx(0.0, abs=1e-9)
    assert opt["optimal"]["time"] < ev["time"]


def test_shipped_abb_urdf_is_opw():
    with pytest.warns(MeshNotFoundWarning):
        robot = rp.load_robot(ROOT / "urdf" / "abb_irb2400.urdf")
    assert robot.ik_name == "opw" and robot.tip == "tool0" and robot.nv == 6
    with pytest.warns(MeshNotFoundWarning):
        by_name = rp.load_robot("abb_irb2400")  # the shipped URDF by name, as its task file names it
    assert by_name.name == "abb_irb2400" and by_name.ik_name == "opw" and by_name.data_file.name == "abb_irb2400.yaml"
    assert "Apache-2.0" in (ROOT / "urdf" / "abb_irb2400.urdf").read_text()[:1500]


def test_panda_task_evaluates():
    task = rp.load_task(TASKS / "panda_floor.yaml")
    assert task.free == ("x", "y", "r") and task.robot.ik_name == "panda"
    x = vector_from_mm_deg([0, 0, 0, 0, 0, 0])
    assert np.isfinite(rp.evaluate(task, rp.poses.pose_from_vector(x)).time)


def test_a_default_branch_test_that_is_zero_for_the_arm_is_left_out():
    """Talos's arm (a humanoid arm: shoulder joints 1-3, elbow joint 4) makes the default elbow test, on joints
    2 and 3, zero at every configuration (|value| <= 1.4e-17 m^2 over 2000 random ones): its sign would be noise.
    It is left out; the S-800's, UR5's and IRB 2400's default tests are all kept, each far from zero."""
    from robot_placement.robots import DEGENERATE_TEST

    rng = np.random.default_rng(7)
    for name, kept in (("talos_arm", ("shoulder", "wrist")), ("ur5", ("shoulder", "elbow", "wrist"))):
        robot = rp.load_robot(name)
        assert tuple(t.name for t in robot.branch_tests) == kept
    for name in ("talos_arm", "s800", "ur5", "abb_irb2400"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshNotFoundWarning)  # the ROS-I URDF ships without its meshes
            robot = rp.load_robot(name)
        tests = default_branch_tests(robot.model, robot.chain)
        lo, hi = np.maximum(robot.urdf_lower, -np.pi), np.minimum(robot.urdf_upper, np.pi)
        U = rng.uniform(lo, hi, (2000, 6))
        f = robot.chain.frames(U)
        for t in tests:
            v = np.abs(branch_value(t, U, f))
            unit = {"shoulder": robot.chain.reach, "elbow": robot.chain.reach**2}.get(t.type, 1.0)
            assert np.median(v) > 1e3 * DEGENERATE_TEST * unit, (name, t.name)  # far from the cut
        if name == "talos_arm":
            from robot_placement.robots import BranchTest

            elbow = BranchTest("elbow", "elbow", (2, 3), 5, "ep", "en")
            assert np.abs(branch_value(elbow, U, f)).max() <= 1e-15 * robot.chain.reach**2
        else:
            assert len(tests) == 3
