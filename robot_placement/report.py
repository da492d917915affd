"""Moved to :mod:`robot_placement.views.report`; this name keeps the documented import path working."""

from .views.report import *  # noqa: F403
