"""Moved to :mod:`robot_placement.evaluation`; this name keeps the documented import paths working."""

from .evaluation import *  # noqa: F403
from .evaluation import __all__  # noqa: F401
from .evaluation.evaluator import BATCH_VALUES, CHUNK, MIXED_NOTE_GAIN, check_bases  # noqa: F401
