"""Moved to :mod:`robot_placement.evaluation` (wraps, selection, dp, arrays); the old import path still works."""

from .evaluation.arrays import all_short, any_short, argmax_short, at_slots, reduce_short  # noqa: F401
from .evaluation.dp import select_wraps  # noqa: F401
from .evaluation.selection import best_slots, bound_costs, exact_mixed  # noqa: F401
from .evaluation.wraps import (  # noqa: F401
    MAX_JOINT_LANES,
    Candidates,
    Lanes,
    Selection,
    along_path,
    candidates,
    lanes_of,
    move_bound,
    to_controller,
)
