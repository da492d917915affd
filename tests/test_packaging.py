"""A plain wheel ships the URDF models, their data files and the paper's tasks."""

import subprocess
import sys
import zipfile

from .conftest import ROOT


def test_wheel_contains_models(tmp_path):
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path)]
    subprocess.run([*cmd, str(ROOT)], check=True)
    (wheel,) = tmp_path.glob("robot_placement-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("fanuc_s800.urdf", "fanuc_s800.yaml", "planar_2link.urdf", "planar_2link.yaml"):
        assert f"robot_placement/urdf/{f}" in names
    assert "robot_placement/tasks/s800_paper.yaml" in names
    # the console script's module, outside the package (it catches Ctrl-C before the package imports)
    assert "robot_placement_entry.py" in names
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    assert "robot-placement = robot_placement_entry:main" in zipfile.ZipFile(wheel).read(entry_points).decode()
