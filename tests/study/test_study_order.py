"""A study item of a task with order: free (run in this process, as a worker runs it)."""

import robot_placement as rp
from robot_placement.study.item import item_task, run_item
from robot_placement.study.spec import study_from_dict

from ..evaluation.test_free_order import write_task


def test_study_item_optimizes_base_and_order(tmp_path):
    path = write_task(tmp_path / "free.yaml", "order: free\nstart: 1\nbase:\n  free: [x, y]\n")
    study = study_from_dict({"tasks": ["free.yaml"], "methods": ["minimax"]}, base_dir=tmp_path)
    (item,) = study.items()
    task = item_task(item)
    assert task.visit_order is not None and task.visit_order.start == 0
    row, _ = run_item(item)
    assert row["status"] == "ok", row["error"]
    result = rp.optimize(rp.load_task(path), "minimax")
    assert row["time_s"] == result.optimal.time and result.optimal.order[0] == 0
