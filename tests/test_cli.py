"""The command line: JSON contract and bad input (exit 2, one line on stderr)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from robot_placement.cli import main
from robot_placement.paper import task_path

S800 = str(task_path("s800_paper"))
PLANAR = str(task_path("planar2_paper"))


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_evaluate_json(capsys):
    code, out, _ = run(capsys, "evaluate", S800, "--json", "--gradient")
    assert code == 0
    d = json.loads(out)
    # the contract: these fields stay; "ik" was added with the closed-form solvers, "poses" with the cell
    assert set(d) == {"time", "branch", "base", "moves", "gradient", "ik", "poses"}
    assert d["ik"] == "opw"
    assert d["time"] == pytest.approx(1.547, abs=0.002)
    assert d["base"] == {"xyz": [0.0, 0.0, 0.0], "wpr": [0.0, 0.0, 0.0]}
    (move,) = d["moves"]
    assert move["limiting_joint"] == 2
    assert len(move["dq"]) == 6 and len(move["joint_times"]) == 6
    assert move["dq"][1] == pytest.approx(47.89, abs=0.1)
    assert set(d["gradient"]) == set("xyzwpr")


def test_evaluate_planar_base_short_form(capsys):
    code, out, _ = run(capsys, "evaluate", PLANAR, "--base", "44.56,5.23", "--json")
    d = json.loads(out)
    assert code == 0 and d["time"] == pytest.approx(1.0804, abs=2e-4)
    assert d["base"]["xyz"] == [44.56, 5.23, 0.0] and d["base"]["wpr"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(d["moves"][0]["dq"], [29.18, 29.18], atol=0.02)


def test_negative_base_values(capsys):
    code, out, _ = run(capsys, "evaluate", PLANAR, "--base", "-10,5", "--json")
    assert code == 0 and json.loads(out)["base"]["xyz"][0] == -10.0


def test_human_readable(capsys):
    code, out, _ = run(capsys, "evaluate", S800, "--base", "0,-160,730,0,0,0", "--gradient")
    assert code == 0 and "task time" in out and "gradient" in out and "J6" in out


def write(tmp_path, text, name="task.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


GOOD = """robot: s800
poses:
  - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}
  - {xyz: [1616, 0, 789], wpr: [160, -90, 19]}
time_model: {kind: paper, accel: 80}
"""


@pytest.mark.parametrize(
    "text, expect",
    [
        ("robot: s800\nposes: [\n", "not valid YAML"),
        (GOOD + "colour: red\n", "unknown task key"),
        (GOOD.replace("s800", "s900"), "unknown robot 's900'"),
        ("tip: flange\n" + GOOD, "no frame 'flange'"),
        (GOOD.replace("accel: 80", "accel: [80, 80]"), "2 values but the robot has 6 joints"),
        (GOOD.replace("1040", ".nan"), "finite"),
        (GOOD.replace("1616, 0, 789", "4000, 0, 789"), "out of reach"),
        (GOOD + "branch: sideways\n", "no branch 'sideways'"),
        (GOOD.replace("accel: 80", "accel: -80"), "> 0"),
        (GOOD.replace("kind: paper", "kind: bogus"), "kind 'bogus' is unknown"),
        ("robot: s800\nposes:\n  - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}\n", "at least 2 poses"),
        ("robot: planar2\nposes: [{xy: [70, 100]}, {xyz: [20, 50, 0]}]\n", "planar pose"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, capsys, text, expect):
    code, out, err = run(capsys, "evaluate", write(tmp_path, text))
    assert code == 2
    assert expect in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_base_and_missing_file(tmp_path, capsys):
    code, _, err = run(capsys, "evaluate", S800, "--base", "1,2,3")
    assert code == 2 and "--base takes 6 values" in err
    code, _, err = run(capsys, "evaluate", S800, "--base", "1,nan")
    assert code == 2 and "non-finite" in err
    code, _, err = run(capsys, "evaluate", str(tmp_path / "missing.yaml"))
    assert code == 2 and "cannot read task file" in err


def test_console_script_bad_option():
    p = subprocess.run(
        [sys.executable, "-m", "robot_placement.cli", "evaluate", S800, "--frobnicate"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "unrecognized arguments" in p.stderr


def test_reproduce_json(capsys):
    code, out, _ = run(capsys, "reproduce", "--json")
    d = json.loads(out)
    assert code == 0 and len(d["evaluations"]) == 5
    for r in d["evaluations"]:
        assert abs(r["time_error_pct"]) < 0.3
    rows = {r["case"]: r for r in d["optimizations"]}
    s800 = rows["S-800, free x y z"]
    assert 1.08 <= s800["paper"]["time"] <= 1.16
    assert s800["global"]["time"] <= 0.990 and s800["minimax"]["time"] <= s800["paper"]["time"]
    assert rows["2-link, amax (100,100)"]["minimax"]["time"] <= 0.745
    assert rows["2-link, amax (50,100)"]["minimax"]["time"] <= 0.910


def test_optimize_json(capsys):
    code, out, _ = run(capsys, "optimize", S800, "--json")
    d = json.loads(out)
    assert code == 0
    assert {"method", "initial", "optimal", "improvement_pct", "iterations", "evaluations", "wall_time_s"} <= set(d)
    # the default method is auto (issue 21): global when the task has bounds, as the S-800 task has
    assert d["method"] == "global" and d["requested_method"] == "auto" and d["optimal"]["time"] < d["initial"]["time"]
    assert d["improvement_pct"] == pytest.approx(100 * (1 - d["optimal"]["time"] / d["initial"]["time"]), abs=1e-4)
    assert isinstance(d["local_optima"], list) and d["local_optima"]


def test_optimize_bad_input(tmp_path, capsys):
    code, _, err = run(capsys, "optimize", S800, "--method", "simplex")
    assert code == 2 and "invalid choice" in err and err.count("\n") == 1
    far = (
        GOOD
        + "base:\n  free: [x, y]\n  bounds: {x: [5000, 6000], y: [5000, 6000]}\n  initial: {xyz: [5500, 5500, 0]}\n"
    )
    code, _, err = run(capsys, "optimize", write(tmp_path, far), "--method", "global")
    assert code == 2 and "no base pose" in err and "bounds" in err
    code, _, err = run(capsys, "optimize", write(tmp_path, far), "--method", "minimax")
    assert code == 2 and "initial base does not reach" in err
    code, _, err = run(capsys, "optimize", S800, "--min-manipulability", "-1")
    assert code == 2 and "positive" in err


def test_bad_urdf_through_the_console_script(tmp_path):
    """The URDF parser's own output (C++) must not add lines: one line, exit 2."""
    (tmp_path / "arm.urdf").write_text("this is not xml <robot")
    task = write(tmp_path, GOOD.replace("robot: s800", f"robot: {tmp_path / 'arm.urdf'}"))
    p = subprocess.run([sys.executable, "-m", "robot_placement.cli", "evaluate", task], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "cannot load URDF" in p.stderr, p.stderr


@pytest.mark.parametrize(
    "argv, expect",
    [
        (["optimize", S800, "--method", "global", "--seed", "-1"], "non-negative"),
        (["evaluate", S800, "--base", "1e300,0"], "out of reach"),
        (["map", PLANAR, "--out", "x.txt", "--n", "3"], "use a .png"),
    ],
)
def test_more_bad_input(tmp_path, capsys, monkeypatch, argv, expect):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2 and expect in err and err.count("\n") == 1


def test_the_command_line_names_every_optimizer():
    from robot_placement import cli
    from robot_placement.optimize import METHODS

    assert cli.METHODS == METHODS
