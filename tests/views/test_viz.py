"""The 3D view: keyframes, the trajectory profile, DAE and mesh-less robots, the exported HTML in a browser."""

import os
import subprocess
import sys
import uuid

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.optimize import optimize
from robot_placement.paper import task_path
from robot_placement.trajectory import bang_bang, joint_trajectory, task_trajectory

from .. import browser


@pytest.fixture(scope="module")
def s800_result():
    task = rp.load_task(task_path("s800_paper"))
    return task, optimize(task, "minimax")


@pytest.fixture(scope="module")
def scene(s800_result, tmp_path_factory):
    """One viewer (one meshcat server) with the animation sent, and its exported page."""
    from robot_placement.viz import PlacementViewer

    task, result = s800_result
    with PlacementViewer(task) as viewer:
        frames = viewer.animate(result)
        page = viewer.export_html(tmp_path_factory.mktemp("view") / "view.html")
        yield task, result, viewer, frames, page


def test_import_does_not_start_meshcat():
    code = "import robot_placement, sys; print('meshcat' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_bang_bang_profile():
    tau = np.linspace(0, 1, 201)
    s = bang_bang(tau)
    assert s[0] == 0 and s[-1] == 1 and bang_bang(0.5) == 0.5
    assert np.all(np.diff(s) >= 0)
    v = np.gradient(s, tau)  # zero speed at both ends, peak 2 at the middle
    assert abs(v[0]) < 0.02 and abs(v[-1]) < 0.02 and abs(v.max() - 2.0) < 0.02
    tm = rp.PaperTimeModel(np.array([2.0, 8.0]))
    q0, q1 = np.array([0.0, 1.0]), np.array([1.0, -1.0])
    T, _, _ = tm.move_time(q1 - q0)
    q = joint_trajectory(tm, q0, q1, T, np.array([0.0, T / 2, T, 2 * T]))
    np.testing.assert_allclose(q[0], q0)
    np.testing.assert_allclose(q[1], (q0 + q1) / 2)  # every joint half way at half time: they end together
    np.testing.assert_allclose(q[2], q1)
    np.testing.assert_allclose(q[3], q1)
    # the limiting joint reaches its acceleration limit: q'' = 4 dq / T^2 = amax for the slowest joint
    limiting = int(np.argmax(tm.joint_times(q1 - q0)))
    assert 4 * abs(q1 - q0)[limiting] / T**2 == pytest.approx(tm.accel[limiting])


def test_keyframes_go_from_initial_to_optimal_base_in_real_time(scene):
    task, result, viewer, frames, _ = scene
    search = [f for f in frames if f.phase == "search"]
    play = [f for f in frames if f.phase == "task"]
    np.testing.assert_allclose(search[0].base.homogeneous, result.initial.base.homogeneous, atol=1e-12)
    np.testing.assert_allclose(search[-1].base.homogeneous, result.optimal.base.homogeneous, atol=1e-12)
    robot = task.robot
    for f in search:  # the tool held on the first pose; the ghost waits at the initial base
        tip = f.base * robot.tip_pose(f.q)
        np.testing.assert_allclose(tip.translation, task.poses[0].translation, atol=1e-8)
        np.testing.assert_allclose(f.ghost_q, result.initial.q[0])
    for f in (play[0], play[-1]):
        np.testing.assert_allclose(f.base.homogeneous, result.optimal.base.homogeneous, atol=1e-12)
    t = np.array([f.t for f in frames])
    assert np.all(np.diff(t) > 0)
    # the task is played in real time: the optimum ends after its task time, the ghost after the initial one
    t_task = np.array([f.t for f in play]) - play[0].t
    q_opt = np.array([f.q for f in play])
    done = np.all(np.abs(q_opt - result.optimal.q[-1]) < 1e-9, axis=1)
    assert t_task[np.argmax(done)] == pytest.approx(result.optimal.time, abs=1 / 30 + 1e-9)
    q_gh = np.array([f.ghost_q for f in play])
    done = np.all(np.abs(q_gh - result.initial.q[-1]) < 1e-9, axis=1)
    assert t_task[np.argmax(done)] == pytest.approx(result.initial.time, abs=1 / 30 + 1e-9)
    tip = play[-1].base * robot.tip_pose(play[-1].q)
    np.testing.assert_allclose(tip.translation, task.poses[-1].translation, atol=1e-8)
    # the frames follow the time model's profile
    q = task_trajectory(task.time_model, result.optimal.q_controller, result.optimal.moves, [result.optimal.time / 2])
    np.testing.assert_allclose(q[0], robot.to_controller((result.optimal.q[0] + result.optimal.q[-1]) / 2), atol=1e-9)


@pytest.mark.filterwarnings("ignore:meshcat.Visualizer does not have the get_image")
def test_dae_meshes_are_sent_as_triangles(ur5):
    from robot_placement.views.viz import _Drawing

    class Recorder:  # stands in for a meshcat.Visualizer: records what is sent
        def __init__(self, sent=None, path=""):
            self.sent, self.path = ([] if sent is None else sent), path
            self.window = self

        def __getitem__(self, path):
            return Recorder(self.sent, f"{self.path}/{path}")

        def set_object(self, obj, material=None):
            self.sent.append((self.path, type(obj).__name__))

        def send(self, command):
            self.sent.append((self.path, type(command).__name__))

        def set_transform(self, matrix):
            pass

        def set_property(self, key, value):
            pass

    vis = Recorder()
    drawing = _Drawing(vis, ur5, "scene/robot")
    assert drawing.meshes and all(o.meshPath == "" for o in drawing.visual_model.geometryObjects)
    assert all(o.meshPath.endswith(".dae") for o in ur5.visual_model.geometryObjects)  # the robot's own is kept
    kinds = {kind for _, kind in vis.sent}
    assert kinds == {"TriangularMeshGeometry"}, kinds
    assert len(vis.sent) == len(ur5.visual_model.geometryObjects)


