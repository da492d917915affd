"""The robot: its model (:mod:`.model`) with the IK solver chosen for it (cached state)."""

from __future__ import annotations

import numpy as np

from ..ik import select_solver
from ..ik.damped import make_seeds
from ..ik.panda import panda_branch_tests
from ..ik.srs import detect_srs
from ..sensitivity import manipulability_index
from .branches import BranchTest
from .model import RobotModel


class Robot(RobotModel):
    """A fixed-base serial arm with its tip frame and its IK solver (cached Pinocchio state).

    The solver (closed form when a family fits, else damped least squares), the damped IK's
    seeds and the reference manipulability are computed on first use and kept.
    See :class:`~robot_placement.robot.model.RobotModel` for the attributes.
    """

    def __init__(self, name, model, tip, *, branch_tests=None, **kwargs):
        if branch_tests is None and model.nv == 7:  # an SRS arm (iiwa, SIA): sin(u2), sin(u4), sin(u6); else none
            branch_tests = _srs_branch_tests(model)
        super().__init__(name, model, tip, branch_tests=branch_tests, **kwargs)
        self._ik = None
        self._seeds: dict[str, np.ndarray] | None = None
        self._w_ref: float | None = None

    @property
    def ik(self):
        """The IK solver chosen for this robot (closed form when a family fits, else damped)."""
        if self._ik is None:
            self._ik = select_solver(self)
        return self._ik

    @property
    def ik_name(self) -> str:
        """``"planar2r"``, ``"opw"``, ``"ur"`` or ``"damped"``."""
        return self.ik.name

    @property
    def ik_note(self) -> str:
        """Why this solver was chosen (for damped: why no closed form fits)."""
        return self.ik.note

    @property
    def seeds(self) -> dict[str, np.ndarray]:
        """Multi-start seeds of the damped IK by branch (read-only arrays), see :func:`ik.damped.make_seeds`."""
        if self._seeds is None:
            self._seeds = make_seeds(self)
        return self._seeds

    @property
    def reference_manipulability(self) -> float:
        """The largest manipulability over the IK seeds: the scale that singularity tests are relative to."""
        if self._w_ref is None:
            self._w_ref = max(manipulability_index(self, u) for g in self.seeds.values() for u in g)
        return self._w_ref


def _srs_branch_tests(model, tip_id: int | None = None) -> tuple:
    """The branch tests of an SRS arm: signs of sin(u_2), sin(u_4), sin(u_6) (Shimizu's GC2, GC4, GC6); those of a
    Panda-like arm (:func:`..ik.panda.panda_branch_tests`); () otherwise.

    For one arm angle the 8 solutions differ in these signs (shoulder ``(u1 + pi, -u2, u3 + pi)``, elbow
    ``(u3 + pi, -u4, u5 + pi)``... as their subproblems' two roots), so a branch is one of them.
    """
    tip_id = model.nframes - 1 if tip_id is None else tip_id
    try:
        detect_srs(model, tip_id)
    except ValueError:
        return panda_branch_tests(model, tip_id)  # a Panda-like arm's tests (ik/panda.py), else ()
    return (
        BranchTest("shoulder", "joint_sign", (2,), None, "sp", "sn"),
        BranchTest("elbow", "joint_sign", (4,), None, "ep", "en"),
        BranchTest("wrist", "joint_sign", (6,), None, "wp", "wn"),
    )
