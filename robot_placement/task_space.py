"""Task spaces: which part of the tip pose a task prescribes.

Two small value types answer every question that depends on it, so that no other
module tests ``task_space == "planar"``:

* :class:`PoseSpace`: the full tip pose (position and orientation), 6 rows;
* :class:`PlanarSpace`: the tip's x, y in the base plane, orientation free (the
  paper's 2-link arm), 2 rows.

The rows are those of a base-aligned Jacobian ``[v; omega]`` (Pinocchio's
``LOCAL_WORLD_ALIGNED``) that the task constrains.
"""

from __future__ import annotations

import numpy as np

from .kinematics import pose_errors


class TaskSpace:
    """What a task prescribes of the tip pose (a value type).

    Attributes:
        name: ``"pose"`` or ``"planar"``.
        rows: the rows of a base-aligned 6-row Jacobian that the task constrains.
        dim: their number.
        default_free: the base DOFs an optimizer moves when the task names none.
        base_dofs: the base DOFs that may move at all.
    """

    name = ""
    rows = slice(0, 6)
    dim = 6
    default_free = ("x", "y", "z")  # base DOFs an optimizer moves when a task names none
    base_dofs = ("x", "y", "z", "w", "p", "r")  # base DOFs that may move at all

    def errors(self, tip_R, tip_p, R, p) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and rotation [rad] errors of reached vs target poses, batched, shapes (...)."""
        return pose_errors(tip_R, tip_p, R, p, planar=False)

    def frame_errors(self, f, R, p) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`errors` of the tips of :class:`~robot_placement.kinematics.Frames` f (rotations only where used)."""
        return self.errors(f.tip_R, f.tip_p, R, p)

    def distance(self, d: np.ndarray) -> np.ndarray:
        """Length [m] of position differences d, shape (..., 3), in the prescribed directions."""
        return np.linalg.norm(d, axis=-1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class PoseSpace(TaskSpace):
    """The full tip pose: position and orientation."""

    name = "pose"


class PlanarSpace(TaskSpace):
    """The tip's x, y in the base plane; its orientation (and z) are free."""

    name = "planar"
    rows = slice(0, 2)
    dim = 2
    default_free = ("x", "y")
    base_dofs = ("x", "y", "r")  # the base stays in the plane

    def errors(self, tip_R, tip_p, R, p) -> tuple[np.ndarray, np.ndarray]:
        return pose_errors(tip_R, tip_p, R, p, planar=True)

    def frame_errors(self, f, R, p) -> tuple[np.ndarray, np.ndarray]:
        return self.errors(None, f.tip_p, None, p)  # the orientation is free: no rotations needed

    def distance(self, d: np.ndarray) -> np.ndarray:
        return np.linalg.norm(d[..., :2], axis=-1)


SPACES = {"pose": PoseSpace(), "planar": PlanarSpace()}
