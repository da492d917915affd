"""Moved to :mod:`robot_placement.views.plots`; this name keeps the documented import path working."""

from .views.plots import *  # noqa: F403
