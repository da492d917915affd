"""import-cobra: CoBRA base-pose tasks as task files, checked against poses and corners built here from the JSON.

The five BPO24 tasks in tests/data/cobra are copies of ../shared/benchmarks/cobra-bpo24 (digests of the
CoBRA tasks at kingjin94/rbo@fdc2398). References: each goal's pose built directly from ``xyz_m`` and
``quat_xyzw`` with ``pin.Quaternion``; each box's 8 corners from its centre, rotation and full side
lengths (Timor's ``Box``: ``hppfcl.Box(x, y, z)`` at its pose); the base region read off the JSON.
Loading the UR10 from example-robot-data takes ~2 s (its meshes), so it is loaded once and handed to
the task loader and the converter; everything else is the package's own code path.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

import robot_placement.robot as robot_module
import robot_placement.task as task_module
from robot_placement.cli import main
from robot_placement.cobra import CobraError, import_cobra, read_cobra
from robot_placement.robot import load_robot

DATA = Path(__file__).parent / "data" / "cobra"
TASKS = sorted(DATA.glob("*.json"))
CELL_KEYS = ("obstacles", "collision")  # issue 17's keys; loaded only where the loader knows them
TOL_M, TOL_RAD = 1e-9, 1e-9


@pytest.fixture(scope="module")
def ur10():
    return load_robot("ur10")


@pytest.fixture
def same_ur10(ur10, monkeypatch):
    """load_robot("ur10") returns the module's UR10 (the loader and the converter call it)."""
    real = robot_module.load_robot

    def load(name, tip=None, **kwargs):
        if str(name) == "ur10" and tip in (None, "tool0"):
            return ur10
        return real(name, tip=tip, **kwargs)

    monkeypatch.setattr(robot_module, "load_robot", load)
    monkeypatch.setattr(task_module, "load_robot", load)
    return ur10


def load_converted(path: Path) -> task_module.Task:
    """The converted file through the package's loader; the cell's keys left out if it does not know them yet."""
    spec = yaml.safe_load(path.read_text())
    if all(key in task_module.TASK_KEYS for key in CELL_KEYS):
        return task_module.load_task(path)
    spec = {k: v for k, v in spec.items() if k not in CELL_KEYS}
    return task_module.task_from_dict(spec, base_dir=path.parent, name=path.stem)


def reference_pose(xyz_m, quat_xyzw) -> pin.SE3:
    x, y, z, w = quat_xyzw
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.array(xyz_m, dtype=float))


