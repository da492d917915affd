"""Errors raised by robot_placement.

Every error a user can cause derives from :class:`RobotPlacementError`; its
message names what was wrong and how to fix it. The command line prints it on
one line and exits with status 2. Any other exception is a bug: the command line
prints one line saying so and exits with status 1 (``--debug`` or
``ROBOT_PLACEMENT_DEBUG=1`` shows its traceback).
"""

from __future__ import annotations


class RobotPlacementError(Exception):
    """Base class of every error robot_placement raises on bad input."""


class TaskError(RobotPlacementError, ValueError):
    """A task file or task argument is malformed (unknown key, wrong shape, NaN, ...)."""


class RobotNotFoundError(RobotPlacementError, LookupError):
    """An unknown robot name or URDF path."""


class FrameNotFoundError(RobotPlacementError, LookupError):
    """An unknown tip frame or branch name for a robot."""


class UnreachableError(RobotPlacementError):
    """A tip pose has no inverse-kinematics solution within the joint limits.

    Attributes:
        pose_index: index of the first unreachable pose in the task (0-based).
        reason: ``"out of reach"`` or ``"outside joint limits"``.
    """

    def __init__(self, message: str, pose_index: int | None = None, reason: str = "out of reach"):
        super().__init__(message)
        self.pose_index = pose_index
        self.reason = reason


class InfeasibleError(RobotPlacementError):
    """No base pose inside the bounds reaches every tip pose."""
