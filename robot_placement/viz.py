"""Moved to :mod:`robot_placement.views.viz`; this name keeps the documented import path working."""

from .views.viz import *  # noqa: F403