def box_corners(center, rotation: np.ndarray, size) -> np.ndarray:
    """The 8 corners, in the order (+-x, +-y, +-z) of the box's own axes, shape (8, 3) [m]."""
    half = 0.5 * np.asarray(size, dtype=float)
    signs = [(sx, sy, sz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    return np.array([np.asarray(center, float) + rotation @ (np.array(s) * half) for s in signs])


def quaternion_matrix(q_xyzw) -> np.ndarray:
    """The rotation of a unit quaternion, written out (not pin's), for the corner reference."""
    x, y, z, w = np.asarray(q_xyzw, float) / np.linalg.norm(q_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaml_box_corners(entry) -> np.ndarray:
    box = entry["box"]
    R = pin.rpy.rpyToMatrix(*np.deg2rad(box.get("wpr", [0, 0, 0])))
    return box_corners(np.array(box["xyz"]) / 1000, R, np.array(box["size"]) / 1000)


@pytest.fixture(scope="module")
def converted(ur10, tmp_path_factory):
    """Every task converted once with the real UR10: (json dict, yaml path)."""
    folder = tmp_path_factory.mktemp("cobra")
    out = {}
    for path in TASKS:
        target = folder / f"{path.stem}.yaml"
        import_cobra(path, ur10, target)
        out[path.stem] = (json.loads(path.read_text()), target)
    return out


@pytest.mark.parametrize("name", [p.stem for p in TASKS])
def test_goals_are_the_poses_of_the_loaded_task(name, converted, same_ur10):
    data, path = converted[name]
    task = load_converted(path)
    assert len(task.poses) == len(data["goals"])
    for goal, T in zip(data["goals"], task.poses, strict=True):
        ref = reference_pose(goal["xyz_m"], goal["quat_xyzw"])
        assert np.linalg.norm(T.translation - ref.translation) < TOL_M
        assert np.linalg.norm(pin.log3(ref.rotation.T @ T.rotation)) < TOL_RAD


@pytest.mark.parametrize("name", [p.stem for p in TASKS])
def test_base_region_is_the_bounds(name, converted, same_ur10):
    data, path = converted[name]
    task = load_converted(path)
    region = data["base_region"]
    assert region["rotation"].startswith("unconstrained")  # all five: "Any base rotation"
    assert task.free == ("x", "y", "z", "w", "p", "r")
    for dof in "xyz":
        np.testing.assert_allclose(task.bounds[dof], region[dof], rtol=0, atol=1e-12)
    # w, r in [-pi, pi] and p in [-pi/2, pi/2] reach every rotation once (R = Rz(r) Ry(p) Rx(w))
    np.testing.assert_allclose([task.bounds[d] for d in "wpr"], [[-math.pi, math.pi], [-math.pi / 2, math.pi / 2],
                                                                  [-math.pi, math.pi]], atol=1e-15)  # fmt: skip
    assert task.base.isIdentity() and not task.cycle and task.branch == "auto"
    spec = yaml.safe_load(path.read_text())
    assert spec["collision"] == {"self": True}


@pytest.mark.parametrize("name", [p.stem for p in TASKS])
def test_box_corners(name, converted):
    data, path = converted[name]
    boxes = [o for o in data["obstacles"] if o["type"] == "box"]
    spec = yaml.safe_load(path.read_text())
    entries = [e for e in spec["obstacles"] if "box" in e]
    assert [e["name"] for e in entries] == [o["id"] for o in boxes]
    for o, entry in zip(boxes, entries, strict=True):
        ref = box_corners(o["center_xyz"], quaternion_matrix(o["quat_xyzw"]), o["size_xyz"])
        np.testing.assert_allclose(yaml_box_corners(entry), ref, rtol=0, atol=TOL_M)
    if all(key in task_module.TASK_KEYS for key in CELL_KEYS):  # the loader's obstacles, once it has them
        from robot_placement.obstacles import parse_obstacles

        loaded = [ob for ob in parse_obstacles(spec["obstacles"], path.parent) if ob.kind == "box"]
        for o, ob in zip(boxes, loaded, strict=True):
            corners = box_corners(ob.placement.translation, ob.placement.rotation, ob.size)
            ref = box_corners(o["center_xyz"], quaternion_matrix(o["quat_xyzw"]), o["size_xyz"])
            np.testing.assert_allclose(corners, ref, rtol=0, atol=TOL_M)


def test_oven_boxes_fill_neighbouring_cells(converted):
    """The oven's boxes sit on a 0.25 m grid with 0.25 m sides: full side lengths, so neighbours touch, not overlap."""
    _, path = converted["bpo24_edge_oven_hard_6"]
    corners = [yaml_box_corners(e) for e in yaml.safe_load(path.read_text())["obstacles"]]
    a, b = corners[0], corners[1]  # centres (-1.0, 0.75, 0.25) and (-1.25, 0.75, 0.25)
    assert a[:, 0].min() == pytest.approx(b[:, 0].max(), abs=1e-12)  # the shared face at x = -1.125 m
    assert a[:, 0].min() == pytest.approx(-1.125, abs=1e-12)


def test_rotated_box_and_unnormalized_quaternion(tmp_path, same_ur10):
    """A box turned 45 deg about z (a quaternion of norm 2): its x extent is (a + b) / sqrt(2) for half sides a, b."""
    s = math.sin(math.pi / 8)
    c = math.cos(math.pi / 8)
    box = {"id": "b", "type": "box", "size_xyz": [0.2, 0.4, 0.6], "center_xyz": [1, 2, 3]}
    box["quat_xyzw"] = [0, 0, 2 * s, 2 * c]
    data = {
        "name": "turned",
        "goals": [
            {"xyz_m": [0.5, 0.1, 0.4], "quat_xyzw": [0, 2, 0, 0]},
            {"xyz_m": [0.6, 0, 0.3], "quat_xyzw": [0, 1, 0, 0]},
        ],
        "obstacles": [box],
        "base_region": {"x": [-0.5, 0.5], "y": [-0.5, 0.5], "z": [0, 0.2], "rotation": "fixed"},
        "goal_order": "ordered",
    }
    src = tmp_path / "turned.json"
    src.write_text(json.dumps(data))
    out = tmp_path / "turned.yaml"
    import_cobra(src, "ur10", out)
    spec = yaml.safe_load(out.read_text())
    corners = yaml_box_corners(spec["obstacles"][0])
    extent = (0.1 + 0.2) / math.sqrt(2)
    np.testing.assert_allclose([corners[:, 0].min(), corners[:, 0].max()], [1 - extent, 1 + extent], atol=1e-12)
    np.testing.assert_allclose([corners[:, 2].min(), corners[:, 2].max()], [2.7, 3.3], atol=1e-12)
    assert spec["obstacles"][0]["box"]["wpr"] == pytest.approx([0, 0, 45], abs=1e-9)
    task = load_converted(out)
    assert task.free == ("x", "y", "z")  # a fixed rotation: no w, p, r
    assert task.bounds["z"] == pytest.approx((0.0, 0.2), abs=1e-15)
    ref = reference_pose([0.5, 0.1, 0.4], [0, 1, 0, 0])  # 180 deg about y
    assert np.linalg.norm(pin.log3(ref.rotation.T @ task.poses[0].rotation)) < TOL_RAD


def _timor_task(data) -> dict:
    """A Timor task (CoBRA's own JSON) with the digest's goals, boxes and region, built here from the digest."""

    def matrix(xyz, q):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = quaternion_matrix(q), xyz
        return m.tolist()

    region = data["base_region"]
    return {
        "header": {"ID": "test/timor", "tags": ["Any base rotation"]},
        "constraints": [
            {"type": "allGoalsFulfilled"},
            {"type": "collisionFree"},
            {
                "type": "basePlacement",
                "pose": {
                    "nominal": np.eye(4).tolist(),
                    "toleranceProjection": ["x", "y", "z"],
                    "tolerance": [region["x"], region["y"], region["z"]],
                },
            },
        ],
        "obstacles": [
            {
                "ID": o["id"],
                "collision": [
                    {
                        "type": "box",
                        "parameters": dict(zip("xyz", o["size_xyz"], strict=True)),
                        "pose": matrix(o["center_xyz"], o["quat_xyzw"]),
                    }
                ],
            }
            for o in data["obstacles"]
        ]
        + [
            {
                "ID": "post",
                "collision": {
                    "type": "cylinder",
                    "parameters": {"r": 0.05, "z": 1.5},
                    "pose": matrix([0.8, 0.8, 0.75], [0, 0, 0, 1]),
                },
            },
            {
                "ID": "ball",
                "collision": [
                    {"type": "sphere", "parameters": {"r": 0.1}, "pose": matrix([0.3, 0.9, 0.2], [0, 0, 0, 1])}
                ],
            },
        ],
        "goals": [
            {"ID": f"goal-{i}", "type": "reach", "goalPose": {"nominal": matrix(g["xyz_m"], g["quat_xyzw"])}}
            for i, g in enumerate(data["goals"])
        ],
    }


def test_timor_task_form(tmp_path, same_ur10):
    data = json.loads((DATA / "bpo24_whitman2020_5g5o_25.json").read_text())
    src = tmp_path / "timor.json"
    src.write_text(json.dumps(_timor_task(data)))
    out = tmp_path / "timor.yaml"
    import_cobra(src, "ur10", out)
    task = load_converted(out)
    for goal, T in zip(data["goals"], task.poses, strict=True):
        ref = reference_pose(goal["xyz_m"], goal["quat_xyzw"])
        assert np.linalg.norm(T.translation - ref.translation) < TOL_M
        assert np.linalg.norm(pin.log3(ref.rotation.T @ T.rotation)) < TOL_RAD
    assert task.free == ("x", "y", "z", "w", "p", "r")
    np.testing.assert_allclose(task.bounds["x"], [-1, 1], atol=1e-12)
    spec = yaml.safe_load(out.read_text())
    boxes = [e for e in spec["obstacles"] if "box" in e]
    for o, entry in zip(data["obstacles"], boxes, strict=True):
        ref = box_corners(o["center_xyz"], quaternion_matrix(o["quat_xyzw"]), o["size_xyz"])
        np.testing.assert_allclose(yaml_box_corners(entry), ref, rtol=0, atol=TOL_M)
    post, ball = spec["obstacles"][-2:]
    assert post == {
        "name": "post",
        "cylinder": {"radius": 50, "length": 1500, "xyz": [800, 800, 750], "wpr": [0, 0, 0]},
    }
    assert ball == {"name": "ball", "sphere": {"radius": 100, "xyz": [300, 900, 200], "wpr": [0, 0, 0]}}
    assert "goal 1 (goal-0)" in out.read_text()


def test_mesh_obstacle_left_out_then_found(tmp_path, same_ur10, capsys):
    src = DATA / "bpo24_liu2020_mazak_vtc20c_1.json"
    mesh = json.loads(src.read_text())["obstacles"][0]
    out = tmp_path / "mazak.yaml"
    code = main(["import-cobra", str(src), "--robot", "ur10", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0 and "1 left out" in captured.out
    assert captured.err.count("\n") == 1 and "'machine'" in captured.err and "left out" in captured.err
    spec = yaml.safe_load(out.read_text())
    assert spec["obstacles"] == [] and "#  - {name: machine, mesh:" in out.read_text()

    folder = tmp_path / "cad"
    (folder / "assets").mkdir(parents=True)
    (folder / "assets" / "MAZAK_VTC_20C.stl").write_text("solid empty\nendsolid empty\n")
    code = main(["import-cobra", str(src), "--robot", "ur10", "--out", str(out), "--meshes", str(folder)])
    assert code == 0 and capsys.readouterr().err == ""
    (entry,) = yaml.safe_load(out.read_text())["obstacles"]
    assert entry["mesh"]["file"] == "cad/assets/MAZAK_VTC_20C.stl" and entry["mesh"]["scale"] == 0.001
    placement = pin.SE3(pin.rpy.rpyToMatrix(*np.deg2rad(entry["mesh"]["wpr"])), np.array(entry["mesh"]["xyz"]) / 1000)
    np.testing.assert_allclose(placement.homogeneous, mesh["T_world"], atol=1e-12)


def test_stdout_and_options(tmp_path, same_ur10, capsys):
    src = DATA / "bpo24_whitman2020_3g3o_72.json"
    code = main(["import-cobra", str(src), "--robot", "ur10", "--rotation", "yaw", "--accel", "100"])
    out = capsys.readouterr().out
    assert code == 0
    spec = yaml.safe_load(out)
    assert spec["base"]["free"] == ["x", "y", "z", "r"] and spec["time_model"]["accel"] == 100
    assert spec["name"] == "bpo24_whitman2020_3g3o_72" and spec["robot"] == "ur10"
    assert "# task_id: Whitman2020/with_torque/variable_base_xyz_any_rot/3g_3o/72" in out
    assert "# The CoBRA task leaves the goal order free" in out
    code = main(["import-cobra", str(src), "--robot", "ur10", "--order", "free"])
    captured = capsys.readouterr()
    if "order" in task_module.TASK_KEYS:  # the free visiting order, once the loader has it
        assert code == 0 and yaml.safe_load(captured.out)["order"] == "free"
    else:
        assert code == 2 and "no order key" in captured.err


def _bad(tmp_path, content, name="bad.json"):
    p = tmp_path / name
    p.write_text(content if isinstance(content, str) else json.dumps(content))
    return str(p)


GOOD_GOAL = {"xyz_m": [0.5, 0, 0.5], "quat_xyzw": [0, 0, 0, 1]}
ZERO_QUATERNION = {"xyz_m": [0, 0, 0], "quat_xyzw": [0, 0, 0, 0]}


@pytest.mark.parametrize(
    "content, robot, words",
    [
        ([1, 2, 3], "ur10", "not a CoBRA task"),
        ({"name": "x", "poses": []}, "ur10", "not a CoBRA task"),
        ("robot: ur10\nposes: []\n", "ur10", "is not JSON"),
        ({"name": "x", "goals": [{"xyz": [0, 0, 0]}, GOOD_GOAL]}, "ur10", "not a CoBRA task"),
        ({"name": "x", "goals": [GOOD_GOAL]}, "ur10", "1 goal(s)"),
        ({"name": "x", "goals": []}, "ur10", "0 goal(s)"),
        ({"name": "x", "goals": [GOOD_GOAL, ZERO_QUATERNION]}, "ur10", "goals[1].quat_xyzw"),
        ('{"goals": [{"xyz_m": [NaN, 0, 0], "quat_xyzw": [0, 0, 0, 1]}, {}]}', "ur10", "NaN is not a number"),
        ({"goals": [GOOD_GOAL, GOOD_GOAL], "obstacles": [{"id": "z", "type": "box", "size_xyz": [0, 1, 1],
                                                          "center_xyz": [0, 0, 0]}]}, "ur10", "must be positive"),
        ({"goals": [GOOD_GOAL, GOOD_GOAL]}, "no_such_robot", "no_such_robot"),
        ({"goals": [GOOD_GOAL, GOOD_GOAL]}, "planar2", "planar"),
    ],
)  # fmt: skip
def test_bad_input_one_line_exit_2(tmp_path, capsys, content, robot, words):
    code = main(["import-cobra", _bad(tmp_path, content), "--robot", robot])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("robot-placement: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert words in err


def test_zero_quaternion_names_its_norm(tmp_path):
    path = _bad(tmp_path, {"goals": [GOOD_GOAL, {"xyz_m": [0, 0, 0], "quat_xyzw": [0, 0, 0, 0]}]})
    with pytest.raises(CobraError, match=r"norm 0; a rotation quaternion needs a norm > 0"):
        read_cobra(path)


def test_missing_file_and_unknown_option(tmp_path, capsys):
    assert main(["import-cobra", str(tmp_path / "none.json"), "--robot", "ur10"]) == 2
    assert "cannot read CoBRA task" in capsys.readouterr().err
    assert main(["import-cobra", str(TASKS[0]), "--robot", "ur10", "--rotation", "sideways"]) == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore::robot_placement.exceptions.MeshNotFoundWarning")  # no visual meshes shipped
def test_urdf_robot_path_is_relative_to_the_task_file(tmp_path, monkeypatch, capsys):
    """``--robot`` as a .urdf path from the working folder names the same file from the task file's folder."""
    from robot_placement.robot.data_file import data_dir

    urdf = (data_dir() / "abb_irb2400.urdf").resolve()
    monkeypatch.chdir(urdf.parent)
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "irb.yaml"
    src = DATA / "bpo24_whitman2020_3g3o_72.json"
    code = main(["import-cobra", str(src), "--robot", urdf.name, "--accel", "100", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    spec = yaml.safe_load(out.read_text())
    assert (out.parent / spec["robot"]).resolve() == urdf
    task = load_converted(out)
    assert task.robot.nv == 6 and len(task.poses) == 3


def test_no_obstacles_keeps_the_cell_as_comments(tmp_path, same_ur10, capsys):
    """--no-obstacles: the same task without the cell's keys; un-commenting its lines gives the full file back."""
    src = DATA / "bpo24_whitman2020_3g3o_72.json"
    full, bare = tmp_path / "full.yaml", tmp_path / "bare.yaml"
    assert main(["import-cobra", str(src), "--robot", "ur10", "--out", str(full)]) == 0
    assert main(["import-cobra", str(src), "--robot", "ur10", "--out", str(bare), "--no-obstacles"]) == 0
    assert "3 obstacles as comments" in capsys.readouterr().out
    spec = yaml.safe_load(bare.read_text())
    assert not set(CELL_KEYS) & set(spec)
    task = task_module.load_task(bare)  # today's loader reads it as it is
    reference = load_converted(full)
    assert all(a.isApprox(b, 0.0) for a, b in zip(task.poses, reference.poses, strict=True))
    restored = "\n".join(line[2:] if line.startswith(("# obstacles", "#   - ", "# collision")) else line
                         for line in bare.read_text().splitlines())  # fmt: skip
    restored_spec = yaml.safe_load(restored)
    assert {k: restored_spec[k] for k in CELL_KEYS} == {k: yaml.safe_load(full.read_text())[k] for k in CELL_KEYS}
