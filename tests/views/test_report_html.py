"""The HTML report: its content, `robot-placement report`, and the page in a real browser."""

import base64
import re

import pytest

import robot_placement as rp
from robot_placement.cli import main
from robot_placement.optimize import optimize
from robot_placement.paper import task_path

from .. import browser


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The report of the planar task through the command line (maps at a coarse grid to stay quick)."""
    out = tmp_path_factory.mktemp("report")
    assert main(["report", str(task_path("planar2_paper")), "--out", str(out), "--n", "31"]) == 0
    return out / "index.html"


def test_report_content(report, capsys):
    text = report.read_text()
    task = rp.load_task(task_path("planar2_paper"))
    result = optimize(task)  # the report runs the default method, auto (issue 21)
    assert f"{result.initial.time:.4f} s" in text and f"{result.optimal.time:.4f} s" in text
    assert f"{result.improvement_pct:.1f} % faster" in text
    assert f"robot_placement {rp.__version__}" in text and "robot-placement report" in text
    assert text.count("<table") >= 4  # poses, bases, moves at the initial and the optimal base
    assert 'class="limit"' in text  # the limiting joint highlighted
    images = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == 5  # time map, limiting-joint map, joint times, convergence, robustness map
    assert "<h2>Robustness</h2>" in text
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    assert "<iframe srcdoc=" in text and "MeshCat.Viewer" in text  # the 3D view embedded
    assert 'src="http' not in text and "<script src=" not in text  # self-contained
    assert f"{result.evaluations} evaluations" in text


def test_report_bad_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["report", str(task_path("planar2_paper")), "--out", str(blocker / "sub"), "--n", "5"]) == 2
    assert "cannot write the report" in capsys.readouterr().err


def test_report_in_browser(report, tmp_path):
    browser.chromium()
    proc = browser.run(report, tmp_path / "profile", "--enable-logging=stderr", "--v=0", "--dump-dom",
                       budget_ms=3000)  # fmt: skip
    errors = [line for line in proc.stderr.splitlines() if "Uncaught" in line or "ERROR:CONSOLE" in line]
    assert errors == [], errors
    dom = proc.stdout
    assert dom.count("<table") >= 4 and dom.count("<tr") >= 8
    assert len(re.findall(r'<img src="data:image/png;base64,', dom)) == 5  # the four figures and the robustness map
    assert "<iframe" in dom and "3D view" in dom
