"""Unit slips and scale hints in the command line's messages (issue 21).

References: the UR10's DH constants (shoulder height d1 = 127.3 mm, upper arm a2 = 612 mm, forearm
a3 = 572.3 mm, wrist d4 d5 d6) and the planar arm's closed form manipulability l1 l2 |sin q2|.
"""

import re

import numpy as np
import pytest

from robot_placement.cli import main
from robot_placement.paper import task_path

UR10_TASK = """\
robot: ur10
tip: tool0
poses:
  - {{xyz: [{a}], wpr: [{w1}]}}
  - {{xyz: [{b}], wpr: [{w2}]}}
time_model: {{kind: paper, accel: [90, 90, 120, 180, 180, 180]}}
"""


def _run(capsys, tmp_path, text, *argv):
    path = tmp_path / "task.yaml"
    path.write_text(text)
    code = main([argv[0], str(path), *argv[1:]])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_radians_are_flagged(capsys, tmp_path):
    text = UR10_TASK.format(a="600, -600, 300", b="600, 600, 300", w1="3.14159, 0, 0", w2="3.14159, 0, 1.5708")
    code, out, err = _run(capsys, tmp_path, text, "evaluate")
    assert code == 0 and "task time" in out  # it evaluates, and says why the answer may be wrong
    [line] = err.strip().splitlines()
    assert line.startswith("robot-placement: warning: poses:") and "look like radians" in line and "degrees" in line
    degrees = UR10_TASK.format(a="600, -600, 300", b="600, 600, 300", w1="180, 0, 0", w2="180, 0, 90")
    code, _, err = _run(capsys, tmp_path, degrees, "evaluate")
    assert code == 0 and err == ""  # whole degrees are not radians
    small = UR10_TASK.format(a="600, -600, 300", b="600, 600, 300", w1="2.5, 0, 0", w2="0, 0, 1")
    assert _run(capsys, tmp_path, small, "evaluate")[2].count("look like radians") == 1  # all within +-3.2


def test_metres_are_flagged_and_the_unreachable_pose_is_quoted(capsys, tmp_path):
    text = UR10_TASK.format(a="0.6, -0.6, 0.3", b="0.6, 0.6, 0.3", w1="180, 0, 0", w2="180, 0, 90")
    code, _, err = _run(capsys, tmp_path, text, "evaluate")
    warning, error = err.strip().splitlines()
    assert "look like metres" in warning and "mm" in warning
    assert code == 2 and "pose 1 is out of reach" in error and "(0.6, -0.6, 0.3) mm" in error
    distance, reach = (
        float(v) for v in re.search(r"(\d+) mm from the shoulder; the arm reaches about (\d+) mm", error).groups()
    )
    # the shoulder is d1 above the base on joint 1's axis: the pose (at the base's origin) is d1 away
    assert distance == pytest.approx(np.linalg.norm([0.6, -0.6, 0.3 - 127.3]), abs=1.0)
    # the tip reaches at least a2 + a3 from the shoulder, at most a2 + a3 + d4 + d5 + d6 (every offset in line)
    assert 612.0 + 572.3 <= reach <= 612.0 + 572.3 + 163.9 + 115.7 + 92.2


def test_far_pose_distance(capsys):
    code = main(["evaluate", str(task_path("ur10_ceiling")), "--base", "3000,0,2000,180,0,0"])
    err = capsys.readouterr().err
    assert code == 2
    d = float(re.search(r"(\d+) mm from the shoulder", err).group(1))
    # pose 1 of the task, (805.934, -467.798, 1721.042) mm, against the shoulder 127.3 mm below the ceiling base
    shoulder = np.array([3000.0, 0.0, 2000.0 - 127.3])
    assert d == pytest.approx(np.linalg.norm(np.array([805.934, -467.798, 1721.042]) - shoulder), abs=1.0)


