"""Moved to :mod:`robot_placement.robot`; this name keeps the documented import paths working."""

from .robot import *  # noqa: F403
from .robot import __all__  # noqa: F401
