"""robot_placement: where to mount a robot so that its moves take the least time.

Implements the method of "Kinematically Optimal Robot Placement for Minimum
Time Coordinated Motion" on Pinocchio models. One entry per job:
:func:`evaluate` (one base), :func:`evaluate_many` (many bases at once),
:func:`optimize` and :func:`time_map`. Visualization (meshcat) and plots
(matplotlib) are imported only when used.
"""

from .evaluation import Evaluation, Evaluations, Evaluator, Move, evaluate, evaluate_many
from .exceptions import (
    FrameNotFoundError,
    InfeasibleError,
    RobotNotFoundError,
    RobotPlacementError,
    TaskError,
    UnreachableError,
)
from .maps import TimeMap, time_map
from .optimize import OptimizationResult, optimize
from .poses import pose_from_mm_deg, pose_to_mm_deg
from .robot import Robot, load_robot
from .task import Task, load_task, task_from_dict
from .timing import PaperTimeModel

__version__ = "0.1.0"

__all__ = [
    "Evaluation",
    "Evaluations",
    "Evaluator",
    "FrameNotFoundError",
    "InfeasibleError",
    "Move",
    "OptimizationResult",
    "PaperTimeModel",
    "Robot",
    "RobotNotFoundError",
    "RobotPlacementError",
    "Task",
    "TaskError",
    "TimeMap",
    "UnreachableError",
    "evaluate",
    "evaluate_many",
    "load_robot",
    "load_task",
    "optimize",
    "pose_from_mm_deg",
    "pose_to_mm_deg",
    "task_from_dict",
    "time_map",
]
