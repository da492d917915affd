"""robot_placement: where to mount a robot so that its moves take the least time.

Implements the method of "Kinematically Optimal Robot Placement for Minimum
Time Coordinated Motion" on Pinocchio models. One entry per job:
:func:`evaluate` (one base), :func:`evaluate_many` (many bases at once),
:func:`optimize` and :func:`time_map`. Visualization (meshcat) and plots
(matplotlib) are imported only when used.

The names below are loaded on first access (PEP 562, as scipy does): ``import
robot_placement`` imports neither numpy nor Pinocchio, and ``rp.evaluate`` imports
:mod:`robot_placement.evaluation` (and Pinocchio) the first time it is read. ``dir``
and type checkers see every name (the ``TYPE_CHECKING`` imports).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

from .exceptions import (
    FrameNotFoundError,
    InfeasibleError,
    RobotNotFoundError,
    RobotPlacementError,
    TaskError,
    UnreachableError,
)

if TYPE_CHECKING:
    from .evaluation import Evaluation, Evaluations, Evaluator, Move, evaluate, evaluate_many
    from .maps import TimeMap, time_map
    from .optimize import OptimizationResult, optimize
    from .poses import pose_from_mm_deg, pose_to_mm_deg
    from .robot import Robot, load_robot
    from .task import Task, load_task, task_from_dict
    from .timing import PaperTimeModel

__version__ = "0.1.0"

# public name -> the submodule that defines it (imported on the name's first access)
_LAZY = {
    "Evaluation": "evaluation",
    "Evaluations": "evaluation",
    "Evaluator": "evaluation",
    "Move": "evaluation",
    "evaluate": "evaluation",
    "evaluate_many": "evaluation",
    "TimeMap": "maps",
    "time_map": "maps",
    "OptimizationResult": "optimize",
    "optimize": "optimize",
    "pose_from_mm_deg": "poses",
    "pose_to_mm_deg": "poses",
    "Robot": "robot",
    "load_robot": "robot",
    "Task": "task",
    "load_task": "task",
    "task_from_dict": "task",
    "PaperTimeModel": "timing",
}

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


def __getattr__(name: str):
    """A public name's object, or a subpackage (``rp.evaluation``), imported on its first access."""
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value  # later accesses skip this hook
        return value
    if not name.startswith("__"):
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as err:
            if err.name != f"{__name__}.{name}":
                raise  # the submodule exists and failed to import something: that error, not a missing name
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """This package's module type: a public name that is also a subpackage's stays the public object.

    Importing ``robot_placement.optimize`` (the subpackage) binds it as the package's attribute ``optimize``,
    over the function of that name; the eager imports of before rebound the function right after, so here the
    binding keeps the subpackage's function instead (``rp.optimize`` is the function, as it always was).
    """

    def __setattr__(self, name: str, value) -> None:
        if isinstance(value, types.ModuleType) and _LAZY.get(name) == name and hasattr(value, name):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