def test_robot_without_meshes_is_drawn_as_sticks(s800):
    import copy

    from robot_placement.views.viz import _Drawing

    bare = copy.copy(s800)
    bare.visual_model = None
    sent = []

    class Recorder:
        def __getitem__(self, path):
            rec = self

            class Node:
                def set_object(self, obj, material=None):
                    sent.append((path, type(obj).__name__))

                def set_transform(self, matrix):
                    pass

            del rec
            return Node()

    drawing = _Drawing(Recorder(), bare, "scene/robot")
    assert not drawing.meshes
    assert sum(kind == "Cylinder" for _, kind in sent) == bare.nv + 1  # base to J1 .. J6 to the tip
    q = np.deg2rad([10, 20, -30, 40, 50, 60])
    T = drawing.transforms(q)
    f = bare.chain.frames(q)
    link = T["scene/robot/sticks/link_6"]  # the last link: from J6's origin to the tip
    axis = link[:3, 1]
    np.testing.assert_allclose(link[:3, 3] - axis / 2, f.p[-1], atol=1e-12)
    np.testing.assert_allclose(link[:3, 3] + axis / 2, f.tip_p, atol=1e-12)


def test_exported_page_is_self_contained(scene):
    *_, page = scene
    text = page.read_text()
    assert "<script src=" not in text and "MeshCat.Viewer" in text
    assert "set_animation" in text or len(text) > 100_000


def test_browser_shows_robot_and_ghost_and_plays(scene, tmp_path):
    *_, page = scene
    browser.chromium()
    early = browser.screenshot(page, tmp_path / "early.png", 600)  # gliding along the iterates
    late = browser.screenshot(page, tmp_path / "late.png", 4200)  # the task played at both bases
    for img in (early, late):
        assert browser.yellow(img).sum() > 500, f"the robot is not in the picture ({browser.yellow(img).sum()})"
        assert browser.ghost_blue(img).sum() > 100, f"the ghost is not in the picture ({browser.ghost_blue(img).sum()})"
    changed = np.abs(early - late).max(axis=2) > 0.1
    assert changed.sum() > 1000, "the robot did not move between the two screenshots"


def test_show_html_leaves_no_meshcat_server(tmp_path):
    import psutil

    mark = uuid.uuid4().hex
    env = dict(os.environ, ROBOT_PLACEMENT_TEST_MARK=mark)
    out = tmp_path / "view.html"
    cmd = [sys.executable, "-m", "robot_placement.cli", "show", task_path("planar2_paper"), "--html", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 100_000 and "wrote" in proc.stdout

    def marked():
        found = []
        for p in psutil.process_iter(["cmdline"]):
            try:
                if (
                    "meshcat" in " ".join(p.info["cmdline"] or ())
                    and p.environ().get("ROBOT_PLACEMENT_TEST_MARK") == mark
                ):
                    found.append(p.pid)
            except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                pass
        return found

    assert marked() == [], "robot-placement show --html left a meshcat server running"


def test_ghost_is_in_view_from_the_default_camera(scene, tmp_path):
    """Issue 21: the S-800's optimum lies along the old camera's line of sight from the ghost, which hid it.

    The camera now looks across the line between the two bases: the ghost covers several times the
    pixels it did (1977 before, 6638 after on 800 x 600), and the robot is in the picture too.
    """
    *_, page = scene
    browser.chromium()
    img = browser.screenshot(page, tmp_path / "ghost.png", 600)
    assert browser.ghost_blue(img).sum() > 4000, f"the ghost is hidden ({browser.ghost_blue(img).sum()} pixels)"
    assert browser.yellow(img).sum() > 1000


def test_camera_looks_across_the_two_bases():
    from robot_placement.views.viz import camera_side

    default = np.array([0.55, -0.8])
    a, b = rp.pose_from_mm_deg([0, 0, 0]), rp.pose_from_mm_deg([357.1, -423.2, 754.7])
    side = camera_side([a, b], default, 2.0)
    v = b.translation[:2] - a.translation[:2]
    assert abs(np.dot(side, v)) < 1e-12 * np.linalg.norm(v)  # at right angles to the line between the bases
    assert np.linalg.norm(side) == pytest.approx(np.linalg.norm(default)) and np.dot(side, default) > 0
    np.testing.assert_array_equal(camera_side([a], default, 2.0), default)  # one base: the default view


def test_ur10_page_is_at_most_2_5_mb(tmp_path):
    """Issue 21: the UR10's view was 6.9 MB (116,000 triangles sent twice); clustered meshes bring it to about 2 MB."""
    from robot_placement.viz import export_html

    task = rp.load_task(task_path("ur10_ceiling"))
    page = export_html(optimize(task, "minimax"), tmp_path / "ur10.html")
    assert page.stat().st_size <= 2.5e6, f"{page.stat().st_size / 1e6:.2f} MB"
    assert "MeshCat.Viewer" in page.read_text()