def test_min_manipulability_states_the_scale(capsys):
    code = main(["optimize", str(task_path("planar2_paper")), "--min-manipulability", "1", "--method", "minimax"])
    err = capsys.readouterr().err
    assert code == 2 and "\n" not in err.strip()
    at, top = (float(v) for v in re.search(r"initial base is ([\d.e-]+), and .* about ([\d.e-]+)", err).groups())
    # the planar arm (l1 = l2 = 0.1 m) at the origin: w = l1 l2 |sin q2|, cos q2 = (r^2 - l1^2 - l2^2) / (2 l1 l2)
    l1 = l2 = 0.1
    w = [
        l1 * l2 * np.sqrt(1 - ((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2)) ** 2)
        for r in (np.hypot(0.07, 0.1), np.hypot(0.02, 0.05))
    ]
    assert at == pytest.approx(min(w), rel=1e-3)
    assert l1 * l2 * 0.95 <= top <= l1 * l2  # the largest manipulability, l1 l2 at q2 = 90 deg, sampled


def test_robot_name_suggestions(capsys, tmp_path):
    text = UR10_TASK.format(a="600, -600, 300", b="600, 600, 300", w1="180, 0, 0", w2="180, 0, 90")
    code, _, err = _run(capsys, tmp_path, text.replace("robot: ur10", "robot: ur_10"), "evaluate")
    assert code == 2 and "did you mean 'ur10'?" in err
    assert len(err) < 400  # a few names, not the 70 of example-robot-data


def test_accelerations_message_names_the_task_key_not_site_packages(capsys, tmp_path):
    text = UR10_TASK.format(a="600, -600, 300", b="600, 600, 300", w1="180, 0, 0", w2="180, 0, 90")
    text = "\n".join(line for line in text.splitlines() if not line.startswith("time_model"))
    code, _, err = _run(capsys, tmp_path, text, "evaluate")
    assert code == 2 and "time_model.accel (deg/s^2)" in err
    assert "site-packages" not in err and "dist-packages" not in err


def test_text_output_units_and_free_gradient(capsys):
    task = str(task_path("ur10_ceiling"))  # free: x, y and the yaw r
    assert main(["evaluate", task, "--gradient"]) == 0
    out = capsys.readouterr().out
    assert "(dq [deg], t_i [s])" in out
    [line] = [s for s in out.splitlines() if s.startswith("gradient")]
    assert [p.split(":")[0] for p in line.split()[1::3]] == ["x", "y", "r"]  # not z, w, p: they do not move
    assert "s/mm" in line and "s/deg" in line


def test_method_has_help_text():
    from robot_placement.cli import build_parser

    parser = build_parser()
    for command in ("optimize", "show", "report"):
        sub = parser._subparsers._group_actions[0].choices[command]
        [action] = [a for a in sub._actions if "--method" in a.option_strings]
        assert action.default == "auto" and "auto" in action.help and "global" in action.help


def test_reproduce_explains_its_tables():
    from robot_placement.cli import REPRODUCE_NOTES
    from robot_placement.paper import CASES, measured_predictions

    text = "\n".join(REPRODUCE_NOTES)
    assert "J5" in text and "other wrist branch" in text and "error % is 100 (fanuc - measured) / measured" in text
    # the explanations are true of the numbers: the paper's S-800 J5 is ours in size, with the other sign ...
    [s800] = [c for c in CASES if c.label == "S-800, base at origin"]
    from robot_placement.paper import evaluate_case

    ours = np.rad2deg(evaluate_case(s800).moves[0].dq[4])
    assert ours == pytest.approx(-s800.dq_deg[4], abs=0.01)
    # ... and error % is the fanuc model against the measurement
    for m in measured_predictions():
        assert m["model_error_pct"] == pytest.approx(100 * (m["model"] - m["measured"]) / m["measured"], rel=1e-9)


def test_shipped_abb_task_does_not_warn_about_meshes(capsys, tmp_path):
    abb = task_path("abb_irb2400_floor")
    assert main(["evaluate", str(abb)]) == 0
    assert capsys.readouterr().err == ""  # visual: false, a kinematics-only task
    # the same task asking for its meshes warns once, naming what is missing
    text = abb.read_text().replace("visual: false", "visual: true")
    (tmp_path / "abb.yaml").write_text(text)
    assert main(["evaluate", str(tmp_path / "abb.yaml")]) == 0
    assert "mesh file(s) not found" in capsys.readouterr().err
    (tmp_path / "bad.yaml").write_text(text.replace("visual: true", "visual: 3"))
    assert main(["evaluate", str(tmp_path / "bad.yaml")]) == 2
    assert "visual must be true or false" in capsys.readouterr().err
