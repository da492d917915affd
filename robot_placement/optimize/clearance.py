"""Minimax's clearance constraint: at every pose the least distance to the cell above the task's clearance.

``d_p(x_b) - clearance - margin >= 0`` for each pose p, d_p the least distance over the checked pairs of the
configuration the piece continues (:func:`robot_placement.collision.pose_clearance`: coal's nearest points and the
frame Jacobians, the joints following the base through eq. 12). A row per pose (its closest pair may change from
one iterate to the next: the row is a min over smooth pieces, as the time is). ``margin`` is 1e-4 of the arm's
reach, so that an optimum on the boundary is free for the evaluation too. Paths are not rows: a move found to
collide makes the evaluation infeasible, which minimax treats as it treats an unreachable base.
"""

from __future__ import annotations

import numpy as np

from ..collision import pose_clearance
from .constraints import Rows

MARGIN_OF_REACH = 1e-4


class Clearance:
    """``d_p - clearance - margin >= 0`` at every pose p (the least distance of its configuration to the cell)."""

    def __init__(self, layout, cell):
        self.layout, self.cell = layout, cell
        self.level = cell.options.clearance + MARGIN_OF_REACH * cell.robot.chain.reach

    @property
    def size(self) -> int:
        return self.layout.n_poses if self.cell.pairs else 0

    def rows(self, ev, s: np.ndarray) -> Rows:
        L, robot = self.layout, self.cell.robot
        x_b = ev.base_vector
        c, J = [], []
        for p in range(L.n_poses):
            du_dx = robot.C_inv @ ev.joint_jacobians[p]
            pc = pose_clearance(self.cell, x_b, ev.q[p], du_dx)
            c.append(pc.distance - self.level)
            J.append(np.concatenate([pc.gradient[L.free], np.zeros(L.n_moves)]))
        return Rows(np.array(c), np.array(J))
