"""Placement studies on Dask (robot_placement.study) and maps on a client (maps.time_map, maps3d)."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import robot_placement as rp  # noqa: E402
from robot_placement import study as st  # noqa: E402
from robot_placement.cli import main  # noqa: E402
from robot_placement.maps import time_map  # noqa: E402
from robot_placement.maps3d import time_map_3d  # noqa: E402
from robot_placement.paper import task_path  # noqa: E402
from robot_placement.parallel import single_blas_thread  # noqa: E402
from robot_placement.poses import pose_from_vector, pose_to_mm_deg, vector_from_pose  # noqa: E402

distributed = pytest.importorskip("distributed")

DATA = Path(__file__).resolve().parents[1] / "data" / "study"
TASKS = DATA / "tasks"


@pytest.fixture(scope="module")
def client():
    """A 2-worker LocalCluster for the whole module (closed at the end: no stray processes)."""
    from robot_placement.parallel import new_local_cluster

    with new_local_cluster(2) as cluster, distributed.Client(cluster) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


@pytest.fixture(scope="module")
def first_run(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "out"
    result = st.run(DATA / "study.yaml", client=client, out=out, progress=False)
    return result, out


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_study_equals_serial_optimize(first_run):
    result, _ = first_run
    study = st.load_study(DATA / "study.yaml")
    items = study.items()
    assert len(items) == len(result.rows) == 12  # 3 tasks x 2 robots x 2 mounts x 1 method
    assert result.computed == 12 and result.skipped == 0 and result.done + result.error == 12
    assert result.done >= 8
    worst_t = worst_b = 0.0
    for item, row in zip(items, result.rows, strict=True):
        assert (row["task"], row["robot"], row["mount"], row["method"]) == (
            item.task,
            item.robot.label,
            item.mount.name,
            item.method,
        )
        try:
            task = st.item_task(item)
            with single_blas_thread():  # as every item runs, here and on the workers
                ref = rp.optimize(task, item.method, seed=item.seed, n_seeds=item.n_seeds)
        except rp.RobotPlacementError as e:
            assert row["status"] == "error" and row["error"] == " ".join(str(e).split())
            continue
        assert row["status"] == "ok", row["error"]
        worst_t = max(worst_t, abs(row["time_s"] - ref.optimal.time))
        xyz, wpr = pose_to_mm_deg(ref.base)
        got = np.array([row[k] for k in ("x_mm", "y_mm", "z_mm")])
        worst_b = max(worst_b, float(np.max(np.abs(got - xyz))))
        assert row["branch"] == ref.branch and row["evaluations"] == ref.evaluations
        assert np.allclose([row[k] for k in ("w_deg", "p_deg", "r_deg")], wpr, atol=1e-9)
    assert worst_t <= 1e-9 and worst_b <= 1e-6, (worst_t, worst_b)


def test_unreachable_mount_is_an_error_row(first_run):
    result, _ = first_run
    errors = [r for r in result.rows if r["status"] == "error"]
    assert errors and all(r["error"] and "\n" not in r["error"] and r["time_s"] is None for r in errors)
    assert any("no base pose" in r["error"] for r in errors)  # e.g. the S-800 under the ceiling over task c


def test_results_csv_and_index(first_run):
    result, out = first_run
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == st.COLUMNS
    assert len(rows) == 13
    for line, row in zip(rows[1:], result.rows, strict=True):
        if row["status"] == "ok":  # floats written in full: read back exactly
            assert float(line[st.COLUMNS.index("time_s")]) == row["time_s"]
            assert float(line[st.COLUMNS.index("x_mm")]) == row["x_mm"]
    assert len(list((out / "items").glob("*.json"))) == 12
    page = (out / "index.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and page.count("class='best'") == 3  # one per task
    assert "<script" not in page and "http" not in page  # self-contained


def test_interrupted_study_rerun_computes_only_missing(client, tmp_path):
    study = _write(
        tmp_path / "s.yaml",
        f"tasks: [{TASKS}/a_s800_paper.yaml, {TASKS}/c_s800_short.yaml]\n"
        "mounts: [floor, free]\nmethods: [minimax, global]\nn_seeds: 16\n",
    )
    out = tmp_path / "out"
    seen = []

    def stop_after_two(row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        st.run(study, client=client, out=out, progress=False, on_item=stop_after_two)
    assert len(list((out / "items").glob("*.json"))) == 2
    assert len((out / "results.csv").read_text().splitlines()) == 3  # written on the way out
    again = st.run(study, client=client, out=out, progress=False)
    assert (again.skipped, again.computed, len(again.rows)) == (2, 6, 8)
    # deleting item files recomputes exactly those, with the same numbers
    victims = sorted((out / "items").glob("*.json"))[:3]
    for p in victims:
        p.unlink()
    third = st.run(study, client=client, out=out, progress=False)
    assert (third.skipped, third.computed) == (5, 3)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in again.rows]
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in third.rows] == strip
    assert not list((out / "items").glob(".*.tmp"))


def test_bad_task_file_gives_one_error_row(client, tmp_path):
    study = _write(
        tmp_path / "s.yaml",
        f"tasks: [{TASKS}/a_s800_paper.yaml, {DATA}/bad_task.yaml, {TASKS}/c_s800_short.yaml]\nmethods: [minimax]\n",
    )
    result = st.run(study, client=client, progress=False)
    assert [r["status"] for r in result.rows] == ["ok", "error", "ok"]
    assert "unknown task key(s) ['speed']" in result.rows[1]["error"]
    assert (result.done, result.error, result.out) == (2, 1, None)


def test_worker_killed_mid_study_loses_no_item(client, tmp_path):
    import dask

    assert dask.config.get("distributed.scheduler.allowed-failures") >= 1
    study = _write(
        tmp_path / "s.yaml",
        f"tasks: [{TASKS}/a_s800_paper.yaml, {TASKS}/c_s800_short.yaml, {TASKS}/b_ur5_cycle.yaml]\n"
        "robots: [s800]\nmounts: [floor, free]\nmethods: [global]\nn_seeds: 32\n",
    )
    killed = []
    pids = client.run(os.getpid)  # worker address -> process id

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys and w in pids]
        if busy:
            killed.append(busy[0])
            os.kill(pids[busy[0]], signal.SIGKILL)  # the worker dies while its item runs

    result = st.run(study, client=client, out=tmp_path / "out", progress=False, on_item=kill_a_busy_worker)
    assert killed, "no worker was busy after the first item"
    assert len(result.rows) == 6 and result.computed == 6
    assert all(r["status"] == "ok" for r in result.rows), [r["error"] for r in result.rows]
    # the same numbers as in this process
    study_obj = st.load_study(study)
    for item, row in zip(study_obj.items()[:2], result.rows[:2], strict=True):
        with single_blas_thread():
            ref = rp.optimize(st.item_task(item), item.method, seed=item.seed, n_seeds=item.n_seeds)
        assert row["time_s"] == ref.optimal.time
    client.wait_for_workers(2, timeout=60)  # the nanny restarted the killed worker


def test_study_file_errors_are_one_line_fix_its(tmp_path):
    cases = {
        "tasks: [x.yaml]\nspeed: 1\n": "unknown study key(s) ['speed']",
        "robots: [s800]\n": "has no tasks",
        "tasks: [nothing/*.yaml]\n": "matches no file",
        "tasks: [x.yaml]\nmounts: [roof]\n": "'roof' is not a mount preset",
        "tasks: [x.yaml]\nmounts: [{initial: {xyz: [0, 0, 0]}}]\n": "needs a name",
        "tasks: [x.yaml]\nmounts: [{name: m, height: 3}]\n": "unknown key(s) ['height']",
        "tasks: [x.yaml]\nrobots: [{robot: ur5, accel: 0}]\n": "accelerations > 0",
        "tasks: [x.yaml]\nrobots: [{robot: ur5, speed: 1}]\n": "unknown key(s) ['speed']",
        "tasks: [x.yaml]\nmethods: [fast]\n": "methods must list",
        "tasks: [x.yaml]\nseed: -1\n": "seed must be a whole number >= 0",
        "tasks: [x.yaml]\nn_seeds: true\n": "n_seeds must be a whole number >= 1",
        "tasks: 5\n": "tasks must be a list",
        "- a\n- b\n": "must be a YAML mapping",
    }
    for text, expected in cases.items():
        with pytest.raises(rp.TaskError) as e:
            st.load_study(_write(tmp_path / "s.yaml", text))
        assert expected in str(e.value) and "\n" not in str(e.value), (text, str(e.value))


def test_mount_presets(tmp_path):
    from robot_placement.mounts import MOUNTS

    task = rp.load_task(task_path("s800_paper"))
    spec_base = {"free": ["x", "y", "z"]}
    assert st.mounted_task(task, spec_base, "floor") is task  # the task's own free and bounds
    floor = st.mounted_task(task, {}, "floor")
    assert floor.free == MOUNTS["floor"].free and floor.bounds["r"] == pytest.approx((-np.pi, np.pi))
    wall = st.mounted_task(task, spec_base, "wall")
    assert np.allclose(wall.base.rotation[:, 2], [0, -1, 0])  # z axis horizontal, towards the poses
    assert wall.base.translation[1] == pytest.approx(1.0)  # on the wall y = the task's upper bound
    ceiling = st.mounted_task(task, spec_base, "ceiling")
    assert np.allclose(ceiling.base.rotation[:, 2], [0, 0, -1]) and ceiling.base.translation[2] == pytest.approx(1.0)
    free = st.mounted_task(task, spec_base, "free")
    assert free.free == ("x", "y", "z", "w", "p", "r") and free.bounds["w"] == pytest.approx((-np.pi, np.pi))
    planar = rp.load_task(task_path("planar2_paper"))
    with pytest.raises(rp.TaskError, match="planar robot"):
        st.mounted_task(planar, {}, "wall")
    assert st.mounted_task(planar, {}, "free").free == ("x", "y", "r")


def test_time_map_on_a_client_equals_the_single_process_map(client):
    for name, n in (("planar2_paper", 81), ("s800_paper", 61), ("ur5_cycle", 31)):
        task = rp.load_task(task_path(name))
        a = time_map(task, n=n)
        b = time_map(task, n=n, client=client)
        assert np.array_equal(a.times, b.times) and a.branch == b.branch, name


def test_time_map_3d_slices_are_2d_maps(client):
    task = rp.load_task(task_path("s800_paper"))
    m = time_map_3d(task, ("x", "y", "z"), n=9)
    d = time_map_3d(task, ("x", "y", "z"), n=9, client=client)
    assert np.array_equal(m.times, d.times) and m.times.shape == (9, 9, 9) and m.reachable.any()
    for k in (0, 4, 8):
        x0 = vector_from_pose(task.base)
        x0[2] = m.values[2][k]
        ref = time_map(task, ("x", "y"), n=9, base=pose_from_vector(x0), branch=m.branch)
        assert np.array_equal(m.times[k], ref.times)
        assert np.array_equal(m.slice(k).times, ref.times)


def test_cli_study_and_bad_study_file(client, tmp_path, capsys):
    study = _write(tmp_path / "s.yaml", f"tasks: [{TASKS}/a_s800_paper.yaml]\nmethods: [minimax]\n")
    out = tmp_path / "out"
    code = main(["study", str(study), "--out", str(out), "--scheduler", client.scheduler_info()["address"]])
    assert code == 0 and (out / "results.csv").is_file() and (out / "index.html").is_file()
    assert "1 ok, 0 error" in capsys.readouterr().out
    bad = _write(tmp_path / "bad.yaml", "tasks: [x.yaml]\nrobot: s800\n")
    code = main(["study", str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown study key(s) ['robot']" in err


def test_cli_study_on_its_own_local_cluster(tmp_path, capsys):
    psutil = pytest.importorskip("psutil")
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    study = _write(tmp_path / "s.yaml", f"tasks: [{task_path('planar2_paper')}]\nmethods: [minimax]\n")
    code = main(["study", str(study), "--out", str(tmp_path / "out"), "--workers", "1"])
    assert code == 0 and "1 ok" in capsys.readouterr().out
    row = json.loads(next((tmp_path / "out" / "items").glob("*.json")).read_text())["row"]
    assert row["status"] == "ok" and row["robot"] == "planar2"
    left = [p for p in psutil.Process().children(recursive=True) if p.pid not in before and p.is_running()]
    for p in left:  # the cluster's processes end when it closes
        p.wait(timeout=10)


def test_cli_map_3d_writes_npz_and_slices(tmp_path, capsys):
    out = tmp_path / "m.png"
    code = main(["map", str(task_path("s800_paper")), "--axes", "x,y,z", "--n", "5", "--out", str(out)])
    assert code == 0 and out.read_bytes()[:4] == b"\x89PNG"
    data = np.load(tmp_path / "m.npz")
    assert data["times"].shape == (5, 5, 5) and list(data["axes"]) == ["x", "y", "z"]
    assert data["x"][0] == pytest.approx(-1000.0) and data["z"][-1] == pytest.approx(1000.0)  # mm
    assert "5x5x5 grid" in capsys.readouterr().out


def test_import_does_not_load_dask():
    code = "import robot_placement, robot_placement.maps, sys; print('dask' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_example_study_parses():
    study = st.load_study(Path(st.__file__).parents[1] / "studies" / "example.yaml")
    assert len(study.items()) == 2 * 2 * 5 and study.mounts[-1].name == "pedestal"


def test_dataframe(first_run):
    pd = pytest.importorskip("pandas")
    df = first_run[0].dataframe
    assert isinstance(df, pd.DataFrame) and list(df.columns) == list(st.COLUMNS)


def test_copy_of_out_folder_is_reused(first_run, client, tmp_path):
    _, out = first_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    again = st.run(DATA / "study.yaml", client=client, out=copy, progress=False)
    assert (again.skipped, again.computed) == (12, 0)
