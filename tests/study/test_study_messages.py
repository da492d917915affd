"""A study's words (issue 21): fixes in study terms, '1 task' not '1 tasks', an error column that wraps."""

from robot_placement.cli import main
from robot_placement.study.item import study_terms
from robot_placement.study.spec import COLUMNS
from robot_placement.study.store import index_html


def _cli_error(capsys, tmp_path) -> str:
    """The command line's own message for a task whose initial base reaches nothing (it names --method)."""
    path = tmp_path / "far.yaml"
    path.write_text(
        "robot: s800\nposes:\n  - {xyz: [5000, 0, 0]}\n  - {xyz: [5000, 100, 0]}\nbase:\n  bounds: {x: [0, 10]}\n"
    )
    assert main(["optimize", str(path), "--method", "minimax"]) == 2
    return capsys.readouterr().err


def test_fix_in_study_terms(capsys, tmp_path):
    message = _cli_error(capsys, tmp_path)
    assert "--method global" in message  # the command line's fix ...
    worded = study_terms(message)
    assert "--method" not in worded and "methods: [global]" in worded  # ... and the study's
    assert study_terms("the initial base is outside; give a --base inside the bounds") == (
        "the initial base is outside; move base.initial in the task file inside the bounds"
    )


def _row(task: str, error: str = "") -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(task=task, robot="s800", mount="floor", method="global", status="error" if error else "ok")
    row.update(time_s=None if error else 1.0, error=error)
    return row


def test_index_counts_and_wraps():
    one = index_html([_row("a")])
    assert "1 item over 1 task:" in one
    two = index_html([_row("a"), _row("b", "x" * 300)])
    assert "2 items over 2 tasks:" in two
    style = two.split("<style>")[1].split("</style>")[0]
    rule = style.split("td.err{")[1].split("}")[0]
    assert "white-space:normal" in rule and "overflow-wrap:anywhere" in rule and "max-width" in rule
