"""The certificate's cell budget against its arithmetic: a box that never certifies, at 2 to 1000 poses.

certify_box's cells are made to stay undecided (cell_bounds replaced by one that says "split it"
for every cell), so the loop runs to its budget: up to 16 poses the box is split into at most
MAX_CELLS cells (the budget of the shipped tasks, unchanged); above, the cells evaluated (split or
not) times the poses stay within MAX_CELLS x BUDGET_POSES, and at least one cell is evaluated.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from robot_placement import robustness as rb


def _undecided_run(monkeypatch, n_poses: int):
    """(cells evaluated in all, the certificate) of a box whose every cell stays undecided."""
    evaluated = []

    def undecided(prog, centers, h, dofs, **kwargs):
        c = len(centers)
        evaluated.append(c)
        nan = np.full((c, 6), np.nan)
        zero = np.zeros(c, int)
        return rb.CellBounds(np.full(c, np.inf), np.full(c, 2), -np.ones(c), nan, zero, zero, zero, np.ones(c))

    monkeypatch.setattr(rb, "cell_bounds", undecided)
    prog = SimpleNamespace(task=SimpleNamespace(poses=[None] * n_poses), batched=False)
    cert = rb.certify_box(prog, np.zeros(6), np.full(6, 1e-3))
    return sum(evaluated), cert


@pytest.mark.parametrize("n_poses", [2, 5, 16])
def test_short_programs_keep_the_split_budget(monkeypatch, n_poses):
    total, cert = _undecided_run(monkeypatch, n_poses)
    assert cert.cells == rb.MAX_CELLS  # 1, 2, 4, ... 64 cells: split while the next split fits
    assert total == 2 * rb.MAX_CELLS - 1
    assert not cert.certified and not cert.feasible


@pytest.mark.parametrize("n_poses", [17, 100, 300, 1000, 5000])
def test_long_programs_evaluate_a_bounded_work(monkeypatch, n_poses):
    total, cert = _undecided_run(monkeypatch, n_poses)
    assert total >= 1
    assert total * n_poses <= max(rb.MAX_CELLS * rb.BUDGET_POSES, n_poses)
    # and no fewer than the budget allows: one more round of splits would have broken it
    assert (total + 2 * cert.cells) > rb.cell_budget(rb.MAX_CELLS, n_poses)
    assert not cert.certified and not cert.feasible
