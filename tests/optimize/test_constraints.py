"""Minimax's constraint groups: every group's Jacobian against finite differences of its own rows.

The rows are evaluated on one smooth piece (each pose's IK solution continued from the start,
:class:`robot_placement.optimize.pieces.Continuation`), so that the differences see one branch
and one wrap; the scaled move times s are varied as well as the free base DOFs.
"""

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.optimize.constraints import (
    ControllerLimits,
    Layout,
    ManipulabilityMargin,
    TimeEpigraph,
    UrdfLimits,
    groups_of,
    stack,
)
from robot_placement.optimize.pieces import TIME_UNIT, Continuation
from robot_placement.optimize.problem import Problem
from robot_placement.paper import task_path
from robot_placement.poses import vector_from_pose

from ..conftest import assert_jacobian

# tasks with every group present: the S-800's controller map couples J2/J3 (URDF limits bind),
# the UR5's joints are +-360 deg (the controller limits are the URDF's)
TASKS = [("s800_paper", np.array([0.12, -0.2, 0.3])), ("ur5_cycle", np.array([0.05, -0.08]))]


@pytest.mark.parametrize(("name", "z"), TASKS)
def test_every_group_jacobian_matches_finite_differences(name, z):
    task = rp.load_task(task_path(name))
    prob = Problem(task, vector_from_pose(task.base), None)
    ev = prob.evaluate(z, task.branch if task.branch != "auto" else "auto", gradient=True)
    piece = Continuation(prob, ev)
    moves = task.moves
    layout = Layout(prob.free, np.array([i for i, _ in moves]), np.array([j for _, j in moves]), len(task.poses))
    unit_model = task.time_model.normalized()
    theta_u = TIME_UNIT * 2.0
    margin = 0.5 * ev.time  # any value: the rows' derivative does not depend on it
    groups = groups_of(layout, task.robot, unit_model, theta_u, prob.guard)
    kinds = {type(g) for g in groups}
    assert {TimeEpigraph, ControllerLimits, ManipulabilityMargin} <= kinds
    if name == "s800_paper":
        assert UrdfLimits in kinds  # the coupled controller map makes the URDF's limits bind
    groups.append(ManipulabilityMargin(layout, task.robot, margin))
    k = layout.k
    s = np.linspace(0.3, 0.6, layout.n_moves)
    x = np.concatenate([z, s])
    for g in groups:
        rows = g.rows(piece.evaluate(z), s)
        assert rows.c.shape == (g.size,) and rows.J.shape == (g.size, k + layout.n_moves)
        assert_jacobian(lambda xx, g=g: g.rows(piece.evaluate(xx[:k]), xx[k:]).c, rows.J, x, rel=1e-5)
    both = stack(groups, piece.evaluate(z), s)
    assert both.c.shape == (sum(g.size for g in groups),)
