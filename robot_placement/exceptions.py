"""Errors raised by robot_placement.

Every error a user can cause derives from :class:`RobotPlacementError`; its
message names what was wrong and how to fix it. The command line prints it on
one line and exits with status 2. Any other exception is a bug: the command line
prints one line saying so and exits with status 1 (``--debug`` or
``ROBOT_PLACEMENT_DEBUG=1`` shows its traceback).
"""

from __future__ import annotations

MAX_MESSAGE = 1500  # characters of an error line; a longer one (a huge value quoted) is cut in the middle


def one_line(text, limit: int | None = MAX_MESSAGE) -> str:
    """A message on one line (whitespace runs joined), its middle cut when longer than ``limit`` characters."""
    text = " ".join(str(text).split())
    if limit is not None and len(text) > limit:
        cut = len(text) - limit
        text = f"{text[: limit * 2 // 3]} ...[{cut} characters cut]... {text[-limit // 3 :]}"
    return text


class RobotPlacementError(Exception):
    """Base class of every error robot_placement raises on bad input."""

    def reworded(self, message: str) -> RobotPlacementError:
        """This error with another message (e.g. the file it came from in front), its data kept."""
        self.args = (message, *self.args[1:])
        return self

    def __reduce__(self):  # pickled whole (Dask workers), whatever the subclass's constructor takes
        return _restore, (type(self), self.args, self.__dict__)


def _restore(cls: type, args: tuple, state: dict) -> RobotPlacementError:
    error = cls.__new__(cls, *args)
    error.args = args
    error.__dict__.update(state)
    return error


class TaskError(RobotPlacementError, ValueError):
    """A task file or task argument is malformed (unknown key, wrong shape, NaN, ...)."""


class RobotNotFoundError(RobotPlacementError, LookupError):
    """An unknown robot name or URDF path."""


class FrameNotFoundError(RobotPlacementError, LookupError):
    """An unknown tip frame or branch name for a robot."""


class BranchNotFoundError(FrameNotFoundError):
    """A task names a branch its robot does not have.

    Attributes:
        robot: the robot's name.
        branch: the branch asked for.
        branches: the robot's branches.
    """

    def __init__(self, robot: str, branch: str, branches: tuple[str, ...]):
        super().__init__(f"robot {robot!r} has no branch {branch!r}; use auto, mixed or one of: {', '.join(branches)}")
        self.robot, self.branch, self.branches = robot, branch, tuple(branches)


class RobotDataMissingError(TaskError):
    """A robot lacks data a task needs; the message names the key to add and its unit.

    Attributes:
        what: ``"accel"`` (default accelerations) or ``"velocity"`` (velocity limits).
    """

    def __init__(self, message: str, what: str = "accel"):
        super().__init__(message)
        self.what = what


class MeshNotFoundWarning(UserWarning):
    """A URDF's visual meshes could not be found: the robot is loaded for kinematics and timing only."""


class UnitSlipWarning(UserWarning):
    """A task file's poses look like radians or metres where it takes degrees and mm (:mod:`.units`)."""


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
